"""Body motion of a swimmer following a gait or a sampled (measured) joint-angle history.

- `net_motion`: net (X, Y, dbeta) per period of a periodic gait (spectral, accuracy `tol`);
  `ode_net_motion` the same by a generic ODE solver, the independent reference.
- `trajectory`: the body pose q_b(t) over whole periods, dense, for plots; periodic gaits use
  the spectral engine and the per-period group structure, ramped (finite) gaits a tight
  DOP853 integration.
- `predict_history` and `PoseIntegrator`: the pose from timestamps and joint angles (and
  optionally rates), the way measured runs are predicted: offline in one vectorised call,
  or online one sample at a time (the model node, 100 Hz).

Sampled histories are integrated interval by interval: the shape path is the cubic Hermite
interpolant of (theta, theta_dot) (the chord when rates are unknown), the body-frame twist
is sampled at the two Gauss points and the increment is the 4th-order Magnus exponential
exp(h/2 (xi_1 + xi_2) + sqrt(3)/12 h^2 [xi_1, xi_2]).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from swimmer_model.gaits.families import Gait, GaitError
from swimmer_model.physics import se2
from swimmer_model.physics.batch import gait_sampler, net_motion_gaits
from swimmer_model.physics.connection import body_velocity, body_velocity_jm
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.spectral import (
    DEFAULT_TOL,
    NetMotion,
    sampled_twists,
    trajectory_from_twists,
)

ODE_RTOL = 1e-10
ODE_ATOL_PER_LENGTH = 1e-12
"""Tolerances of the DOP853 integration used for gaits that are not periodic."""

GAUSS_NODES = np.array([0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0])
MAGNUS_BRACKET_WEIGHT = math.sqrt(3.0) / 12.0


class HistoryError(ValueError):
    """A joint-angle history that cannot be integrated (shapes, order of timestamps)."""


@dataclass(frozen=True)
class Trajectory:
    """Body pose q_b = (x, y, beta) [length, length, rad] at times t [s], with the shape."""

    t: np.ndarray
    pose: np.ndarray
    theta: np.ndarray

    def net(self) -> np.ndarray:
        """Displacement from the first to the last pose, in the first pose's frame."""
        return se2.compose(se2.inverse(self.pose[0]), self.pose[-1])

    def write_csv(self, path: str | Path) -> Path:
        """Columns t [s], x, y [length], beta [rad], theta_1.. [rad]."""
        joints = ','.join(f'theta_{k + 1}' for k in range(self.theta.shape[1]))
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(
            path,
            np.column_stack([self.t, self.pose, self.theta]),
            delimiter=',',
            header=f't,x,y,beta,{joints}',
            comments='',
            fmt='%.12g',
        )
        return path


def net_motion(swimmer: Swimmer, gait: Gait, tol: float = DEFAULT_TOL) -> NetMotion:
    """Net motion over one period of a periodic gait, scalars (see spectral.py for `tol`)."""
    motion = net_motion_gaits(swimmer, [gait], tol)
    return NetMotion(
        float(motion.X[0]),
        float(motion.Y[0]),
        float(motion.dbeta[0]),
        motion.length,
        float(motion.error[0]),
        int(motion.samples[0]),
    )


def trajectory(
    swimmer: Swimmer,
    gait: Gait,
    periods: int = 1,
    samples_per_period: int = 200,
    pose0: ArrayLike = (0.0, 0.0, 0.0),
    tol: float = DEFAULT_TOL,
) -> Trajectory:
    """Body trajectory over `periods` whole periods, `samples_per_period` poses per period.

    Starts from rest at pose0. A gait of finite duration (a ramp with an end) is followed
    to its end instead, whatever `periods` says.
    """
    if gait.n_joints != swimmer.n_joints:
        raise GaitError(f'gait has {gait.n_joints} joints, swimmer {swimmer.n_joints}')
    if not (isinstance(periods, (int, np.integer)) and periods >= 1 and samples_per_period >= 2):
        raise GaitError('need periods >= 1 and samples_per_period >= 2')
    pose0 = np.asarray(pose0, dtype=float)
    if gait.is_periodic:
        return _periodic_trajectory(swimmer, gait, periods, samples_per_period, pose0, tol)
    if math.isfinite(gait.duration):
        periods = max(1, math.ceil(gait.duration / gait.period - 1e-9))
    return _ode_trajectory(swimmer, gait, int(periods), samples_per_period, pose0)


def _periodic_trajectory(
    swimmer: Swimmer, gait: Gait, periods: int, samples: int, pose0: np.ndarray, tol: float
) -> Trajectory:
    resolution = net_motion(swimmer, gait, tol).samples
    twist = sampled_twists(swimmer, gait_sampler([gait]), np.array([0]), resolution)
    s = np.arange(samples) / samples
    one_period = trajectory_from_twists(twist, np.append(s, 1.0))[0]
    step = one_period[-1]
    starts = [pose0]
    for _ in range(periods - 1):
        starts.append(se2.compose(starts[-1], step))
    poses = [se2.compose(start, one_period[:-1]) for start in starts]
    poses.append(se2.compose(starts[-1], step)[None, :])
    t = np.arange(periods * samples + 1) * (gait.period / samples)
    return Trajectory(t, np.concatenate(poses), gait.theta(t))


def _ode_rhs(swimmer: Swimmer, gait: Gait) -> Callable[[float, np.ndarray], np.ndarray]:
    """q_dot = R(beta) A(theta(t)) theta_dot(t) for solve_ivp."""

    def rhs(time: float, q: np.ndarray) -> np.ndarray:
        u, w, omega = body_velocity(swimmer, gait.theta(time), gait.theta_dot(time))
        x_dot, y_dot = se2.rotate(q[2], u, w)
        return np.array([x_dot, y_dot, omega])

    return rhs


def ode_net_motion(
    swimmer: Swimmer,
    gait: Gait,
    method: str = 'DOP853',
    rtol: float = 1e-12,
    atol_per_length: float = 1e-14,
) -> NetMotion:
    """Net motion over one period by a generic ODE solver (solve_ivp), one gait at a time.

    The straightforward route, kept as the independent reference for the spectral engine;
    `samples` reports the number of right-hand-side evaluations, `error` is NaN (unknown).
    """
    atol = atol_per_length * np.array([swimmer.length, swimmer.length, 1.0])
    sol = solve_ivp(
        _ode_rhs(swimmer, gait),
        (0.0, gait.period),
        np.zeros(3),
        method=method,
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:
        raise GaitError(f'ODE integration failed: {sol.message}')
    x, y, beta = sol.y[:, -1]
    return NetMotion(float(x), float(y), float(beta), swimmer.length, math.nan, int(sol.nfev))


def _ode_trajectory(
    swimmer: Swimmer, gait: Gait, periods: int, samples: int, pose0: np.ndarray
) -> Trajectory:
    rhs = _ode_rhs(swimmer, gait)
    atol = ODE_ATOL_PER_LENGTH * np.array([swimmer.length, swimmer.length, 1.0])
    fractions = np.arange(1, samples + 1) / samples
    times, poses, q = [np.zeros(1)], [pose0[None, :]], pose0
    # one solve per period: the ramp's rate has kinks at cycle boundaries
    for k in range(periods):
        t_eval = (k + fractions) * gait.period
        sol = solve_ivp(
            rhs,
            (k * gait.period, t_eval[-1]),
            q,
            method='DOP853',
            t_eval=t_eval,
            rtol=ODE_RTOL,
            atol=atol,
        )
        times.append(t_eval)
        poses.append(sol.y.T)
        q = sol.y[:, -1]
    t = np.concatenate(times)
    return Trajectory(t, np.vstack(poses), gait.theta(t))


# ---- sampled histories -------------------------------------------------------------------
def gauss_shapes(
    dt: np.ndarray,
    theta0: np.ndarray,
    theta1: np.ndarray,
    rate0: np.ndarray | None,
    rate1: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Shapes and shape rates (N-1, 2K), joint-major, at the two Gauss points of each of K
    intervals of length dt (K,) [s] between shapes theta0, theta1 (K, N-1) [rad] with rates
    rate0, rate1 (K, N-1) [rad/s] (the cubic Hermite) or None (the chord)."""
    h = dt[:, None, None]
    tau = GAUSS_NODES[None, :, None]
    delta = (theta1 - theta0)[:, None, :]
    if rate0 is None or rate1 is None:
        shape = theta0[:, None, :] + tau * delta
        shape_rate = np.broadcast_to(delta / h, shape.shape)
    else:
        r0, r1 = rate0[:, None, :] * h, rate1[:, None, :] * h
        t2, t3 = tau * tau, tau * tau * tau
        shape = (
            theta0[:, None, :]
            + (t3 - 2 * t2 + tau) * r0
            + (3 * t2 - 2 * t3) * delta
            + (t3 - t2) * r1
        )
        shape_rate = (
            (6 * tau - 6 * t2) * delta + (3 * t2 - 4 * tau + 1) * r0 + (3 * t2 - 2 * tau) * r1
        ) / h
    n_joints = theta0.shape[1]
    return shape.reshape(-1, n_joints).T, shape_rate.reshape(-1, n_joints).T


def magnus_increments(xi: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Body-frame displacements (K, 3) from the body twists (3, 2K) at the Gauss points of
    K intervals of length dt (K,) [s]: the 4th-order Magnus exponential."""
    xi = xi.T.reshape(-1, 2, 3)
    first, second = xi[:, 0] * dt[:, None], xi[:, 1] * dt[:, None]
    return se2.exp(0.5 * (first + second) + MAGNUS_BRACKET_WEIGHT * se2.bracket(first, second))


def interval_increments(
    swimmer: Swimmer,
    dt: np.ndarray,
    theta0: np.ndarray,
    theta1: np.ndarray,
    rate0: np.ndarray | None,
    rate1: np.ndarray | None,
) -> np.ndarray:
    """Body-frame displacements (K, 3) over K intervals of length dt (K,) [s] between shapes
    theta0, theta1 (K, N-1) [rad] with rates rate0, rate1 (K, N-1) [rad/s] or None (chord)."""
    shape, shape_rate = gauss_shapes(dt, theta0, theta1, rate0, rate1)
    return magnus_increments(body_velocity_jm(swimmer, shape, shape_rate), dt)


def history_rates(t: np.ndarray, theta: np.ndarray) -> np.ndarray | None:
    """Joint rates (K, N-1) [rad/s] of samples theta (K, N-1) at times t (K,) by second-order
    finite differences, or None (the chord) for fewer than three samples."""
    return np.gradient(theta, t, axis=0, edge_order=2) if t.size > 2 else None


def accumulate(pose0: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Poses (K+1, 3) from pose0 (3,) after body-frame displacements steps (K, 3) in turn."""
    beta = pose0[2] + np.concatenate([[0.0], np.cumsum(steps[:, 2])])
    dx, dy = se2.rotate(beta[:-1], steps[:, 0], steps[:, 1])
    x = pose0[0] + np.concatenate([[0.0], np.cumsum(dx)])
    y = pose0[1] + np.concatenate([[0.0], np.cumsum(dy)])
    return np.stack([x, y, beta], axis=1)


def _check_history(swimmer: Swimmer, t: np.ndarray, theta: np.ndarray) -> None:
    if t.ndim != 1 or theta.shape != (t.size, swimmer.n_joints):
        raise HistoryError(
            f'need t of shape (K,) and theta of shape (K, {swimmer.n_joints}), '
            f'got {t.shape} and {theta.shape}'
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(theta))):
        raise HistoryError('timestamps and joint angles must be finite')
    if np.any(np.diff(t) <= 0):
        raise HistoryError('timestamps must be strictly increasing')


def predict_history(
    swimmer: Swimmer,
    t: ArrayLike,
    theta: ArrayLike,
    theta_dot: ArrayLike | None = None,
    pose0: ArrayLike = (0.0, 0.0, 0.0),
) -> Trajectory:
    """Predicted body poses at sample times t (K,) [s] from joint angles theta (K, N-1) [rad].

    Rates theta_dot (K, N-1) [rad/s] give the Hermite path; without them the rates are
    estimated by second-order finite differences of the samples.
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    _check_history(swimmer, t, theta)
    if theta_dot is None:
        rates = history_rates(t, theta)
    else:
        rates = np.asarray(theta_dot, dtype=float)
        if rates.shape != theta.shape or not np.all(np.isfinite(rates)):
            raise HistoryError(f'theta_dot must be finite with shape {theta.shape}')
    steps = interval_increments(
        swimmer,
        np.diff(t),
        theta[:-1],
        theta[1:],
        None if rates is None else rates[:-1],
        None if rates is None else rates[1:],
    )
    return Trajectory(t, accumulate(np.asarray(pose0, dtype=float), steps), theta)


class PoseIntegrator:
    """Online prediction from measured samples, one `step` per sample (model node, 100 Hz).

    The first sample only anchors the shape; each later sample advances the pose over the
    interval since the previous one (Hermite path with rates, chord without).
    """

    def __init__(self, swimmer: Swimmer, pose: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self.swimmer = swimmer
        self._pose = np.asarray(pose, dtype=float).copy()
        self._last: tuple[float, np.ndarray, np.ndarray | None] | None = None

    @property
    def pose(self) -> np.ndarray:
        """Current pose (x, y, beta) [length, length, rad] (a copy)."""
        return self._pose.copy()

    def reset(self, pose: ArrayLike = (0.0, 0.0, 0.0), keep_sample: bool = True) -> None:
        """Set the pose; with keep_sample the next step integrates from the last sample
        (re-anchoring mid-run), otherwise the next sample starts afresh."""
        self._pose = np.asarray(pose, dtype=float).copy()
        if not keep_sample:
            self._last = None

    def step(self, t: float, theta: ArrayLike, theta_dot: ArrayLike | None = None) -> np.ndarray:
        """Advance to the sample at time t [s] with joint angles [rad] (and rates [rad/s])."""
        theta = np.asarray(theta, dtype=float).reshape(-1)
        rate = None if theta_dot is None else np.asarray(theta_dot, dtype=float).reshape(-1)
        if theta.size != self.swimmer.n_joints or (rate is not None and rate.size != theta.size):
            raise HistoryError(f'need {self.swimmer.n_joints} joint angles (and rates)')
        if not (
            math.isfinite(t)
            and np.all(np.isfinite(theta))
            and (rate is None or np.all(np.isfinite(rate)))
        ):
            raise HistoryError('sample must be finite')
        if self._last is not None:
            t0, theta0, rate0 = self._last
            if t <= t0:
                raise HistoryError(f'timestamp {t} does not follow {t0}')
            use_rates = rate is not None and rate0 is not None
            step = interval_increments(
                self.swimmer,
                np.array([t - t0]),
                theta0[None, :],
                theta[None, :],
                rate0[None, :] if use_rates else None,
                rate[None, :] if use_rates else None,
            )[0]
            self._pose = se2.compose(self._pose, step)
        self._last = (float(t), theta, rate)
        return self.pose
