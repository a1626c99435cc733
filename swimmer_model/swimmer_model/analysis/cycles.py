"""Analysis of a measured run: per-cycle motion, the model's prediction, the fitted delta.

The measured joint angles of each gait cycle are fed to the perfect-fluid model (the paper's
method: "measured and predicted motion were compared by feeding the measured joint angles
to the model") for any added-mass factor delta; the delta that best explains the measured
per-cycle displacements is fitted with its standard error. Pure numpy/scipy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from swimmer_model.analysis.cycle_boundaries import CycleBoundaries
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import predict_history

DELTA_BOUNDS = (1e-3, 1.0)
FIT_XTOL = 1e-6
DERIVATIVE_STEP = 1e-4  # relative step in delta for the standard error's sensitivity


@dataclass(frozen=True)
class MeasuredRun:
    """What the mocap saw, and the gait cycle each sample belongs to."""

    t: np.ndarray  # (K,) [s]
    pose: np.ndarray  # (K, 3) body pose (x, y, beta) [m, m, rad]
    theta: np.ndarray  # (K, N-1) [rad]
    theta_dot: np.ndarray  # (K, N-1) [rad/s]
    valid: np.ndarray  # (K,) bool
    cycle: np.ndarray  # (K,) gait cycle index, -1 before the first setpoint
    gait_id: np.ndarray  # (K,) str


@dataclass(frozen=True)
class CycleWindow:
    """The samples of one complete cycle: start index to the next cycle's first sample."""

    cycle: int
    gait_id: str
    first: int
    last: int  # inclusive: the first sample of the next cycle

    def indices(self, run: MeasuredRun) -> np.ndarray:
        span = np.arange(self.first, self.last + 1)
        return span[run.valid[span]]


def assign_cycles(
    sample_t: np.ndarray,
    set_t: np.ndarray,
    set_phase: np.ndarray,
    set_cycle: np.ndarray,
    set_gait: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Cycle and gait id of each sample, from the cycle starts the setpoints give (the same
    cut as the model node's)."""
    boundaries = CycleBoundaries()
    for i in np.argsort(set_t, kind='stable'):
        boundaries.add(float(set_t[i]), float(set_phase[i]), int(set_cycle[i]), str(set_gait[i]))
    index = np.searchsorted(np.array(boundaries.times), sample_t, side='right') - 1
    keys = boundaries.keys or [(-1, '')]
    cycle = np.array([keys[i][0] if i >= 0 else -1 for i in index], dtype=int)
    gait = np.array([keys[i][1] if i >= 0 else '' for i in index], dtype=object)
    return cycle, gait


def cycle_windows(run: MeasuredRun) -> list[CycleWindow]:
    """Every complete cycle of a gait (with an id), with valid samples at both ends."""
    key = np.char.add(run.gait_id.astype(str), np.char.add('#', run.cycle.astype(str)))
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    windows = []
    for a, b in zip(starts[:-1], starts[1:], strict=True):
        if run.gait_id[a] == '' or run.gait_id[a] != run.gait_id[b]:
            continue
        first = a + int(np.argmax(run.valid[a:b])) if run.valid[a:b].any() else None
        if first is None or not run.valid[b]:
            continue
        windows.append(CycleWindow(int(run.cycle[a]), str(run.gait_id[a]), first, int(b)))
    return windows


def measured_net(run: MeasuredRun, window: CycleWindow) -> np.ndarray:
    """Measured (dx, dy, dbeta) over the cycle, in the body frame at its start."""
    net = se2.compose(se2.inverse(run.pose[window.first]), run.pose[window.last])
    net[2] = (net[2] + np.pi) % (2 * np.pi) - np.pi
    return net


def predicted_trajectory(
    swimmer: Swimmer, run: MeasuredRun, window: CycleWindow
) -> tuple[np.ndarray, np.ndarray]:
    """Times and poses the model predicts over the cycle from its measured joint angles,
    anchored at the measured start pose."""
    idx = window.indices(run)
    traj = predict_history(
        swimmer, run.t[idx], run.theta[idx], run.theta_dot[idx], pose0=run.pose[window.first]
    )
    return traj.t, traj.pose


def predicted_net(swimmer: Swimmer, run: MeasuredRun, window: CycleWindow) -> np.ndarray:
    """Predicted (dx, dy, dbeta) over the cycle, in the body frame at its start."""
    _, pose = predicted_trajectory(swimmer, run, window)
    return se2.compose(se2.inverse(pose[0]), pose[-1])


@dataclass(frozen=True)
class DeltaFit:
    """The added-mass factor that best explains the measured per-cycle displacements."""

    delta: float
    stderr: float
    rms_residual: float  # [m] of dx, dy at the fitted delta
    cycles: int


def fit_delta(swimmer: Swimmer, runs: list[tuple[MeasuredRun, list[CycleWindow]]]) -> DeltaFit:
    """Least squares over every cycle of every run of the (dx, dy) residuals; the standard
    error from the residual variance and the sensitivity to delta."""
    cycles = [(run, w) for run, windows in runs for w in windows]
    if not cycles:
        raise ValueError('no complete cycle to fit delta on')
    measured = np.array([measured_net(run, w)[:2] for run, w in cycles]).ravel()

    def predicted(delta: float) -> np.ndarray:
        model = swimmer.with_delta(float(delta))
        return np.array([predicted_net(model, run, w)[:2] for run, w in cycles]).ravel()

    result = minimize_scalar(
        lambda d: float(np.sum((predicted(d) - measured) ** 2)),
        bounds=DELTA_BOUNDS,
        method='bounded',
        options={'xatol': FIT_XTOL},
    )
    delta = float(result.x)
    residual = predicted(delta) - measured
    dof = max(residual.size - 1, 1)
    sigma2 = float(residual @ residual) / dof
    h = DERIVATIVE_STEP * max(delta, 1e-2)
    lo, hi = max(delta - h, DELTA_BOUNDS[0]), min(delta + h, DELTA_BOUNDS[1])
    sensitivity = (predicted(hi) - predicted(lo)) / (hi - lo)
    information = float(sensitivity @ sensitivity)
    stderr = float(np.sqrt(sigma2 / information)) if information > 0 else float('inf')
    return DeltaFit(delta, stderr, float(np.sqrt(np.mean(residual**2))), len(cycles))
