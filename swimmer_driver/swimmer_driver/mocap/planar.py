"""From a tracker's 3-D rigid-body pose to a link's planar pose in the pool frame (z up).

Motive streams Y-up by default: pool (x, y, z) = Motive (x, -z, y), so a link's yaw about
the pool's z axis is a rotation about Motive's +y axis. Quaternions are (qx, qy, qz, qw),
as NatNet and geometry_msgs order them. A link's yaw is the heading of its rigid body's
local x axis (the link's major axis) projected onto the pool plane.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from swimmer_model.physics.se2 import wrap

UP_AXES = ('y', 'z')
"""Up axes of the tracker frame: 'y' (Motive's default) or 'z' (already the pool frame)."""

MIN_QUATERNION_NORM = 0.5
"""A quaternion shorter than this is no rotation (an untracked body's zeros), not a pose; one
with a component that is not finite is none either (its norm may still look fine)."""
MAX_COORDINATE = 1e3
"""[m] a position coordinate beyond this is no pose in any pool."""


class PlanarPose(NamedTuple):
    """A link's pose in the pool plane: centre [m] and absolute angle beta [rad]."""

    x: float
    y: float
    yaw: float


def to_pool_frame(vector: Sequence[float], up_axis: str) -> tuple[float, float, float]:
    """A tracker-frame vector (a position, or a quaternion's vector part) in the pool frame."""
    x, y, z = vector
    if up_axis == 'y':
        return x, -z, y
    if up_axis == 'z':
        return x, y, z
    raise ValueError(f'up axis {up_axis!r} is not one of {UP_AXES}')


def yaw_of(quaternion: Sequence[float]) -> float:
    """Heading [rad] in (-pi, pi] of the body x axis of a pool-frame (qx, qy, qz, qw)."""
    qx, qy, qz, qw = quaternion
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def planar_pose(
    position: Sequence[float], orientation: Sequence[float], up_axis: str
) -> PlanarPose | None:
    """The planar pool-frame pose of a tracker pose (metres, quaternion (qx, qy, qz, qw));
    None when the pose holds no usable number (NaN or infinite, out of range, or a quaternion
    that is no rotation)."""
    px, py, _ = to_pool_frame(position, up_axis)
    qx, qy, qz = to_pool_frame(orientation[:3], up_axis)
    qw = orientation[3]
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not (
        abs(px) <= MAX_COORDINATE
        and abs(py) <= MAX_COORDINATE
        and MIN_QUATERNION_NORM <= norm < math.inf
    ):
        return None  # NaN fails every comparison; an infinite component makes the norm inf
    return PlanarPose(px, py, yaw_of((qx / norm, qy / norm, qz / norm, qw / norm)))


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (qx, qy, qz, qw) of a rotation by yaw [rad] about the pool's z axis."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def unwrap(previous: float, angle: float) -> float:
    """The branch of `angle` [rad] nearest `previous` [rad]: continues a series across +-pi."""
    return previous + wrap(angle - previous)
