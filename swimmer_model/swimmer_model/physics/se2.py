"""Planar rigid motions (x, y, beta): composition, exponential and bracket, vectorised.

A pose or displacement is an array (..., 3) = (x, y, beta) [length, length, rad];
a twist is a body-frame velocity times a duration (..., 3) = (u*dt, w*dt, Omega*dt).
"""

from __future__ import annotations

import math

import numpy as np


def rotate(beta: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R(beta) (x, y)."""
    c, s = np.cos(beta), np.sin(beta)
    return c * x - s * y, s * x + c * y


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a o b: displacement b expressed in the frame of pose a, then applied."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    x, y = rotate(a[..., 2], b[..., 0], b[..., 1])
    return np.stack([a[..., 0] + x, a[..., 1] + y, a[..., 2] + b[..., 2]], axis=-1)


def inverse(a: np.ndarray) -> np.ndarray:
    """a^-1, so that compose(a, inverse(a)) is the identity."""
    a = np.asarray(a, dtype=float)
    x, y = rotate(-a[..., 2], a[..., 0], a[..., 1])
    return np.stack([-x, -y, -a[..., 2]], axis=-1)


def exp(twist: np.ndarray) -> np.ndarray:
    """Displacement after moving with a constant body-frame twist (..., 3) for unit time."""
    twist = np.asarray(twist)
    u, w, angle = twist[..., 0], twist[..., 1], twist[..., 2]
    sin_term = np.sinc(angle / np.pi)  # sin(a)/a
    cos_term = 0.5 * angle * np.sinc(angle / (2.0 * np.pi)) ** 2  # (1 - cos a)/a
    return np.stack([sin_term * u - cos_term * w, cos_term * u + sin_term * w, angle], axis=-1)


def bracket(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Lie bracket [a, b] of twists (..., 3): (Omega_a J v_b - Omega_b J v_a, 0)."""
    a, b = np.asarray(a), np.asarray(b)
    x = -a[..., 2] * b[..., 1] + b[..., 2] * a[..., 1]
    y = a[..., 2] * b[..., 0] - b[..., 2] * a[..., 0]
    return np.stack([x, y, np.zeros_like(x)], axis=-1)


def wrap(angle):
    """An angle [rad] (a float or an array) wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
