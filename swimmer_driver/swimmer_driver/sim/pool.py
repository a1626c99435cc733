"""The simulated pool: the swimmer's body pose from its true joint angles, walls, ground truth.

`SimulatedPool` samples the joint angles (the servos' true angles, or any function of time)
at a fine internal step and integrates the body pose with the library's perfect-fluid model
at the pool's own added-mass factor: swimmer_model's `predict_history`, the model's answer
for a sampled joint history (rates by finite differences). Optional unmodelled effects, all
off by default:
- drag [1/s]: a force -drag * M_bb * v_b on the locked body, so the body-frame momentum
  P = M_bb v_b + M_bs theta_dot is no longer zero but follows dP/dt = ad*_{v_b} P + force
  (SE(2) Euler-Poincare); the body moves with v_b = A(theta) theta_dot + M_bb^-1 P;
- current [m/s]: a uniform flow in the pool frame, which carries the swimmer along with it.
With both off the pool is exactly the library's model.

The pool knows its walls (4.01 x 1.51 m; pool frame z-up, origin at a corner, x along the
long side) and reports each new contact of a link's ellipse with a wall once, on stderr.
`TruthRecorder` writes the ground truth to a CSV, flushed row by row. Lengths in metres,
angles in radians, times in seconds.
"""

from __future__ import annotations

import csv
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from swimmer_driver.sim.schema import DEFAULT_POOL_DELTA, POOL_LENGTH, POOL_WIDTH
from swimmer_model.physics import se2
from swimmer_model.physics.connection import locked_inertia, velocity_from_inertia
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses
from swimmer_model.physics.simulate import interval_increments, predict_history

DEFAULT_STEP = 1e-3
"""Longest internal integration step [s]."""

JointAngles = Callable[[float], ArrayLike]
"""Time [s] -> the joints' true angles [rad], chain order."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class PoolSettings:
    """The water and the tank: added-mass factor delta, drag [1/s], current (vx, vy) [m/s],
    internal step [s], inner length and width [m]."""

    delta: float = DEFAULT_POOL_DELTA
    drag: float = 0.0
    current: tuple[float, float] = (0.0, 0.0)
    step: float = DEFAULT_STEP
    length: float = POOL_LENGTH
    width: float = POOL_WIDTH

    def __post_init__(self) -> None:
        if not (math.isfinite(self.drag) and self.drag >= 0.0):
            raise ValueError(f'drag must be >= 0 1/s, got {self.drag}')
        if len(self.current) != 2 or not all(map(math.isfinite, self.current)):
            raise ValueError(f'current must be two finite velocities [m/s], got {self.current}')
        for name in ('step', 'length', 'width'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive, got {value}')


@dataclass(frozen=True)
class WallContact:
    """A link (by name) touching a wall: x_min, x_max, y_min or y_max."""

    link: str
    wall: str


@dataclass(frozen=True)
class PoolState:
    """The truth at time t: base-link pose (x, y, beta) with beta unwrapped, joint angles
    (N-1,), per-link poses (N, 3) in the pool frame, and the links touching a wall."""

    t: float
    pose: np.ndarray
    theta: np.ndarray
    link_poses: np.ndarray
    contacts: tuple[WallContact, ...]

    @property
    def wall_contact(self) -> bool:
        return bool(self.contacts)


def wall_contacts(
    swimmer: Swimmer, poses: np.ndarray, length: float = POOL_LENGTH, width: float = POOL_WIDTH
) -> tuple[WallContact, ...]:
    """Links whose ellipse reaches a wall, for link poses (N, 3) in the pool frame."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    a, b = swimmer.a, swimmer.b
    half_x = np.sqrt((a * c) ** 2 + (b * s) ** 2)  # half extents of each rotated ellipse
    half_y = np.sqrt((a * s) ** 2 + (b * c) ** 2)
    x, y = poses[:, 0], poses[:, 1]
    walls = {
        'x_min': x - half_x <= 0.0,
        'x_max': x + half_x >= length,
        'y_min': y - half_y <= 0.0,
        'y_max': y + half_y >= width,
    }
    return tuple(
        WallContact(link.name, wall)
        for k, link in enumerate(swimmer.links)
        for wall, touching in walls.items()
        if touching[k]
    )


class SimulatedPool:
    """The swimmer in the pool, advanced in time by `advance(t)`; starts at rest at t0."""

    def __init__(
        self,
        swimmer: Swimmer,
        joint_angles: JointAngles,
        t0: float,
        start_pose: ArrayLike = (0.0, 0.0, 0.0),
        settings: PoolSettings = PoolSettings(),
        log: Callable[[str], None] = _stderr,
    ) -> None:
        self.swimmer = swimmer.with_delta(settings.delta)
        self.settings = settings
        self._joint_angles = joint_angles
        self._log = log
        self._t0 = float(t0)
        self._t = float(t0)
        self._theta = self._sample(self._t)
        self._pose = np.array(start_pose, dtype=float)
        if self._pose.shape != (3,) or not np.all(np.isfinite(self._pose)):
            raise ValueError(f'start pose must be finite (x, y, beta), got {start_pose!r}')
        self._momentum = np.zeros(3)
        self._state = self._make_state()
        self._report(self._state.contacts)

    @property
    def state(self) -> PoolState:
        """The truth at the latest time advanced to."""
        return self._state

    def _sample(self, t: float) -> np.ndarray:
        theta = np.asarray(self._joint_angles(t), dtype=float).reshape(-1)
        if theta.size != self.swimmer.n_joints or not np.all(np.isfinite(theta)):
            raise ValueError(
                f'joint angles at t = {t} must be {self.swimmer.n_joints} finite '
                f'values, got {theta!r}'
            )
        return theta

    def advance(self, t: float) -> PoolState:
        """Integrate to time t [s] (no-op if t is not later) and return the truth there."""
        if t <= self._t:
            return self._state
        steps = max(1, math.ceil((t - self._t) / self.settings.step - 1e-9))
        times = np.linspace(self._t, t, steps + 1)
        theta = np.vstack([self._theta] + [self._sample(time) for time in times[1:]])
        if self.settings.drag > 0.0:
            pose = self._integrate_with_drag(times, theta)
        else:
            pose = predict_history(self.swimmer, times, theta, pose0=self._pose).pose[-1].copy()
        # A uniform current translates the fluid, and the swimmer with it, in the pool frame.
        pose[:2] += np.asarray(self.settings.current) * (t - self._t)
        previous = set(self._state.contacts)
        self._t, self._theta, self._pose = float(t), theta[-1], pose
        self._state = self._make_state()
        self._report(tuple(c for c in self._state.contacts if c not in previous))
        return self._state

    def _integrate_with_drag(self, times: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The pose after the steps between samples theta (K+1, N-1) at times (K+1,): each
        step's model increment (over its chord) composed with the momentum's drift."""
        dt = np.diff(times)
        increments = interval_increments(self.swimmer, dt, theta[:-1], theta[1:], None, None)
        midpoint = 0.5 * (theta[:-1] + theta[1:]).T  # joint-major (N-1, K)
        locked = locked_inertia(self.swimmer, midpoint)
        shape_velocity = velocity_from_inertia(
            self.swimmer, locked, np.diff(theta, axis=0).T / dt
        ).T  # (K, 3)
        i11, i12, i13, i22, i23, i33 = locked.inverse
        inverse = np.stack(
            [
                np.stack([i11, i12, i13], -1),
                np.stack([i12, i22, i23], -1),
                np.stack([i13, i23, i33], -1),
            ],
            -2,
        )  # (K, 3, 3)
        inertia = np.linalg.inv(inverse)
        drag, momentum, pose = self.settings.drag, self._momentum, self._pose
        for k, h in enumerate(dt):
            drift = inverse[k] @ momentum
            pose = se2.compose(se2.compose(pose, increments[k]), se2.exp(h * drift))
            u, w, omega = shape_velocity[k] + drift
            px, py, _ = momentum
            coadjoint = np.array([omega * py, -omega * px, w * px - u * py])
            # Implicit in the -drag * P part of the force, so any drag is stable.
            momentum = (momentum + h * (coadjoint - drag * inertia[k] @ shape_velocity[k])) / (
                1.0 + drag * h
            )
        self._momentum = momentum
        return pose

    def _make_state(self) -> PoolState:
        local = link_poses(self.swimmer, self._theta)
        world = se2.compose(self._pose, local)
        contacts = wall_contacts(self.swimmer, world, self.settings.length, self.settings.width)
        return PoolState(self._t, self._pose.copy(), self._theta.copy(), world, contacts)

    def _report(self, new_contacts: Sequence[WallContact]) -> None:
        state = self._state
        names = [link.name for link in self.swimmer.links]
        for contact in new_contacts:
            x, y, _ = state.link_poses[names.index(contact.link)]
            self._log(
                f'pool: t = {state.t - self._t0:.3f} s: {contact.link} touches the '
                f'{contact.wall} wall at x = {x:.3f} m, y = {y:.3f} m'
            )


class TruthRecorder:
    """Ground truth CSV, one row per mocap frame, flushed per row (a killed process keeps
    what it wrote). Columns: t [s since t0], frame, motive_time [s], x, y, beta (base link,
    beta unwrapped), theta_<joint>..., <link>_x, <link>_y, <link>_beta..., wall_contact (0/1).
    """

    def __init__(
        self,
        path: str | Path,
        joint_names: Sequence[str],
        link_names: Sequence[str],
        t0: float = 0.0,
    ) -> None:
        self._t0 = t0
        self._n_joints, self._n_links = len(joint_names), len(link_names)
        # Open for the recorder's lifetime, closed by close().
        self._file = open(path, 'w', newline='', encoding='utf-8')  # noqa: SIM115
        self._writer = csv.writer(self._file)
        self._writer.writerow(
            ['t', 'frame', 'motive_time', 'x', 'y', 'beta']
            + [f'theta_{name}' for name in joint_names]
            + [f'{name}_{axis}' for name in link_names for axis in ('x', 'y', 'beta')]
            + ['wall_contact']
        )
        self._file.flush()

    def record(self, state: PoolState, frame_number: int, motive_time: float) -> None:
        """One row for the truth `state` streamed as `frame_number` at `motive_time` [s]."""
        if state.theta.size != self._n_joints or state.link_poses.shape[0] != self._n_links:
            raise ValueError("state does not match the recorder's joints and links")
        values = [*state.pose, *state.theta, *state.link_poses.reshape(-1)]
        self._writer.writerow(
            [f'{state.t - self._t0:.6f}', frame_number, f'{motive_time:.6f}']
            + [f'{v:.9g}' for v in values]
            + [int(state.wall_contact)]
        )
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> TruthRecorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
