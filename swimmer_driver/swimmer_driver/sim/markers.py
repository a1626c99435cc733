"""The simulated Motive: markers on the links, the rigid-body fit, occlusions and drops.

Each link carries three markers at fixed offsets in its frame, MARKER_HEIGHT above the water.
Per mocap frame the markers' true positions get Gaussian noise and each link's rigid-body pose
is fitted to them by least squares (Kabsch), as Motive solves a rigid body from its markers.
The rigid body's pivot is the link's centre on the water plane, oriented along the link (as
the lab sets them up), so without noise the fit is the link pose itself.

Frames: the pool frame is z-up (swimmer_model/doc/model.md: x along the pool's long side, origin at
a corner, water surface z = 0). Motive streams Y-up by default: pool (x, y, z) -> Motive (x, z, -y),
so a link yaw beta about pool z is a rotation by beta about Motive +y, quaternion
(qx, qy, qz, qw) = (0, sin(beta/2), 0, cos(beta/2)). With Motive set to Z-up the frames agree.
This is the inverse of the mocap bridge's conversion (swimmer_driver/mocap/planar.py).

A link that is untracked in a frame (occlusion) is streamed as Motive does: its last tracked
pose with tracking_valid false and zero mean error. Dropped frames are frame numbers the
server never sends (`FrameDrops`). A flipped link is what Motive streams when it labels a
nearly symmetric marker set the wrong way round: the pose turned by pi about the vertical
through the markers' centroid, tracked and with a small residual, for the spell's length.
Lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swimmer_driver.mocap.planar import UP_AXES
from swimmer_driver.natnet.frame import RigidBody
from swimmer_driver.natnet.model_def import RigidBodyDescription, RigidBodyMarker
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer

MARKER_LAYOUT = ((0.6, 0.0), (-0.6, 0.4), (-0.6, -0.4))
"""Marker offsets in the link frame as fractions of (a, b): one ahead, two behind."""
MARKER_HEIGHT = 0.01
"""Height of the markers above the water [m]."""
DEFAULT_OCCLUSION_DURATION = 0.1
"""Length of one occlusion [s]."""
DEFAULT_FLIP_DURATION = 0.2
"""Length of one 180-degree flip [s]."""
UNTRACKED_POSE = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
"""What an untracked rigid body reports before it was ever tracked (position, quaternion)."""


_POOL_TO_MOTIVE = {
    'y': np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    'z': np.eye(3),
}


def pool_to_motive(up_axis: str) -> np.ndarray:
    """The rotation (3, 3) taking pool-frame vectors to Motive-frame vectors (up axis y or z)."""
    if up_axis not in _POOL_TO_MOTIVE:
        raise ValueError(f'up axis {up_axis!r} is not one of {UP_AXES}')
    return _POOL_TO_MOTIVE[up_axis]


def pose_to_motive(pose: ArrayLike, up_axis: str = 'y') -> tuple[np.ndarray, np.ndarray]:
    """Planar poses (..., 3) = (x, y, beta) in the pool frame as Motive positions (..., 3)
    on the water plane and quaternions (..., 4) (qx, qy, qz, qw), qw >= 0."""
    pose = np.asarray(pose, dtype=float)
    to_motive = pool_to_motive(up_axis)
    position = pose[..., 0:1] * to_motive[:, 0] + pose[..., 1:2] * to_motive[:, 1]
    half = 0.5 * (np.remainder(pose[..., 2:3] + np.pi, 2.0 * np.pi) - np.pi)
    return position, np.concatenate([np.sin(half) * to_motive[:, 2], np.cos(half)], -1)


def quaternion_to_rotation(quaternion: ArrayLike) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) (qx, qy, qz, qw)."""
    x, y, z, w = np.moveaxis(np.asarray(quaternion, dtype=float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def link_marker_offsets(a: float, b: float, height: float = MARKER_HEIGHT) -> np.ndarray:
    """Marker positions (3, 3) in a link's frame (pool axes: x along the link, z up) [m]."""
    return np.array([(fa * a, fb * b, height) for fa, fb in MARKER_LAYOUT])


@dataclass(frozen=True)
class RigidFit:
    """Least-squares rigid-body poses: quaternion (..., 4) (qx, qy, qz, qw) with qw >= 0, its
    rotation (..., 3, 3) and position (..., 3) map body offsets to the measured points;
    mean_error (...) is the mean marker residual [m]."""

    quaternion: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    mean_error: np.ndarray


def fit_rigid_body(offsets: ArrayLike, measured: ArrayLike) -> RigidFit:
    """The rigid motion minimising sum |R o_i + p - m_i|^2, batched.

    offsets, measured: (..., M, 3) with M >= 3 non-collinear points [m]. Horn's closed form:
    the best rotation's quaternion is the top eigenvector of a symmetric 4x4 matrix built
    from the cross-covariance of the centred point sets.
    """
    offsets = np.asarray(offsets, dtype=float)
    measured = np.asarray(measured, dtype=float)
    if offsets.shape != measured.shape or offsets.shape[-2] < 3 or offsets.shape[-1] != 3:
        raise ValueError(
            f'need matching (..., M >= 3, 3) point sets, got {offsets.shape} and {measured.shape}'
        )
    offsets_mean = offsets.mean(axis=-2)
    measured_mean = measured.mean(axis=-2)
    s = np.swapaxes(offsets - offsets_mean[..., None, :], -1, -2) @ (
        measured - measured_mean[..., None, :]
    )  # s[a, b] = sum o_a m_b
    (sxx, sxy, sxz), (syx, syy, syz), (szx, szy, szz) = np.moveaxis(s, (-2, -1), (0, 1))
    horn = np.stack(
        [  # rows and columns: (w, x, y, z)
            np.stack([sxx + syy + szz, syz - szy, szx - sxz, sxy - syx], -1),
            np.stack([syz - szy, sxx - syy - szz, sxy + syx, szx + sxz], -1),
            np.stack([szx - sxz, sxy + syx, syy - sxx - szz, syz + szy], -1),
            np.stack([sxy - syx, szx + sxz, syz + szy, szz - sxx - syy], -1),
        ],
        -2,
    )
    top = np.linalg.eigh(horn)[1][..., :, -1]  # eigenvalues ascend
    quaternion = np.concatenate([top[..., 1:], top[..., :1]], -1)
    quaternion *= np.where(quaternion[..., 3:] < 0.0, -1.0, 1.0)
    rotation = quaternion_to_rotation(quaternion)
    position = measured_mean - (rotation @ offsets_mean[..., None])[..., 0]
    fitted = offsets @ np.swapaxes(rotation, -1, -2) + position[..., None, :]
    mean_error = np.linalg.norm(fitted - measured, axis=-1).mean(axis=-1)
    return RigidFit(quaternion, rotation, position, mean_error)


@dataclass(frozen=True)
class MocapBody:
    """A Motive rigid body on a link: link index along the chain (0-based), name, id."""

    link: int
    name: str
    id: int


class Spells:
    """Per-link spells (occlusions, flips): each lasts `duration_frames`; they start at
    random so that a fraction `rate` of link-frames is in a spell in the long run."""

    def __init__(
        self,
        n_links: int,
        rate: float,
        duration_frames: int,
        rng: np.random.Generator,
        what: str = 'occlusion',
    ) -> None:
        if not (0.0 <= rate < 1.0):
            raise ValueError(f'{what} rate must be in [0, 1), got {rate}')
        if not (isinstance(duration_frames, int) and duration_frames >= 1):
            raise ValueError(f'{what} duration must be >= 1 frame, got {duration_frames}')
        # Normal spells last 1/p frames on average, the others D: D / (D + 1/p) = rate.
        self.start_probability = rate / (duration_frames * (1.0 - rate))
        if self.start_probability > 1.0:
            raise ValueError(
                f'{what} rate {rate} is unreachable with spells of '
                f'{duration_frames} frame(s); longer {what}s are needed'
            )
        self.duration_frames = duration_frames
        self._remaining = np.zeros(n_links, dtype=int)
        self._rng = rng

    def step(self) -> np.ndarray:
        """Advance one frame; return which links are in a spell in it, shape (N,) bool."""
        ongoing = self._remaining > 0
        starting = ~ongoing & (self._rng.random(self._remaining.size) < self.start_probability)
        self._remaining[ongoing] -= 1
        self._remaining[starting] = self.duration_frames - 1
        return ongoing | starting


@dataclass(frozen=True)
class MotiveSettings:
    """Measurement imperfections: marker_noise [m] (standard deviation per coordinate),
    occlusion_rate (fraction of link-frames untracked), occlusion_duration [s], flip_rate
    (fraction of link-frames streamed turned by pi), flip_duration [s]; and Motive's up axis
    ("y" or "z")."""

    marker_noise: float = 0.0
    occlusion_rate: float = 0.0
    occlusion_duration: float = DEFAULT_OCCLUSION_DURATION
    up_axis: str = 'y'
    flip_rate: float = 0.0
    flip_duration: float = DEFAULT_FLIP_DURATION

    def __post_init__(self) -> None:
        if not (math.isfinite(self.marker_noise) and self.marker_noise >= 0.0):
            raise ValueError(f'marker noise must be >= 0 m, got {self.marker_noise}')
        for name in ('occlusion_duration', 'flip_duration'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name.replace("_", " ")} must be > 0 s, got {value}')
        pool_to_motive(self.up_axis)


class MotiveView:
    """Turns true link poses (pool frame) into the rigid bodies Motive would stream."""

    def __init__(
        self,
        swimmer: Swimmer,
        bodies: Sequence[MocapBody],
        frame_rate: float,
        settings: MotiveSettings = MotiveSettings(),
        seed: int | None = 0,
    ) -> None:
        if not bodies or any(not 0 <= body.link < swimmer.n_links for body in bodies):
            raise ValueError(f'need rigid bodies on links 0..{swimmer.n_links - 1}')
        self.bodies = tuple(bodies)
        self.settings = settings
        self._links = np.array([body.link for body in self.bodies])
        self._to_motive = pool_to_motive(settings.up_axis)
        link_offsets = np.stack(
            [link_marker_offsets(swimmer.a[k], swimmer.b[k]) for k in self._links]
        )
        self._link_offsets = link_offsets  # (B, 3, 3) pool axes
        self._body_offsets = link_offsets @ self._to_motive.T  # (B, 3, 3) Motive axes
        self._rng = np.random.default_rng(seed)
        duration = max(1, round(settings.occlusion_duration * frame_rate))
        self._occlusions = Spells(len(self.bodies), settings.occlusion_rate, duration, self._rng)
        flip_frames = max(1, round(settings.flip_duration * frame_rate))
        self._flips = Spells(len(self.bodies), settings.flip_rate, flip_frames, self._rng, 'flip')
        self._last = [UNTRACKED_POSE] * len(self.bodies)
        self.flipped_frames = 0
        """Link-frames streamed flipped so far."""

    def descriptions(self) -> tuple[RigidBodyDescription, ...]:
        """The rigid bodies' model definitions, marker offsets in Motive axes."""
        return tuple(
            RigidBodyDescription(
                body.name,
                body.id,
                markers=tuple(
                    RigidBodyMarker(tuple(map(float, offset)), 0, f'Marker{i + 1}')
                    for i, offset in enumerate(offsets)
                ),
            )
            for body, offsets in zip(self.bodies, self._body_offsets, strict=True)
        )

    def markers(self, link_poses: np.ndarray) -> np.ndarray:
        """Measured marker positions (B, 3, 3) in Motive's frame for link poses (N, 3)."""
        poses = np.asarray(link_poses, dtype=float)[self._links, None, :]
        offsets = self._link_offsets
        x, y = se2.rotate(poses[..., 2], offsets[..., 0], offsets[..., 1])
        pool = np.stack([poses[..., 0] + x, poses[..., 1] + y, offsets[..., 2]], -1)
        motive = pool @ self._to_motive.T
        if self.settings.marker_noise > 0.0:
            motive = motive + self._rng.normal(0.0, self.settings.marker_noise, motive.shape)
        return motive

    def observe(self, link_poses: np.ndarray) -> tuple[RigidBody, ...]:
        """One frame: the rigid bodies (in mocap YAML order) for true link poses (N, 3)."""
        untracked = self._occlusions.step()
        flipped = self._flips.step() & ~untracked
        markers = self.markers(link_poses)
        fit = fit_rigid_body(self._body_offsets, markers)
        position, quaternion = fit.position, fit.quaternion
        if np.any(flipped):
            self.flipped_frames += int(flipped.sum())
            turned_position, turned_quaternion = self._flip(markers.mean(axis=-2), fit)
            position = np.where(flipped[:, None], turned_position, position)
            quaternion = np.where(flipped[:, None], turned_quaternion, quaternion)
        result = []
        for index, body in enumerate(self.bodies):
            if untracked[index]:
                position_, orientation = self._last[index]
                result.append(RigidBody(body.id, position_, orientation, 0.0, False))
                continue
            pose = (tuple(position[index].tolist()), tuple(quaternion[index].tolist()))
            self._last[index] = pose
            result.append(RigidBody(body.id, *pose, float(fit.mean_error[index]), True))
        return tuple(result)

    def _flip(self, centroid: np.ndarray, fit: RigidFit) -> tuple[np.ndarray, np.ndarray]:
        """The fitted poses turned by pi about the vertical through the markers' centroid:
        positions (B, 3) and quaternions (B, 4), qw >= 0."""
        up = self._to_motive[:, 2]
        half_turn = 2.0 * np.outer(up, up) - np.eye(3)
        position = centroid + (fit.position - centroid) @ half_turn.T
        # q_pi (x) q with q_pi = (up, 0): the vector part w*up + up x v, the scalar -up . v
        vector, scalar = fit.quaternion[:, :3], fit.quaternion[:, 3:]
        turned = np.concatenate(
            [scalar * up + np.cross(up, vector), -(vector @ up)[:, None]], axis=-1
        )
        turned *= np.where(turned[:, 3:] < 0.0, -1.0, 1.0)
        return position, turned


class FrameDrops:
    """Frame numbers Motive never sends: each is dropped with probability `rate`, decided by
    the number and the seed alone (a `Container` for the NatNet server's dropped_frames)."""

    def __init__(self, rate: float, seed: int = 0) -> None:
        if not (0.0 <= rate < 1.0):
            raise ValueError(f'drop rate must be in [0, 1), got {rate}')
        self.rate = rate
        self.seed = seed

    def __contains__(self, frame_number: object) -> bool:
        if self.rate == 0.0 or not isinstance(frame_number, int):
            return False
        return random.Random(f'{self.seed}:{frame_number}').random() < self.rate
