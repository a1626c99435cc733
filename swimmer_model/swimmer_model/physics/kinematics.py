"""Chain kinematics: link angles, link centres and joint positions in the base link's frame.

Everything here is linear algebra on constant incidence matrices of the chain, so it
vectorises over any batch of shapes and works for complex joint angles too (asymptotics.py
takes Taylor coefficients by evaluating on complex circles).

Internal layout: joint-major arrays, theta of shape (N-1, B) and link quantities (N, B),
so that the small chain dimension is first and the batch is contiguous.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from swimmer_model.physics.geometry import GeometryError, Swimmer


@dataclass(frozen=True)
class ChainMatrices:
    """Constant matrices of a chain with a given base link.

    rotation_sign[k, j] = d(beta_k - beta_base)/d(theta_j): +1 for joints between the base
    and link k on the far side, -1 on the near side, 0 otherwise (swimmer_model/doc/model.md
    chain convention).
    centre_from_offsets[k, i]: link centre r_k = sum_i C[k, i] * l_i * e(phi_i).
    joint_from_offsets[j, i]: joint position p_j = sum_i P[j, i] * l_i * e(phi_i).
    """

    rotation_sign: np.ndarray
    centre_from_offsets: np.ndarray
    joint_from_offsets: np.ndarray


@lru_cache(maxsize=64)
def _chain_matrices(n_links: int, base: int) -> ChainMatrices:
    n_joints = n_links - 1
    sign = np.zeros((n_links, n_joints))
    centre = np.zeros((n_links, n_links))
    for k in range(n_links):
        for j in range(n_joints):
            if base <= j < k:
                sign[k, j] = 1.0
            elif k <= j < base:
                sign[k, j] = -1.0
        if k != base:
            direction = 1.0 if k > base else -1.0
            inner, outer = sorted((base, k))
            centre[k, inner : outer + 1] = 2.0 * direction
            centre[k, base] = direction
            centre[k, k] = direction
    joint = centre[:n_joints].copy()
    joint[np.arange(n_joints), np.arange(n_joints)] += 1.0
    for matrix in (sign, centre, joint):
        matrix.setflags(write=False)
    return ChainMatrices(sign, centre, joint)


def chain_matrices(swimmer: Swimmer) -> ChainMatrices:
    """The chain's constant matrices (cached per link count and base link)."""
    return _chain_matrices(swimmer.n_links, swimmer.base_link)


@dataclass(frozen=True)
class ChainFrames:
    """Link frames of a batch of shapes in the base frame, joint-major layout.

    angle, cos, sin, centre_x, centre_y: (N, B); joint_x, joint_y: (N-1, B) [rad, length].
    """

    angle: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    centre_x: np.ndarray
    centre_y: np.ndarray
    joint_x: np.ndarray
    joint_y: np.ndarray


def chain_frames(swimmer: Swimmer, theta: np.ndarray) -> ChainFrames:
    """Frames for joint-major joint angles theta of shape (N-1, B) [rad]."""
    mats = chain_matrices(swimmer)
    angle = mats.rotation_sign @ theta
    cos, sin = np.cos(angle), np.sin(angle)
    offsets = swimmer.l[:, None]
    lc, ls = offsets * cos, offsets * sin
    return ChainFrames(
        angle,
        cos,
        sin,
        mats.centre_from_offsets @ lc,
        mats.centre_from_offsets @ ls,
        mats.joint_from_offsets @ lc,
        mats.joint_from_offsets @ ls,
    )


def as_joint_major(swimmer: Swimmer, theta: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    """Shapes (..., N-1) as a joint-major (N-1, B) array plus the leading shape."""
    theta = np.asarray(theta)
    if theta.ndim == 0 or theta.shape[-1] != swimmer.n_joints:
        raise GeometryError(
            f'joint angles must have a last axis of length {swimmer.n_joints}, '
            f'got shape {theta.shape}'
        )
    lead = theta.shape[:-1]
    if not np.issubdtype(theta.dtype, np.complexfloating):
        theta = theta.astype(float, copy=False)
    return theta.reshape(-1, swimmer.n_joints).T, lead


def link_poses(swimmer: Swimmer, theta: np.ndarray) -> np.ndarray:
    """Link centre poses (x, y, angle) in the base frame for shapes (..., N-1): (..., N, 3)."""
    theta_jm, lead = as_joint_major(swimmer, theta)
    frames = chain_frames(swimmer, theta_jm)
    poses = np.stack([frames.centre_x, frames.centre_y, frames.angle], axis=-1)  # (N, B, 3)
    return np.moveaxis(poses, 0, 1).reshape(*lead, swimmer.n_links, 3)


def joint_positions(swimmer: Swimmer, theta: np.ndarray) -> np.ndarray:
    """Joint positions (x, y) in the base frame for shapes (..., N-1): (..., N-1, 2)."""
    theta_jm, lead = as_joint_major(swimmer, theta)
    frames = chain_frames(swimmer, theta_jm)
    points = np.stack([frames.joint_x, frames.joint_y], axis=-1)
    return np.moveaxis(points, 0, 1).reshape(*lead, swimmer.n_joints, 2)
