"""The simulated pool: the swimmer's body pose from its true joint angles, walls, ground truth.

`SimulatedPool` samples the joint angles (the servos' true angles, or any function of time)
at a fine internal step and integrates the body pose at the pool's own added-mass factor.
With every effect off that is exactly the library's perfect-fluid model: swimmer_model's
`predict_history`, the model's answer for a sampled joint history (rates by finite
differences). Effects the model leaves out, each switchable (doc/pool.md):
- drag: per-link resistive forces (swimmer_model.physics.drag) on each link's velocity
  through the water; the body-frame momentum then evolves under them
  (swimmer_model.physics.dynamics) instead of staying zero;
- immersion: per-link immersed depths and added-mass factors (a link that floats lower);
- rigid walls: no link's ellipse passes a wall; a link that reaches one is put back on it
  and an inelastic impulse at the contact point stops the swimmer's motion into the wall,
  with Coulomb friction along it (it slides); contacts are counted;
- current [m/s]: a uniform flow in the pool frame, which carries the swimmer along with it.

The pool knows its walls (the lab's pool, swimmer_model.config.pool_geometry: length x width, pool
frame z-up, origin at a corner, x along the long side) and reports each new contact of a
link's ellipse with a wall once, on stderr. `TruthRecorder` writes the ground truth to a
CSV, flushed row by row. Lengths in metres, angles in radians, times in seconds.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from swimmer_driver.sim.row_file import RowFile, raise_error
from swimmer_model.config.pool_geometry import LAB_POOL
from swimmer_model.physics import se2
from swimmer_model.physics.drag import LinkResistance
from swimmer_model.physics.dynamics import (
    ShapeTerms,
    body_twist,
    forced_history,
    link_velocities,
    shape_terms,
)
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses
from swimmer_model.physics.simulate import history_rates, predict_history

DEFAULT_POOL_DELTA = 0.05
"""Added-mass factor that fits the floating prototypes (swimmer_model/doc/model.md)."""
DEFAULT_STEP = 1e-3
"""Longest internal integration step [s]."""
CONTACT_TOLERANCE = 1e-9
"""A link within this distance of a wall [m] touches it (a link put back on a wall sits on it
to rounding)."""
WALLS = ('x_min', 'x_max', 'y_min', 'y_max')
_INWARD = {'x_min': (1.0, 0.0), 'x_max': (-1.0, 0.0), 'y_min': (0.0, 1.0), 'y_max': (0.0, -1.0)}

JointAngles = Callable[[float], ArrayLike]
"""Time [s] -> the joints' true angles [rad], chain order."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class PoolSettings:
    """The water and the tank: added-mass factor delta, current (vx, vy) [m/s], internal
    step [s], inner length and width [m]; and the effects: resistance (per-link drag, None:
    none), depths [m] and added_mass_factors per link (None: the planar model's uniform
    links), walls (rigid, on or off) and wall_friction (Coulomb coefficient along a wall)."""

    delta: float = DEFAULT_POOL_DELTA
    current: tuple[float, float] = (0.0, 0.0)
    step: float = DEFAULT_STEP
    length: float = LAB_POOL.length
    width: float = LAB_POOL.width
    resistance: LinkResistance | None = None
    depths: tuple[float, ...] | None = None
    added_mass_factors: tuple[float, ...] | None = None
    walls: bool = False
    wall_friction: float = 0.0

    def __post_init__(self) -> None:
        if len(self.current) != 2 or not all(map(math.isfinite, self.current)):
            raise ValueError(f'current must be two finite velocities [m/s], got {self.current}')
        for name in ('step', 'length', 'width'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be positive, got {value}')
        if not (math.isfinite(self.wall_friction) and self.wall_friction >= 0.0):
            raise ValueError(f'wall friction must be >= 0, got {self.wall_friction}')

    @property
    def forced(self) -> bool:
        """True when the swimmer's momentum can leave zero (drag or walls)."""
        return self.walls or (self.resistance is not None and self.resistance.nonzero)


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


def _half_extents(swimmer: Swimmer, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half extents along x and y (N,) of each link's ellipse at link poses (N, 3)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    a, b = swimmer.a, swimmer.b
    return np.sqrt((a * c) ** 2 + (b * s) ** 2), np.sqrt((a * s) ** 2 + (b * c) ** 2)


def wall_penetration(
    swimmer: Swimmer,
    poses: np.ndarray,
    length: float = LAB_POOL.length,
    width: float = LAB_POOL.width,
) -> dict[str, np.ndarray]:
    """How far each link's ellipse (N,) reaches past each wall [m] (<= 0: inside), for link
    poses (N, 3) in the pool frame."""
    half_x, half_y = _half_extents(swimmer, poses)
    x, y = poses[:, 0], poses[:, 1]
    return {
        'x_min': half_x - x,
        'x_max': x + half_x - length,
        'y_min': half_y - y,
        'y_max': y + half_y - width,
    }


def wall_contacts(
    swimmer: Swimmer,
    poses: np.ndarray,
    length: float = LAB_POOL.length,
    width: float = LAB_POOL.width,
) -> tuple[WallContact, ...]:
    """Links whose ellipse reaches a wall, for link poses (N, 3) in the pool frame."""
    reach = wall_penetration(swimmer, poses, length, width)
    return tuple(
        WallContact(link.name, wall)
        for k, link in enumerate(swimmer.links)
        for wall in WALLS
        if reach[wall][k] >= -CONTACT_TOLERANCE
    )


def _support_point(swimmer: Swimmer, pose: np.ndarray, k: int, outward: np.ndarray) -> np.ndarray:
    """The point of link k's ellipse (pose (3,)) farthest along the unit vector `outward`."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rotation = np.array([[c, -s], [s, c]])
    shape = rotation @ np.diag([swimmer.a[k] ** 2, swimmer.b[k] ** 2]) @ rotation.T
    reach = shape @ outward
    return pose[:2] + reach / math.sqrt(outward @ reach)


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
        self.swimmer = swimmer.with_delta(settings.delta).immersed(
            settings.depths, settings.added_mass_factors
        )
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
        self.contact_count = 0
        """New contacts of a link with a wall so far."""
        self.wall_corrections = 0
        """Steps in which a wall stopped a link passing it."""
        self._state = self._make_state()
        if settings.walls and self._state.contacts:
            raise ValueError(f'start pose {start_pose!r} puts the swimmer into a wall')
        self._report(self._state.contacts)

    @property
    def state(self) -> PoolState:
        """The truth at the latest time advanced to."""
        return self._state

    @property
    def momentum(self) -> np.ndarray:
        """Body-frame momentum of swimmer plus water P (3,) [kg m/s, kg m/s, kg m^2/s] with
        depths, per unit depth without; zero in a perfect fluid started from rest."""
        return self._momentum.copy()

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
        if self.settings.forced or np.any(self._momentum):
            history = forced_history(
                self.swimmer, self.settings.resistance, times, theta, self._pose, self._momentum
            )
            pose, self._momentum = history.pose[-1].copy(), history.momentum[-1].copy()
        else:
            pose = predict_history(self.swimmer, times, theta, pose0=self._pose).pose[-1].copy()
        # A uniform current translates the fluid, and the swimmer with it, in the pool frame.
        pose[:2] += np.asarray(self.settings.current) * (t - self._t)
        previous = set(self._state.contacts)
        self._t, self._theta, self._pose = float(t), theta[-1], pose
        if self.settings.walls:
            rates = history_rates(times, theta)
            rate = np.diff(theta, axis=0)[-1] / np.diff(times)[-1] if rates is None else rates[-1]
            self._enforce_walls(rate)
        self._state = self._make_state()
        new = tuple(c for c in self._state.contacts if c not in previous)
        self.contact_count += len(new)
        self._report(new)
        return self._state

    def _enforce_walls(self, rate: np.ndarray) -> None:
        """Put links that passed a wall back on it and stop the motion into it: per wall, the
        deepest link's contact point gets the impulse that zeroes its velocity into the wall
        (inelastic) and at most wall_friction times that along the wall."""
        swimmer, settings = self.swimmer, self.settings
        for wall in WALLS:
            world = se2.compose(self._pose, link_poses(swimmer, self._theta))
            reach = wall_penetration(swimmer, world, settings.length, settings.width)[wall]
            k = int(np.argmax(reach))
            if reach[k] < 0.0:
                continue
            inward = np.array(_INWARD[wall])
            self._pose[:2] += reach[k] * inward
            world[:, :2] += reach[k] * inward
            point = _support_point(swimmer, world[k], k, -inward)
            terms = shape_terms(swimmer, self._theta, rate)
            self._momentum = self._momentum + self._contact_impulse(terms, world, k, point, inward)
            self.wall_corrections += 1

    def _contact_impulse(
        self, terms: ShapeTerms, world: np.ndarray, k: int, point: np.ndarray, inward: np.ndarray
    ) -> np.ndarray:
        """Body-frame momentum change (3,) from an impulse at `point` (pool frame) on link k."""
        beta = self._pose[2]
        twist = body_twist(terms, self._momentum)
        link_u, link_w, link_rate = link_velocities(terms, twist)[:, k]
        vx, vy = se2.rotate(world[k, 2], link_u, link_w)
        arm = point - world[k, :2]
        velocity = np.array([vx - link_rate * arm[1], vy + link_rate * arm[0]])  # pool frame
        lever = np.array(se2.rotate(-beta, *(point - self._pose[:2])))  # base frame

        def generator(direction: np.ndarray) -> np.ndarray:
            d = np.array(se2.rotate(-beta, *direction))
            return np.array([d[0], d[1], lever[0] * d[1] - lever[1] * d[0]])

        i11, i12, i13, i22, i23, i33 = terms.inverse
        inverse = np.array([[i11, i12, i13], [i12, i22, i23], [i13, i23, i33]])
        normal = generator(inward)
        into = velocity @ inward
        if into >= 0.0:
            return np.zeros(3)
        push = -into / (normal @ inverse @ normal)
        along = np.array([-inward[1], inward[0]])
        tangent = generator(along)
        slide = velocity @ along
        limit = self.settings.wall_friction * push
        friction = float(np.clip(-slide / (tangent @ inverse @ tangent), -limit, limit))
        return push * normal + friction * tangent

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
    A write the disk refuses goes to `on_error` once and ends the file (sim/row_file.py).
    """

    def __init__(
        self,
        path: str | Path,
        joint_names: Sequence[str],
        link_names: Sequence[str],
        t0: float = 0.0,
        on_error: Callable[[Path, OSError], None] = raise_error,
    ) -> None:
        self._t0 = t0
        self._n_joints, self._n_links = len(joint_names), len(link_names)
        header = (
            ['t', 'frame', 'motive_time', 'x', 'y', 'beta']
            + [f'theta_{name}' for name in joint_names]
            + [f'{name}_{axis}' for name in link_names for axis in ('x', 'y', 'beta')]
            + ['wall_contact']
        )
        self.file = RowFile(path, header, on_error)

    def record(self, state: PoolState, frame_number: int, motive_time: float) -> None:
        """One row for the truth `state` streamed as `frame_number` at `motive_time` [s]."""
        if state.theta.size != self._n_joints or state.link_poses.shape[0] != self._n_links:
            raise ValueError("state does not match the recorder's joints and links")
        values = [*state.pose, *state.theta, *state.link_poses.reshape(-1)]
        self.file.write(
            [f'{state.t - self._t0:.6f}', frame_number, f'{motive_time:.6f}']
            + [f'{v:.9g}' for v in values]
            + [int(state.wall_contact)]
        )

    def close(self) -> None:
        self.file.close()

    def __enter__(self) -> TruthRecorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
