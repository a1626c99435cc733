"""One gait cycle of a measured run: its net motion, the model's prediction, its quality.

A cycle runs from one cycle start to the next (cycle_boundaries: times from the setpoints'
phases, never moved to a sample). The measured pose at a boundary is interpolated by the
cubic through the two valid samples on either side. The model is fed the measured joint
angles (the paper's method) along a shape path through the valid samples:

- between neighbouring samples (at most GAP_FACTOR nominal periods apart), the cubic
  Hermite of the recorded angles and rates, as the live model integrates;
- across a gap (frames lost or invalid) up to MAX_GAP long, the cubic through the two
  valid samples on each side, integrated in steps of one nominal period;
- across a longer gap, nothing: the cycle's prediction is invalid and it is excluded.

The model node (live), the run report and the sweep (offline) all cut and integrate cycles
here, so they give the same numbers. Pure numpy/scipy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.interpolate import make_interp_spline

from swimmer_model.analysis.cycle_boundaries import CycleBoundaries
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import interval_increments

GAP_FACTOR = 1.5  # an interval longer than this many nominal sample periods is a gap
MAX_GAP = 0.25  # [s] longest gap the shape path bridges
SIDE = 2  # valid samples on each side that an interpolation across a gap goes through


@dataclass(frozen=True)
class MeasuredRun:
    """What the mocap saw (one row per received state, in time order)."""

    t: np.ndarray  # (K,) [s]
    pose: np.ndarray  # (K, 3) body pose (x, y, beta) [m, m, rad]
    theta: np.ndarray  # (K, N-1) [rad]
    theta_dot: np.ndarray  # (K, N-1) [rad/s]
    valid: np.ndarray  # (K,) bool

    def period(self) -> float:
        """The nominal sample period [s]: the median interval between received states."""
        steps = np.diff(self.t)
        steps = steps[steps > 0]
        return float(np.median(steps)) if steps.size else math.nan


@dataclass(frozen=True)
class Quality:
    """How well the mocap covered a cycle, and why it is excluded if it is."""

    expected: int  # samples at the nominal rate over the cycle
    received: int  # states received in [start, end)
    invalid: int  # of which invalid (not integrated)
    longest_gap: float  # [s] longest time without a valid sample, boundaries included
    excluded: str  # '' when usable

    @property
    def lost(self) -> int:
        """Frames never received (expected - received, at least 0)."""
        return max(self.expected - self.received, 0)


@dataclass(frozen=True)
class ShapePath:
    """The joint angles over a cycle as intervals: ends (t, theta, rate) of each."""

    t0: np.ndarray  # (M,) [s]
    t1: np.ndarray
    theta0: np.ndarray  # (M, N-1) [rad]
    theta1: np.ndarray
    rate0: np.ndarray  # (M, N-1) [rad/s]
    rate1: np.ndarray


@dataclass(frozen=True)
class Cycle:
    """One cycle: where it lies, the measured net motion, the path to predict along."""

    position: int  # index in the CycleBoundaries
    index: int  # the generator's cycle counter
    gait_id: str
    start: float  # [s]
    end: float  # [s]
    start_pose: np.ndarray  # measured (x, y, beta) at the start, interpolated; NaN if unknown
    measured: np.ndarray  # (dx, dy, dbeta) in the body frame at the start; NaN if unknown
    quality: Quality
    path: ShapePath | None  # None: no prediction (a gap too long, no samples at an end)

    @property
    def usable(self) -> bool:
        return not self.quality.excluded


def cycles(run: MeasuredRun, boundaries: CycleBoundaries) -> list[Cycle]:
    """Every finished gait cycle of the run, usable or not (with the reason); the time
    before, between and after gaits (idle) is no cycle."""
    period = run.period()
    valid = np.flatnonzero(run.valid)
    found = []
    for i in range(len(boundaries.cycles) - 1):
        start, end = boundaries.times[i], boundaries.times[i + 1]
        if not boundaries.cycles[i].gait_id or end <= run.t[0] or start >= run.t[-1]:
            continue
        found.append(cycle_of(run, valid, i, boundaries, period))
    return found


def cycle_of(
    run: MeasuredRun, valid: np.ndarray, i: int, boundaries: CycleBoundaries, period: float
) -> Cycle:
    """The i-th cycle of the boundaries over a run (valid: indices of its valid samples)."""
    info = boundaries.cycles[i]
    start, end = boundaries.times[i], boundaries.times[i + 1]
    tv = run.t[valid]
    first = int(np.searchsorted(tv, start, side='right')) - 1  # last valid at or before start
    last = int(np.searchsorted(tv, end, side='left'))  # first valid at or after end
    inside = np.searchsorted(run.t, [start, end], side='left')
    received = int(inside[1] - inside[0])
    invalid = received - int(np.count_nonzero(run.valid[inside[0] : inside[1]]))
    span = tv[max(first, 0) : min(last, tv.size - 1) + 1]
    longest = float(np.max(np.diff(span))) if span.size > 1 else math.inf
    reason = boundaries.exclusion(i)
    nan = np.full(3, math.nan)
    start_pose = end_pose = None
    path = None
    if first < 0 or last >= tv.size:
        reason = reason or 'no valid mocap at ' + ('its start' if first < 0 else 'its end')
        longest = math.inf
    else:
        # The pose at a boundary is interpolated across at most MAX_GAP.
        if tv[first + 1] - tv[first] <= MAX_GAP:
            start_pose = _pose_at(run, valid, first, start)
        if tv[last] - tv[last - 1] <= MAX_GAP:
            end_pose = _pose_at(run, valid, last - 1, end)
        if longest > MAX_GAP:
            reason = reason or f'mocap gap {longest:.3f} s > {MAX_GAP} s'
        else:
            path = shape_path(run, valid, first, last, start, end, period)
    if start_pose is None or end_pose is None:
        measured = nan
    else:
        measured = se2.compose(se2.inverse(start_pose), end_pose)
        measured[2] = se2.wrap(measured[2])  # the measured heading may be wrapped
    quality = Quality(
        int(round((end - start) / period)) if period > 0 else 0,
        received,
        invalid,
        longest,
        reason,
    )
    return Cycle(
        i,
        info.index,
        info.gait_id,
        start,
        end,
        nan if start_pose is None else start_pose,
        measured,
        quality,
        path,
    )


def _side(valid: np.ndarray, lo: int, size: int) -> np.ndarray:
    """Positions (in valid) of up to SIDE valid samples each side of the pair (lo, lo + 1)."""
    return np.arange(max(lo - SIDE + 1, 0), min(lo + 1 + SIDE, size))


def _pose_at(run: MeasuredRun, valid: np.ndarray, lo: int, t: float) -> np.ndarray:
    """Measured pose at time t between the valid samples lo and lo + 1 (positions in valid):
    the cubic through two on each side, the heading unwrapped over them."""
    if run.t[valid[lo]] == t:
        return run.pose[valid[lo]].copy()
    rows = valid[_side(valid, lo, valid.size)]
    pose = run.pose[rows].copy()
    pose[:, 2] = np.unwrap(pose[:, 2])
    return _interpolant(run.t[rows], pose)(t)


def _interpolant(t: np.ndarray, y: np.ndarray):
    """The polynomial through the points (degree up to 3), in time relative to the first."""
    return _Shifted(make_interp_spline(t - t[0], y, k=min(3, t.size - 1)), float(t[0]))


@dataclass(frozen=True)
class _Shifted:
    spline: object
    t0: float

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        return self.spline(np.asarray(t) - self.t0, nu)


def _hermite(theta0, rate0, theta1, rate1, h, s) -> tuple[np.ndarray, np.ndarray]:
    """Value and rate of the cubic Hermite with the given end values at fraction s."""
    s = s[:, None]
    h = h[:, None]
    s2, s3 = s * s, s * s * s
    delta = theta1 - theta0
    value = (
        theta0 + (s3 - 2 * s2 + s) * h * rate0 + (3 * s2 - 2 * s3) * delta + (s3 - s2) * h * rate1
    )
    rate = ((6 * s - 6 * s2) * delta) / h + (3 * s2 - 4 * s + 1) * rate0 + (3 * s2 - 2 * s) * rate1
    return value, rate


def shape_path(
    run: MeasuredRun,
    valid: np.ndarray,
    first: int,
    last: int,
    start: float,
    end: float,
    period: float,
) -> ShapePath:
    """The joint angles from start to end [s] through the valid samples first .. last
    (positions in valid, first at or before start, last at or after end; gaps <= MAX_GAP)."""
    rows = valid[first : last + 1]
    t = run.t[rows]
    lo_t, hi_t = np.maximum(t[:-1], start), np.minimum(t[1:], end)
    keep = np.flatnonzero(hi_t > lo_t)
    h = np.diff(t)
    th, rate = run.theta[rows], run.theta_dot[rows]
    a, b = keep, keep + 1
    theta0, rate0 = _hermite(th[a], rate[a], th[b], rate[b], h[a], (lo_t[a] - t[a]) / h[a])
    theta1, rate1 = _hermite(th[a], rate[a], th[b], rate[b], h[a], (hi_t[a] - t[a]) / h[a])
    pieces = [[lo_t[a], hi_t[a], theta0, theta1, rate0, rate1]]
    gaps = keep[h[keep] > GAP_FACTOR * period]
    if gaps.size:
        bridged = np.isin(keep, gaps)
        pieces[0] = [column[~bridged] for column in pieces[0]]
        for g in gaps:
            pieces.append(bridge(run, valid, first + g, lo_t[g], hi_t[g], period))
    joined = [np.concatenate([p[k] for p in pieces]) for k in range(6)]
    order = np.argsort(joined[0], kind='stable')
    return ShapePath(*(column[order] for column in joined))


def bridge(run: MeasuredRun, valid: np.ndarray, lo: int, t0: float, t1: float, period: float):
    """Pieces of at most one period from t0 to t1 [s] along the cubic through the valid
    samples on both sides of the gap after position lo."""
    rows = valid[_side(valid, lo, valid.size)]
    curve = _interpolant(run.t[rows], run.theta[rows])
    knots = np.linspace(t0, t1, max(int(math.ceil((t1 - t0) / period - 1e-3)), 1) + 1)
    value, rate = curve(knots), curve(knots, 1)
    return [knots[:-1], knots[1:], value[:-1], value[1:], rate[:-1], rate[1:]]


def shape_columns(paths: list[ShapePath]) -> list[np.ndarray]:
    """The paths' pieces end to end: t0, t1, theta0, theta1, rate0, rate1."""
    return [np.concatenate([getattr(p, f.name) for p in paths]) for f in fields(ShapePath)]


def chained_poses(paths: list[ShapePath], steps: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per path, knot times and poses from its first, given every path's steps in turn."""
    # One chain of poses through every interval; a path's poses are relative to its first.
    beta = np.concatenate([[0.0], np.cumsum(steps[:, 2])])
    dx, dy = se2.rotate(beta[:-1], steps[:, 0], steps[:, 1])
    chain = np.stack(
        [np.concatenate([[0.0], np.cumsum(dx)]), np.concatenate([[0.0], np.cumsum(dy)]), beta],
        axis=1,
    )
    out, at = [], 0
    for path in paths:
        m = path.t0.size
        poses = se2.compose(se2.inverse(chain[at]), chain[at : at + m + 1])
        out.append((np.concatenate([path.t0[:1], path.t1]), poses))
        at += m
    return out


def predicted_poses(
    swimmer: Swimmer, paths: list[ShapePath]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per path: knot times (M+1,) [s] and poses (M+1, 3) predicted from the identity at its
    start, all paths integrated in one vectorised pass."""
    t0, t1, theta0, theta1, rate0, rate1 = shape_columns(paths)
    return chained_poses(paths, interval_increments(swimmer, t1 - t0, theta0, theta1, rate0, rate1))


def predicted_nets(swimmer: Swimmer, paths: list[ShapePath]) -> np.ndarray:
    """(dx, dy, dbeta) the model predicts over each path, in the body frame at its start."""
    return np.array([poses[-1] for _, poses in predicted_poses(swimmer, paths)]).reshape(-1, 3)
