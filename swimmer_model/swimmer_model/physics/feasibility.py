"""Which gaits a real chain can follow (swimmer_model/doc/model.md "Feasibility").

Two rules, chosen by the geometry:
- "overlap" (every link stops short of its joints, l_k > a_k): a gait is feasible when no two
  links overlap at any time of the cycle. The overlap test is the Perram-Wertheim contact
  function of two ellipses, F = max_lambda lambda(1-lambda) r^T ((1-lambda)A_i + lambda A_j)^-1 r:
  sqrt(F) is the common scale factor at which the ellipses would touch (> 1: apart).
- "amplitude" (links touch at the joints, a_k = l_k, the paper's 3-link theory): overlap says
  nothing there, so a gait is feasible while every joint angle stays below pi in magnitude.
The "forward direction" condition of the paper is a property of the objective, not of the
gait, and lives in optimize.py.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.gaits.families import Gait
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import as_joint_major, chain_frames

AMPLITUDE_LIMIT = math.pi
"""Largest joint angle magnitude of the amplitude rule [rad]."""

RULE_OVERLAP = 'overlap'
RULE_AMPLITUDE = 'amplitude'

CYCLE_SAMPLES = 128
"""Shapes per cycle at which a gait's overlap is checked."""

GOLDEN_ITERATIONS = 24
"""Golden-section steps for the contact function's maximum over lambda: the bracket
shrinks to 0.618^24 = 1e-5, and F, flat at its maximum, is then exact to ~1e-10."""

NEIGHBOUR_SCAN_POINTS = 721
NEIGHBOUR_BISECTIONS = 50
"""Scan of a neighbour pair's joint angle over [0, pi] (0.25 degree steps), then bisection."""

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def rule(swimmer: Swimmer) -> str:
    """The feasibility rule that applies to this geometry."""
    return RULE_OVERLAP if swimmer.links_have_gaps else RULE_AMPLITUDE


@lru_cache(maxsize=64)
def _pairs(swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    """Link pairs to test: all pairs except neighbours whose tips both sit on their joint."""
    first, second = [], []
    for i in range(swimmer.n_links):
        for j in range(i + 1, swimmer.n_links):
            touching = j == i + 1 and not swimmer.links[i].has_gap and not swimmer.links[j].has_gap
            if not touching:
                first.append(i)
                second.append(j)
    return np.array(first, dtype=int), np.array(second, dtype=int)


def _pair_geometry(
    swimmer: Swimmer, theta: np.ndarray, pairs: tuple[np.ndarray, np.ndarray]
) -> tuple[tuple[np.ndarray, ...], ...]:
    """Ellipse matrices (xx, xy, yy) of both links of each pair and their centre offset,
    each (P, B), for joint-major shapes (N-1, B)."""
    frames = chain_frames(swimmer, theta)
    i, j = pairs
    a2, b2 = swimmer.a[:, None] ** 2, swimmer.b[:, None] ** 2
    c, s = frames.cos, frames.sin
    sxx, sxy, syy = a2 * c * c + b2 * s * s, (a2 - b2) * c * s, a2 * s * s + b2 * c * c
    offset = (frames.centre_x[j] - frames.centre_x[i], frames.centre_y[j] - frames.centre_y[i])
    return (sxx[i], sxy[i], syy[i]), (sxx[j], sxy[j], syy[j]), offset


def _max_contact(
    first: tuple[np.ndarray, ...], second: tuple[np.ndarray, ...], offset: tuple[np.ndarray, ...]
) -> np.ndarray:
    """max over lambda of the contact function, elementwise (golden section: F is concave)."""
    rx, ry = offset

    def contact(lam: np.ndarray) -> np.ndarray:
        mxx, mxy, myy = ((1 - lam) * p + lam * q for p, q in zip(first, second, strict=True))
        quad = (myy * rx * rx - 2 * mxy * rx * ry + mxx * ry * ry) / (mxx * myy - mxy * mxy)
        return lam * (1 - lam) * quad

    lo, hi = np.zeros_like(rx), np.ones_like(rx)
    left, right = hi - _GOLDEN, lo + _GOLDEN
    f_left, f_right = contact(left), contact(right)
    for _ in range(GOLDEN_ITERATIONS):
        move_right = f_left < f_right
        lo = np.where(move_right, left, lo)
        hi = np.where(move_right, hi, right)
        left_new = np.where(move_right, right, hi - _GOLDEN * (hi - lo))
        right_new = np.where(move_right, lo + _GOLDEN * (hi - lo), left)
        f_new = contact(np.where(move_right, right_new, left_new))
        f_left, f_right = (
            np.where(move_right, f_right, f_new),
            np.where(move_right, f_new, f_left),
        )
        left, right = left_new, right_new
    return np.maximum(f_left, f_right)


def contact_scale(swimmer: Swimmer, theta: ArrayLike) -> np.ndarray:
    """sqrt of the contact function per tested link pair for shapes (..., N-1): (..., P).

    Greater than 1 where the two ellipses are apart, below 1 where they overlap.
    """
    theta_jm, lead = as_joint_major(swimmer, np.asarray(theta, dtype=float))
    scale = np.sqrt(_max_contact(*_pair_geometry(swimmer, theta_jm, _pairs(swimmer))))
    return scale.T.reshape(*lead, scale.shape[0])


@lru_cache(maxsize=64)
def _neighbour_limits(swimmer: Swimmer) -> dict[int, tuple[float, float]]:
    """Joint-angle interval (lower, upper) [rad] inside which neighbours j, j+1 are apart.

    Their relative pose depends on theta_j alone, so the contact reduces to an interval of
    that angle: found by a scan of [-pi, pi] and bisection. Joints whose apart set is not a
    single interval around 0 are left out (the general test handles them).
    """
    first, second = _pairs(swimmer)
    limits = {}
    for pair, (i, j) in enumerate(zip(first, second, strict=True)):
        if j != i + 1:
            continue

        def apart(angle: np.ndarray, joint: int = i, index: int = pair) -> np.ndarray:
            theta = np.zeros((np.size(angle), swimmer.n_joints))
            theta[:, joint] = angle
            return contact_scale(swimmer, theta)[:, index] > 1.0

        bounds = []
        for sign in (-1.0, 1.0):
            scan = sign * np.linspace(0.0, math.pi, NEIGHBOUR_SCAN_POINTS)
            ok = apart(scan)
            crossing = int(np.argmin(ok)) if not ok.all() else None
            if crossing is not None and ok[crossing:].any():
                break  # apart again further out: not an interval
            if crossing is None:
                bounds.append(sign * math.pi)
                continue
            inside, outside = scan[crossing - 1], scan[crossing]
            for _ in range(NEIGHBOUR_BISECTIONS):
                middle = 0.5 * (inside + outside)
                inside, outside = (
                    (middle, outside) if apart(np.array([middle]))[0] else (inside, middle)
                )
            bounds.append(float(inside))
        if len(bounds) == 2:
            limits[int(i)] = (bounds[0], bounds[1])
    return limits


def _overlapping(swimmer: Swimmer, theta: np.ndarray) -> np.ndarray:
    """Whether any tested pair overlaps, for joint-major shapes (N-1, B): bool (B,).

    Neighbours by their joint-angle interval; other pairs, for shapes not already out, by
    circumscribed and inscribed circles and, where those do not settle it, the contact
    function.
    """
    limits = _neighbour_limits(swimmer)
    hit = np.zeros(theta.shape[1], dtype=bool)
    for joint, (lower, upper) in limits.items():
        angle = np.mod(theta[joint] + math.pi, 2.0 * math.pi) - math.pi
        hit |= (angle <= lower) | (angle >= upper)
    first, second = _pairs(swimmer)
    general = np.array(
        [not (j == i + 1 and int(i) in limits) for i, j in zip(first, second, strict=True)],
        dtype=bool,
    )
    rest = np.flatnonzero(~hit)
    if not general.any() or rest.size == 0:
        return hit
    pairs = (first[general], second[general])
    geometry_i, geometry_j, offset = _pair_geometry(swimmer, theta[:, rest], pairs)
    distance = np.hypot(*offset)
    outer, inner = np.maximum(swimmer.a, swimmer.b), np.minimum(swimmer.a, swimmer.b)
    apart = distance >= (outer[pairs[0]] + outer[pairs[1]])[:, None]
    touching = distance < (inner[pairs[0]] + inner[pairs[1]])[:, None]
    unsure = ~(apart | touching)
    if np.any(unsure):
        geometry_i, geometry_j, offset = (
            tuple(p[unsure] for p in parts) for parts in (geometry_i, geometry_j, offset)
        )
        touching[unsure] = _max_contact(geometry_i, geometry_j, offset) < 1.0
    hit[rest] = np.any(touching, axis=0)
    return hit


def shapes_feasible(swimmer: Swimmer, theta: ArrayLike) -> np.ndarray:
    """Feasibility of individual shapes (..., N-1) under the swimmer's rule: bool (...)."""
    theta = np.asarray(theta, dtype=float)
    if rule(swimmer) == RULE_AMPLITUDE:
        return np.all(np.abs(theta) < AMPLITUDE_LIMIT, axis=-1)
    if _pairs(swimmer)[0].size == 0:
        return np.ones(theta.shape[:-1], dtype=bool)
    theta_jm, lead = as_joint_major(swimmer, theta)
    return ~_overlapping(swimmer, theta_jm).reshape(lead)


def harmonic_feasible(
    swimmer: Swimmer,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None = None,
    samples: int = CYCLE_SAMPLES,
) -> np.ndarray:
    """Feasibility of harmonic gaits, parameters broadcast to (..., N-1): bool (...).

    The amplitude rule is exact (max |theta_k| = |offset_k| + |amplitude_k|); the overlap
    rule checks `samples` shapes per cycle.
    """
    offsets = 0.0 if offsets is None else offsets
    amp, ph, off = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (amplitudes, phases, offsets))
    )
    if rule(swimmer) == RULE_AMPLITUDE:
        return np.all(np.abs(off) + np.abs(amp) < AMPLITUDE_LIMIT, axis=-1)
    s = 2.0 * math.pi * np.arange(samples) / samples
    theta = off[..., None, :] + amp[..., None, :] * np.cos(s[:, None] + ph[..., None, :])
    return np.all(shapes_feasible(swimmer, theta), axis=-1)


def gait_feasible(swimmer: Swimmer, gait: Gait, samples: int = CYCLE_SAMPLES) -> bool:
    """Feasibility of one periodic gait, checked at `samples` shapes over a period."""
    t = np.arange(samples) * (gait.period / samples)
    return bool(np.all(shapes_feasible(swimmer, gait.theta(t))))
