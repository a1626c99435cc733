"""Fitting model parameters to measured per-cycle motion, with honest uncertainties.

A `CycleModel` predicts the per-cycle (dx, dy, dbeta) of a set of cycles from a vector of
parameters (each with its bounds); `fit` finds the values that minimise the (dx, dy)
residuals by bounded least squares and says how good the answer is: each value's standard
error (from the Jacobian and the residual variance), whether it sits at a bound, the rms
residual against the measurement noise, and warnings when the fit should not be believed.
The perfect-fluid model with delta is one such model; another fitted parameter is another
`Parameter` in a model's tuple. Pure numpy/scipy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from swimmer_model.analysis.cycles import MeasuredRun, ShapePath
from swimmer_model.analysis.delta_paths import DeltaPaths
from swimmer_model.physics.geometry import Swimmer

DELTA_BOUNDS = (1e-3, 1.0)
AT_BOUND = 1e-3  # a value within this fraction of its range from a bound sits at it
RESIDUAL_NOISE_RATIO = 3.0  # residual rms above this many times the noise: not explained
RESIDUAL_FLOOR = 0.01  # ... and above this fraction of the rms measured motion
GAP_SPAN = 1.5  # neighbour intervals longer than this many periods: not used for the noise


@dataclass(frozen=True)
class Parameter:
    """A fitted parameter: its name, bounds and starting value."""

    name: str
    bounds: tuple[float, float]
    initial: float
    unit: str = ''


@dataclass(frozen=True)
class CycleModel:
    """Predicted per-cycle (dx, dy, dbeta) (C, 3) [m, m, rad] from parameter values."""

    parameters: tuple[Parameter, ...]
    predict: Callable[[np.ndarray], np.ndarray]


def perfect_fluid(swimmer: Swimmer, paths: list[ShapePath]) -> CycleModel:
    """The perfect-fluid model fed the measured joint angles, with delta fitted."""
    family = DeltaPaths(swimmer, paths)
    return CycleModel(
        (Parameter('delta', DELTA_BOUNDS, 0.1),), lambda values: family.nets(float(values[0]))
    )


@dataclass(frozen=True)
class Estimate:
    """One fitted value."""

    name: str
    value: float
    stderr: float
    at_bound: bool
    bounds: tuple[float, float]


@dataclass(frozen=True)
class Fit:
    """The outcome of a fit, good or not."""

    estimates: tuple[Estimate, ...]
    cycles: int
    residual_rms: float  # [m] of the dx, dy residuals at the fitted values
    noise_rms: float  # [m] expected rms of a per-cycle dx or dy from the mocap noise alone
    measured_rms: float  # [m] rms of the measured dx, dy
    warnings: tuple[str, ...]

    def __getitem__(self, name: str) -> Estimate:
        return next(e for e in self.estimates if e.name == name)


def fit(model: CycleModel, measured: np.ndarray, noise_rms: float) -> Fit:
    """Bounded least squares of the (dx, dy) residuals over the cycles (measured (C, 3))."""
    measured = np.asarray(measured, dtype=float).reshape(-1, 3)
    if measured.shape[0] == 0:
        raise ValueError('no usable cycle to fit on')
    target = measured[:, :2].ravel()

    def residual(values: np.ndarray) -> np.ndarray:
        return model.predict(values)[:, :2].ravel() - target

    lower = np.array([p.bounds[0] for p in model.parameters])
    upper = np.array([p.bounds[1] for p in model.parameters])
    result = least_squares(
        residual,
        np.array([p.initial for p in model.parameters]),
        bounds=(lower, upper),
        x_scale=upper - lower,
        xtol=1e-10,
        ftol=1e-12,
        gtol=1e-12,
    )
    res = result.fun
    dof = max(res.size - len(model.parameters), 1)
    sigma2 = float(res @ res) / dof
    try:
        covariance = np.linalg.inv(result.jac.T @ result.jac) * sigma2
        stderr = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    except np.linalg.LinAlgError:
        stderr = np.full(len(model.parameters), math.inf)
    estimates, warnings = [], []
    for k, p in enumerate(model.parameters):
        value = float(result.x[k])
        span = p.bounds[1] - p.bounds[0]
        bound = min(p.bounds, key=lambda b: abs(value - b))
        at_bound = bool(result.active_mask[k]) or abs(value - bound) <= AT_BOUND * span
        estimates.append(Estimate(p.name, value, float(stderr[k]), at_bound, p.bounds))
        if at_bound:
            warnings.append(
                f'{p.name} = {value:.4g} sits at its bound {bound:g}: the data want a value '
                f'outside [{p.bounds[0]:g}, {p.bounds[1]:g}], so neither it nor its error holds'
            )
    rms = float(np.sqrt(np.mean(res**2)))
    measured_rms = float(np.sqrt(np.mean(target**2)))
    if rms > RESIDUAL_NOISE_RATIO * noise_rms and rms > RESIDUAL_FLOOR * measured_rms:
        warnings.append(
            f'residual {rms * 1e3:.3g} mm is {rms / max(noise_rms, 1e-300):.3g} times the '
            f'measurement noise {noise_rms * 1e3:.2g} mm: the model does not explain the data'
        )
    return Fit(tuple(estimates), measured.shape[0], rms, noise_rms, measured_rms, tuple(warnings))


def pose_noise(run: MeasuredRun) -> float:
    """Standard deviation [m] of the mocap position noise: each valid sample against the
    cubic through its two valid neighbours on each side (at their own times), the residual
    of pure noise sigma having variance sigma^2 (1 + sum of the squared cubic weights)."""
    rows = np.flatnonzero(run.valid)
    if rows.size < 5:
        return math.nan
    t = run.t[rows]
    centre = np.arange(2, rows.size - 2)
    near = np.stack([centre - 2, centre - 1, centre + 1, centre + 2])  # (4, M)
    span = t[near[3]] - t[near[0]]
    keep = span <= 4 * GAP_SPAN * run.period()  # neighbours, not samples across a gap
    centre, near = centre[keep], near[:, keep]
    weights = np.ones((4, centre.size))
    for i in range(4):
        for j in range(4):
            if i != j:
                weights[i] *= (t[centre] - t[near[j]]) / (t[near[i]] - t[near[j]])
    pose = run.pose[rows, :2]
    residual = pose[centre] - np.einsum('im,imk->mk', weights, pose[near])
    scale = 1.0 + np.sum(weights**2, axis=0)
    if not centre.size:
        return math.nan
    return float(np.sqrt(np.mean(residual**2 / scale[:, None])))


def cycle_noise(run: MeasuredRun) -> float:
    """Expected rms [m] of a per-cycle dx or dy from position noise at both of its ends."""
    return math.sqrt(2.0) * pose_noise(run)
