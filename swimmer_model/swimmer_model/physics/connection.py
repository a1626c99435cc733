"""The local connection A(theta): body velocity from shape velocity
(swimmer_model/doc/model.md "Locked inertia and the local connection").

Zero body-frame momentum of bodies plus fluid gives v_b = A(theta) theta_dot with
A = -M_bb^{-1} M_bs. M_bb and M_bs are assembled in closed form from the link frames
(kinematics.py): link k moves with V_k = v + Omega*J r_k + sum_j S_kj theta_dot_j J (r_k - p_j),
and its translational metric in the base frame is R(phi_k) diag(d1, d2) R(phi_k)^T.
The 3x3 solve is done by cofactors, so a batch of a million shapes costs a few dozen array
operations. Real or complex joint angles are accepted (complex for Taylor coefficients).

Body velocity v_b = (u, w, Omega): linear velocity of the base link's centre in its own
frame [length/s] and its angular rate [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swimmer_model.physics.geometry import GeometryError, Swimmer
from swimmer_model.physics.kinematics import (
    ChainFrames,
    as_joint_major,
    chain_frames,
    chain_matrices,
)


@dataclass(frozen=True)
class LockedInertia:
    """Frames plus the metric terms that do not depend on theta_dot (joint-major arrays).

    g_xx, g_xy, g_yy: link translational metric in the base frame, (N, B) [mass];
    h_x, h_y: G_k J r_k, (N, B); inverse: the six entries of M_bb^{-1} (11, 12, 13, 22, 23, 33).
    """

    frames: ChainFrames
    g_xx: np.ndarray
    g_xy: np.ndarray
    g_yy: np.ndarray
    h_x: np.ndarray
    h_y: np.ndarray
    inverse: tuple[np.ndarray, ...]


def locked_inertia(swimmer: Swimmer, theta: np.ndarray) -> LockedInertia:
    """Assemble M_bb and its inverse for joint-major shapes theta (N-1, B) [rad]."""
    frames = chain_frames(swimmer, theta)
    diag = swimmer.link_inertia()
    mean = (0.5 * (diag[:, 0] + diag[:, 1]))[:, None]
    half_diff = (0.5 * (diag[:, 0] - diag[:, 1]))[:, None]
    c, s = frames.cos, frames.sin
    cos2 = half_diff * (c * c - s * s)
    g_xy = half_diff * (2.0 * c * s)
    g_xx = mean + cos2
    g_yy = mean - cos2
    rx, ry = frames.centre_x, frames.centre_y
    h_x = g_xy * rx - g_xx * ry
    h_y = g_yy * rx - g_xy * ry
    m11 = g_xx.sum(axis=0)
    m12 = g_xy.sum(axis=0)
    m22 = g_yy.sum(axis=0)
    m13 = h_x.sum(axis=0)
    m23 = h_y.sum(axis=0)
    m33 = (rx * h_y - ry * h_x).sum(axis=0) + diag[:, 2].sum()
    return LockedInertia(
        frames, g_xx, g_xy, g_yy, h_x, h_y, symmetric_inverse(m11, m12, m13, m22, m23, m33)
    )


def symmetric_inverse(m11, m12, m13, m22, m23, m33) -> tuple[np.ndarray, ...]:
    """Entries (11, 12, 13, 22, 23, 33) of the inverse of a batch of symmetric 3x3 matrices."""
    c11 = m22 * m33 - m23 * m23
    c12 = m13 * m23 - m12 * m33
    c13 = m12 * m23 - m13 * m22
    c22 = m11 * m33 - m13 * m13
    c23 = m12 * m13 - m11 * m23
    c33 = m11 * m22 - m12 * m12
    inv_det = 1.0 / (m11 * c11 + m12 * c12 + m13 * c13)
    return (
        c11 * inv_det,
        c12 * inv_det,
        c13 * inv_det,
        c22 * inv_det,
        c23 * inv_det,
        c33 * inv_det,
    )


def velocity_from_inertia(
    swimmer: Swimmer, locked: LockedInertia, theta_dot: np.ndarray
) -> np.ndarray:
    """Body velocity (3, B) for joint-major shape rates (N-1, B) or (N-1, 1) [rad/s]."""
    frames = locked.frames
    sign = chain_matrices(swimmer).rotation_sign
    rate = sign @ theta_dot  # link angular rates from the shape, (N, B)
    qx = sign @ (theta_dot * frames.joint_x)
    qy = sign @ (theta_dot * frames.joint_y)
    wx = qy - rate * frames.centre_y  # J (rate * r_k - q_k)
    wy = rate * frames.centre_x - qx
    p_x = (locked.g_xx * wx + locked.g_xy * wy).sum(axis=0)
    p_y = (locked.g_xy * wx + locked.g_yy * wy).sum(axis=0)
    p_w = (locked.h_x * wx + locked.h_y * wy).sum(axis=0) + swimmer.link_inertia()[:, 2] @ rate
    i11, i12, i13, i22, i23, i33 = locked.inverse
    return -np.stack(
        [
            i11 * p_x + i12 * p_y + i13 * p_w,
            i12 * p_x + i22 * p_y + i23 * p_w,
            i13 * p_x + i23 * p_y + i33 * p_w,
        ]
    )


def body_velocity_jm(swimmer: Swimmer, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """Body velocity (3, B) from joint-major theta, theta_dot of shape (N-1, B)."""
    return velocity_from_inertia(swimmer, locked_inertia(swimmer, theta), theta_dot)


def body_velocity(swimmer: Swimmer, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """Body velocity v_b = A(theta) theta_dot for shapes (..., N-1): returns (..., 3).

    theta [rad], theta_dot [rad/s]; result (u, w, Omega) [length/s, length/s, rad/s].
    """
    theta_jm, lead = as_joint_major(swimmer, theta)
    rate = np.asarray(theta_dot)
    if rate.shape != np.shape(theta):
        raise GeometryError(
            f'theta_dot shape {rate.shape} differs from theta shape {np.shape(theta)}'
        )
    rate_jm, _ = as_joint_major(swimmer, rate)
    return body_velocity_jm(swimmer, theta_jm, rate_jm).T.reshape(*lead, 3)


def connection(swimmer: Swimmer, theta: np.ndarray) -> np.ndarray:
    """The local connection A(theta) for shapes (..., N-1): returns (..., 3, N-1).

    Row order (u, w, Omega); column j maps theta_dot_j [rad/s] to the body velocity.
    """
    theta_jm, lead = as_joint_major(swimmer, theta)
    locked = locked_inertia(swimmer, theta_jm)
    unit = np.eye(swimmer.n_joints)
    columns = [
        velocity_from_inertia(swimmer, locked, unit[:, j : j + 1]) for j in range(swimmer.n_joints)
    ]
    stacked = np.stack(columns, axis=-1)  # (3, B, N-1)
    return np.moveaxis(stacked, 1, 0).reshape(*lead, 3, swimmer.n_joints)
