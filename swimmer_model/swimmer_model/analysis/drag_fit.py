"""Fit the model to measured runs: delta alone, or delta with drag (swimmer_model doc/dynamics.md).

Each run is one continuous joint-angle history with its measured per-cycle displacements.
The model with drag has memory (the momentum carries over from cycle to cycle), so it is
integrated over the whole run from rest and cut at the cycle windows; the perfect fluid has
none, so for it this is the per-cycle prediction. The drag is a template resistance (the
links' drag from their geometry at a nominal draft) whose quadratic and linear parts are
scaled by fitted factors. Least squares on the cycles' (dx, dy); standard errors from the
Jacobian and the residual variance. Which model explains the data: the residual against the
measurement noise (the scatter of successive cycles). Pure numpy/scipy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from swimmer_model.analysis.cycles import Cycle, MeasuredRun
from swimmer_model.analysis.fit import CycleModel, Parameter
from swimmer_model.physics import se2
from swimmer_model.physics.batch import net_motion_harmonic
from swimmer_model.physics.drag import LinkResistance
from swimmer_model.physics.dynamics import forced_history, harmonic_motion
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import predict_history

DELTA_BOUNDS = (1e-3, 1.0)
SCALE_BOUNDS = (0.0, 5.0)
PARAMETERS = ('delta', 'quadratic', 'linear')
EXPLAINED = 2.0
"""A model explains the data when its rms residual is within this many noise levels."""


@dataclass(frozen=True)
class RunCycles:
    """One run: samples t (K,) [s], theta and theta_dot (K, N-1) [rad, rad/s], and its cycle
    windows as sample index pairs (first, last) with the measured (dx, dy) (C, 2) [m] in the
    body frame at each cycle's start. Samples must be valid (drop occluded ones first)."""

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    windows: tuple[tuple[int, int], ...]
    measured: np.ndarray


@dataclass(frozen=True)
class ModelFit:
    """Fitted parameters by name with their standard errors, the rms residual [m] of the
    cycles' (dx, dy), the noise [m] it is judged against, and the cycle count."""

    values: dict[str, float]
    stderr: dict[str, float]
    rms_residual: float
    noise: float
    cycles: int

    @property
    def explains(self) -> bool:
        """True when the residual is within EXPLAINED noise levels."""
        return self.rms_residual <= EXPLAINED * self.noise

    def line(self) -> str:
        """One line: parameters +- errors, residual against noise, verdict."""
        fitted = ', '.join(f'{k} = {v:.4g} +- {self.stderr[k]:.2g}' for k, v in self.values.items())
        verdict = 'explains the data' if self.explains else 'does not explain the data'
        return (
            f'{fitted}: rms residual {1e3 * self.rms_residual:.2f} mm against noise '
            f'{1e3 * self.noise:.2f} mm over {self.cycles} cycles ({verdict})'
        )


def predicted_cycles(
    swimmer: Swimmer, resistance: LinkResistance | None, run: RunCycles, stride: int = 1
) -> np.ndarray:
    """Predicted (dx, dy) (C, 2) of a run's cycles: one integration from rest over the run
    (every `stride`-th sample and every window end), cut at the windows."""
    keep = np.zeros(run.t.size, dtype=bool)
    keep[::stride] = True
    for first, last in run.windows:
        keep[[first, last]] = True
    index = np.flatnonzero(keep)
    t, theta, rate = run.t[index], run.theta[index], run.theta_dot[index]
    if resistance is None or not resistance.nonzero:  # no memory: the vectorised model
        pose = predict_history(swimmer, t, theta, rate).pose
    else:
        pose = forced_history(swimmer, resistance, t, theta, theta_dot=rate).pose
    position = {sample: k for k, sample in enumerate(index)}
    nets = [
        se2.compose(se2.inverse(pose[position[first]]), pose[position[last]])[:2]
        for first, last in run.windows
    ]
    return np.array(nets).reshape(-1, 2)


def measurement_noise(runs: Sequence[RunCycles]) -> float:
    """Noise of one measured dx or dy [m] from the scatter of successive cycles of each run:
    second differences m[k+1] - 2 m[k] + m[k-1] have variance 6 sigma^2 and ignore a slow
    trend (the momentum of a swimmer in drag settling over several cycles)."""
    second = [np.diff(r.measured, n=2, axis=0) for r in runs if len(r.windows) >= 3]
    count = sum(d.size for d in second)
    if count == 0:
        return math.nan
    return float(math.sqrt(sum(float((d**2).sum()) for d in second) / (6.0 * count)))


def fit_model(
    swimmer: Swimmer,
    runs: Sequence[RunCycles],
    template: LinkResistance | None = None,
    free: Sequence[str] = ('delta',),
    stride: int = 1,
) -> ModelFit:
    """Fit the free parameters (of 'delta', 'quadratic', 'linear': delta and the scales of
    the template's quadratic and linear drag) to the runs' measured cycles. swimmer carries
    the model's geometry (and the template's immersed depths); fixed scales are 1 when a
    template is given, 0 without one."""
    unknown = sorted(set(free) - set(PARAMETERS))
    if unknown or not free:
        raise ValueError(f'free parameters must be some of {PARAMETERS}, got {tuple(free)}')
    if template is None and set(free) & {'quadratic', 'linear'}:
        raise ValueError('fitting drag needs a template resistance')
    if not any(r.windows for r in runs):
        raise ValueError('no complete cycle to fit the model on')
    measured = np.concatenate([r.measured.ravel() for r in runs])
    fixed = {'delta': swimmer.delta, 'quadratic': 1.0, 'linear': 1.0}
    names = [p for p in PARAMETERS if p in free]

    def model(x: np.ndarray) -> np.ndarray:
        values = {**fixed, **dict(zip(names, x, strict=True))}
        resistance = (
            None if template is None else template.scaled(values['linear'], values['quadratic'])
        )
        body = swimmer.with_delta(float(values['delta']))
        return np.concatenate([predicted_cycles(body, resistance, r, stride).ravel() for r in runs])

    bounds = np.array([DELTA_BOUNDS if n == 'delta' else SCALE_BOUNDS for n in names]).T
    start = np.array([min(max(fixed[n], bounds[0][i]), bounds[1][i]) for i, n in enumerate(names)])
    result = least_squares(
        lambda x: model(x) - measured, start, bounds=bounds, diff_step=1e-3, xtol=1e-6
    )
    residual = result.fun
    dof = max(residual.size - len(names), 1)
    sigma2 = float(residual @ residual) / dof
    try:
        covariance = np.linalg.inv(result.jac.T @ result.jac) * sigma2
        errors = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    except np.linalg.LinAlgError:
        errors = np.full(len(names), math.inf)
    return ModelFit(
        {n: float(v) for n, v in zip(names, result.x, strict=True)},
        {n: float(e) for n, e in zip(names, errors, strict=True)},
        float(np.sqrt(np.mean(residual**2))),
        measurement_noise(runs),
        sum(len(r.windows) for r in runs),
    )


@dataclass(frozen=True)
class FrequencyCurves:
    """The two models' net displacement per cycle (F, 3) [m, m, rad] at gait frequencies
    (F,) [Hz]: the perfect fluid (the same at every frequency) and the model with drag
    (its steady cycle, after `cycles` - 1 from rest)."""

    frequency: np.ndarray
    perfect: np.ndarray
    drag: np.ndarray


def model_against_frequency(
    swimmer: Swimmer,
    amplitudes: np.ndarray,
    phases: np.ndarray,
    offsets: np.ndarray | None,
    frequency: Sequence[float],
    perfect_delta: float,
    drag_values: dict[str, float],
    template: LinkResistance,
    cycles: int = 4,
) -> FrequencyCurves:
    """The frequency experiment's model curves for a harmonic gait (parameters (N-1,) [rad]):
    the perfect fluid at perfect_delta and the drag model at its fitted values (delta,
    quadratic and linear scales of the template; swimmer carries the template's depths)."""
    frequency = np.asarray(frequency, dtype=float)
    perfect = net_motion_harmonic(swimmer.with_delta(perfect_delta), amplitudes, phases, offsets)
    flat = np.array([perfect.X, perfect.Y, perfect.dbeta], dtype=float)
    values = {'delta': swimmer.delta, 'quadratic': 1.0, 'linear': 1.0, **drag_values}
    nets = harmonic_motion(
        swimmer.with_delta(values['delta']),
        template.scaled(values['linear'], values['quadratic']),
        amplitudes,
        phases,
        offsets,
        frequency,
        cycles=cycles,
    )
    return FrequencyCurves(frequency, np.tile(flat, (frequency.size, 1)), nets[:, -1])


RESAMPLE_STEP = 0.01
"""[s] the drag model's integration step along a measured run (the mocap's 100 Hz)."""
NOMINAL_DRAFT = 0.003
"""[m] the template's immersed depth of every link (the prototypes float 2-7 mm deep): the
fitted quadratic scale is a factor on the literature coefficients whatever the draft (form
drag and inertia both scale with it), the linear one is relative to this draft."""
DRAG_PARAMETERS = (
    Parameter('delta', DELTA_BOUNDS, 0.1),
    Parameter('quadratic', SCALE_BOUNDS, 1.0),
    Parameter('linear', SCALE_BOUNDS, 1.0),
)


def drag_template(swimmer: Swimmer, draft: float = NOMINAL_DRAFT) -> tuple[Swimmer, LinkResistance]:
    """The swimmer at a uniform draft [m] and its links' drag there (literature values)."""
    immersed = swimmer.immersed((draft,) * swimmer.n_links)
    return immersed, LinkResistance.from_geometry(immersed)


def run_prediction(
    swimmer: Swimmer,
    resistance: LinkResistance | None,
    run: MeasuredRun,
    cycles: Sequence[Cycle],
    step: float = RESAMPLE_STEP,
) -> np.ndarray:
    """Predicted (dx, dy, dbeta) (C, 3) of a run's cycles: one integration from rest at the
    run's start (a session records from before its gait, the ramp-in included) along its
    valid samples resampled every `step` [s] (gaps bridged linearly), read at the cycles'
    ends."""
    if not cycles:
        return np.zeros((0, 3))
    rows = np.flatnonzero(run.valid)
    t_valid = run.t[rows]
    end = max(c.end for c in cycles) + step
    t = np.arange(t_valid[0], min(end, t_valid[-1]) + 1e-12, step)
    theta = np.stack(
        [np.interp(t, t_valid, run.theta[rows, j]) for j in range(swimmer.n_joints)], 1
    )
    rate = np.stack(
        [np.interp(t, t_valid, run.theta_dot[rows, j]) for j in range(swimmer.n_joints)], 1
    )
    history = forced_history(swimmer, resistance, t, theta, theta_dot=rate)

    def at(time: float) -> np.ndarray:
        return np.array([np.interp(time, history.t, history.pose[:, k]) for k in range(3)])

    return np.array([se2.compose(se2.inverse(at(c.start)), at(c.end)) for c in cycles])


def drag_model(
    swimmer: Swimmer,
    runs: Sequence[tuple[MeasuredRun, Sequence[Cycle]]],
    draft: float = NOMINAL_DRAFT,
    step: float = RESAMPLE_STEP,
) -> CycleModel:
    """The model with drag as a CycleModel for analysis.fit: delta and the template drag's
    quadratic and linear scales, predicting the runs' cycles in order."""
    immersed, template = drag_template(swimmer, draft)

    def predict(values: np.ndarray) -> np.ndarray:
        delta, quadratic, linear = (float(v) for v in values)
        body = immersed.with_delta(delta)
        resistance = template.scaled(linear, quadratic)
        return np.concatenate(
            [run_prediction(body, resistance, run, found, step) for run, found in runs]
        ).reshape(-1, 3)

    return CycleModel(DRAG_PARAMETERS, predict)
