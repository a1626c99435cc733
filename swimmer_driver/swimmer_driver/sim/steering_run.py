"""The steering controller against the simulated pool, cycle by cycle, faster than real time.

No ROS and no servos' dynamics: the joints follow the commanded modulated gait exactly, plus
each servo's calibration offset (the angle the joint really holds when told 0), and the
pool integrates the body through the water. At every cycle boundary the controller reads
the pool's true base-link pose and chooses the cycle after next, as the steering node does
from the mocap. Minutes of pool time take seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from swimmer_driver.sim.pool import PoolSettings, SimulatedPool, wall_penetration
from swimmer_model.control.steering_controller import Decision, SteeringController
from swimmer_model.gaits.modulated import ModulatedHarmonic


@dataclass(frozen=True)
class CycleRecord:
    """The truth at a cycle boundary and what the controller decided there."""

    cycle: int
    t: float  # [s]
    pose: np.ndarray  # base link (x, y, beta) [m, m, rad], beta unwrapped
    clearance: float  # least distance of any link outline to a wall over the cycle [m]
    decision: Decision


def run_steering(
    controller: SteeringController,
    frequency: float,
    max_cycles: int,
    start_pose: Sequence[float],
    servo_offsets: Sequence[float] | None = None,
    settings: PoolSettings | None = None,
    samples_per_cycle: int = 4,
    on_cycle: Callable[[CycleRecord], None] | None = None,
) -> list[CycleRecord]:
    """Run until the controller stops the gait or max_cycles pass; one record per boundary.

    frequency [Hz] of the gait; servo_offsets [rad] per joint are added to every commanded
    angle; the wall clearance is checked at samples_per_cycle instants of each cycle.
    """
    settings = PoolSettings() if settings is None else settings
    swimmer = controller.cycle_map.swimmer
    offsets = (
        np.zeros(swimmer.n_joints)
        if servo_offsets is None
        else np.asarray(servo_offsets, dtype=float)
    )
    gait = ModulatedHarmonic(controller.cycle_map.gait.params(), 2.0 * math.pi * frequency)
    pool = SimulatedPool(
        swimmer,
        lambda t: gait.theta(t) + offsets,
        0.0,
        start_pose,
        settings,
        log=lambda _line: None,
    )
    records: list[CycleRecord] = []
    clearance = _clearance(pool, settings)
    for cycle in range(max_cycles + 1):
        t = cycle * gait.period
        if cycle:
            clearance = math.inf
            for sample in range(1, samples_per_cycle + 1):
                pool.advance(t - gait.period + sample * gait.period / samples_per_cycle)
                clearance = min(clearance, _clearance(pool, settings))
        state = pool.state
        decision = controller.decide(state.pose)
        record = CycleRecord(cycle, t, state.pose.copy(), clearance, decision)
        records.append(record)
        if on_cycle is not None:
            on_cycle(record)
        if decision.gait is None:
            break
        gait.set_cycle(cycle + 1, decision.gait.params())
    return records


def _clearance(pool: SimulatedPool, settings: PoolSettings) -> float:
    """Least distance [m] of the link ellipses to the walls (the pool's own contact test)."""
    reach = wall_penetration(pool.swimmer, pool.state.link_poses, settings.length, settings.width)
    return -float(max(r.max() for r in reach.values()))
