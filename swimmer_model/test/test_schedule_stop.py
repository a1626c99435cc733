"""STOP always wins (issue 22): whatever the schedule is doing when a stop arrives, and
whatever follows it, the joints end idle at the neutral shape within the ramp out, and
nothing starts again without a new start."""

from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from swimmer_model.config.robot import load_robot
from swimmer_model.gait_generator.schedule import GaitSchedule
from swimmer_model.gaits.values import GaitRefused, GaitSpec, GaitState, Modulation, Setpoint

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
RATE = 50.0  # [Hz] the generator's default tick
FREQUENCY = 0.5  # [Hz]: a cycle is 2 s
RAMP_CYCLES = 1
AFTER = 20.0  # [s] followed after the stop: past any pending gait's ramp in and hold
GAIT = GaitSpec('harmonic_3link', amplitude=0.6, phase=0.25, frequency=FREQUENCY)
SWITCH = GaitSpec('harmonic_3link', amplitude=0.9, phase=0.25, frequency=FREQUENCY)


@dataclass
class Run:
    """A schedule on a fake clock at RATE, its setpoints and the gait id last started."""

    schedule: GaitSchedule
    t: float = 0.0
    gait_id: str = ''
    points: list[Setpoint] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def until(self, t: float) -> list[Setpoint]:
        start = len(self.points)
        while self.t < t - 1e-9:
            self.points.append(self.schedule.step(self.t))
            self.times.append(self.t)
            self.t += 1.0 / RATE
        return self.points[start:]

    def start(self, spec: GaitSpec) -> None:
        self.gait_id = self.schedule.start(spec)

    def modulate(self, cycle: int, **values) -> None:
        changes = {'amplitude': 0.5, 'phase': 0.25, 'offset': 0.1, **values}
        self.schedule.modulate(Modulation(self.gait_id, cycle, **changes))


def idle(run: Run) -> None:
    run.until(1.0)


def ramp_in(run: Run) -> None:
    run.start(GAIT)
    run.until(0.7)


def running(run: Run) -> None:
    run.start(GAIT)
    run.until(4.5)


def running_a_finite_gait(run: Run) -> None:
    run.start(GaitSpec('harmonic_3link', amplitude=0.6, frequency=FREQUENCY, cycles=3))
    run.until(4.5)


def ramp_out(run: Run) -> None:
    running(run)
    run.schedule.stop()
    run.until(6.5)


def pending_switch(run: Run) -> None:
    """The issue's case: a new gait set 1 s before the stop, waiting for the ramp out."""
    running(run)
    run.start(SWITCH)
    run.until(5.5)


def pending_switch_in_the_ramp_in(run: Run) -> None:
    run.start(GAIT)
    run.until(0.5)
    run.start(SWITCH)
    run.until(1.5)


def pending_switch_in_the_ramp_out(run: Run) -> None:
    running(run)
    run.start(SWITCH)
    run.until(6.5)


def paused(run: Run) -> None:
    running(run)
    run.schedule.pause()
    run.until(5.5)


def paused_in_the_ramp_in(run: Run) -> None:
    run.start(GAIT)
    run.until(0.5)
    run.schedule.pause()
    run.until(1.5)


def paused_in_the_ramp_out(run: Run) -> None:
    ramp_out(run)
    run.schedule.pause()
    run.until(7.5)


def paused_with_a_pending_switch(run: Run) -> None:
    running(run)
    run.start(SWITCH)
    run.until(5.0)
    run.schedule.pause()
    run.until(6.0)


def modulated_from_the_next_cycle(run: Run) -> None:
    running(run)
    run.modulate(3)
    run.until(5.0)


def blending_a_modulation(run: Run) -> None:
    running(run)
    run.modulate(3)
    run.until(6.5)


def a_modulation_stop_far_ahead(run: Run) -> None:
    running(run)
    run.modulate(10, stop=True)
    run.until(5.0)


def ramping_out_by_a_modulation_stop(run: Run) -> None:
    running(run)
    run.modulate(3, stop=True)
    run.until(6.5)


def a_frequency_change(run: Run) -> None:
    running(run)
    run.schedule.set_frequency(0.25)
    run.until(5.0)


def a_frequency_change_with_a_pending_switch(run: Run) -> None:
    running(run)
    run.start(SWITCH)
    run.schedule.set_frequency(0.3)
    run.until(5.0)


STATES: list[Callable[[Run], None]] = [
    idle,
    ramp_in,
    running,
    running_a_finite_gait,
    ramp_out,
    pending_switch,
    pending_switch_in_the_ramp_in,
    pending_switch_in_the_ramp_out,
    paused,
    paused_in_the_ramp_in,
    paused_in_the_ramp_out,
    paused_with_a_pending_switch,
    modulated_from_the_next_cycle,
    blending_a_modulation,
    a_modulation_stop_far_ahead,
    ramping_out_by_a_modulation_stop,
    a_frequency_change,
    a_frequency_change_with_a_pending_switch,
]


def later_ticks(run: Run) -> None:
    """Nothing: the clock runs on, past the time a pending gait would have started."""


def a_late_modulation(run: Run) -> None:
    """The steering controller's output for the next cycle, sent before it saw the stop:
    refused or applied, the stop holds."""
    with suppress(GaitRefused):
        run.modulate(run.points[-1].cycle + 1)


def a_late_modulation_stop(run: Run) -> None:
    with suppress(GaitRefused):
        run.modulate(run.points[-1].cycle + 5, stop=True)


def a_second_stop(run: Run) -> None:
    run.schedule.stop()


AFTERWARDS: list[Callable[[Run], None]] = [
    later_ticks,
    a_late_modulation,
    a_late_modulation_stop,
    a_second_stop,
]


@pytest.mark.parametrize('afterwards', AFTERWARDS, ids=lambda f: f.__name__)
@pytest.mark.parametrize('state', STATES, ids=lambda f: f.__name__)
def test_a_stop_ends_idle_at_the_neutral_shape_within_the_ramp_out(state, afterwards):
    run = Run(GaitSchedule(load_robot(ROBOT)))
    state(run)
    last = run.points[-1]
    frequency = last.spec.frequency if last.spec is not None else FREQUENCY
    # The ramp out starts at the next whole-cycle boundary (the current cycle finishes).
    deadline = run.t + (RAMP_CYCLES + 1) / frequency + 1.5 / RATE
    run.schedule.stop()
    run.until(run.t + 1.0 / RATE)
    afterwards(run)
    stopped_at = len(run.points) - 1
    run.until(run.t + AFTER)
    after = run.points[stopped_at:]
    ids = {point.gait_id for point in after}
    assert ids <= {last.gait_id, ''}, f'a gait started after the stop: {ids}'
    assert GaitState.PAUSED not in {point.state for point in after}
    ramping_out = [p.state in (GaitState.RAMP_OUT, GaitState.IDLE) for p in after]
    first = ramping_out.index(True)
    assert all(ramping_out[first:]), 'the gait came back after its ramp out'
    end = [p for t, p in zip(run.times[stopped_at:], after, strict=True) if t >= deadline]
    assert end and {p.state for p in end} == {GaitState.IDLE}
    assert max(np.abs(p.position).max() for p in end) == 0.0
    assert max(np.abs(p.velocity).max() for p in end) == 0.0


def test_the_issue_a_stop_one_second_after_a_switch_never_reaches_the_new_gait():
    run = Run(GaitSchedule(load_robot(ROBOT)))
    running(run)
    first = run.gait_id
    run.start(SWITCH)
    run.until(5.5)
    run.schedule.stop()
    after = run.until(5.5 + 10.0)
    assert {p.gait_id for p in after} == {first, ''}
    assert max(np.abs(p.position).max() for p in after) <= 0.6 + 1e-9
    assert after[-1].state == GaitState.IDLE
