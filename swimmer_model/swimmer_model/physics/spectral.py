"""Spectral integration of the body motion over one period of a closed shape path.

The reconstruction equation q_dot = R(beta) v_b has more structure than a generic ODE:
beta_dot = Omega(theta, theta_dot) does not depend on (x, y). Over one period of a smooth
periodic shape path this gives
    beta(t) = c*t + beta_p(t),  c = mean(Omega),  beta_p periodic  (FFT antiderivative),
    x + i*y = integral_0^t exp(i*c*s) g(s) ds,  g = exp(i*beta_p) (u + i*w)  periodic,
and the last integral is exact for the trigonometric interpolant of g (a Filon rule).
Both steps converge exponentially in the number of samples M per period, and everything
is vectorised over a batch of gaits.

Time invariance (swimmer_model/doc/model.md) lets the engine work in normalised time s in [0, 1): a
gait of any period is sampled as theta(s*T) with d(theta)/ds = T*theta_dot. Net motion does not
depend on T; dense trajectories are rescaled by the caller.

Accuracy contract: every result carries `error`, the difference between the M-sample and
the M/2-sample results (positions in units of L, angle in rad). For exponentially
convergent quadrature that difference is the error of the coarser result and bounds the
returned one. Samples are doubled per gait until error < tol.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swimmer_model.physics.connection import body_velocity_jm
from swimmer_model.physics.geometry import Swimmer

Sampler = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""sampler(s, which) -> (theta, dtheta_ds), each (N-1, len(which), len(s)) [rad]:
the shape path of gaits `which` at normalised times s in [0, 1)."""

DEFAULT_TOL = 1e-10
"""Default accuracy of net motion: positions in units of L, rotation in rad."""

MIN_SAMPLES = 32
MAX_SAMPLES = 4096
"""Samples per period: the first try, and the most before giving up with a warning."""
CHUNK_SAMPLES = 1 << 15
"""Shape samples evaluated per array operation: large enough to amortise numpy overhead,
small enough to stay in cache."""


class ToleranceError(ValueError):
    """A requested accuracy that is not a positive number."""


class ConvergenceWarning(UserWarning):
    """Net motion did not reach the requested accuracy within MAX_SAMPLES per period."""


@dataclass(frozen=True)
class NetMotion:
    """Net motion over one period from rest at the origin, heading 0 (swimmer_model/doc/model.md).

    X, Y [length], dbeta [rad] (scalars or arrays of the gait batch's shape); length: L;
    error: estimated error (units of L for X, Y; rad for dbeta); samples: per period used.
    """

    X: np.ndarray | float
    Y: np.ndarray | float
    dbeta: np.ndarray | float
    length: float
    error: np.ndarray | float
    samples: np.ndarray | int

    @property
    def d(self) -> np.ndarray | float:
        """Distance travelled per period sqrt(X^2 + Y^2) [length]."""
        return np.hypot(self.X, self.Y)

    @property
    def X_over_L(self) -> np.ndarray | float:
        return self.X / self.length

    @property
    def Y_over_L(self) -> np.ndarray | float:
        return self.Y / self.length

    @property
    def d_over_L(self) -> np.ndarray | float:
        return self.d / self.length


def sampled_twists(
    swimmer: Swimmer, sampler: Sampler, which: np.ndarray, samples: int
) -> np.ndarray:
    """Body velocity per unit normalised time, (3, len(which), samples), at s = m/samples."""
    s = np.arange(samples) / samples
    theta, rate = sampler(s, which)
    n_joints = swimmer.n_joints
    twist = body_velocity_jm(swimmer, theta.reshape(n_joints, -1), rate.reshape(n_joints, -1))
    return twist.reshape(3, len(which), samples)


def _rotation_parts(omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean rate c (G,), rfft coefficients of the zero-mean periodic antiderivative of
    Omega - c (G, M//2+1, unnormalised) and the angular frequencies of the full FFT (M,),
    for uniformly sampled Omega of shape (G, M) over s in [0, 1)."""
    m = omega.shape[-1]
    coeffs = np.fft.rfft(omega, axis=-1)
    mean = coeffs[:, 0].real / m
    wavenumber = 2.0 * np.pi * np.arange(coeffs.shape[-1])
    wavenumber[0] = 1.0
    anti = coeffs / (1j * wavenumber)
    anti[:, 0] = 0.0
    if m % 2 == 0:
        anti[:, -1] = 0.0  # the Nyquist mode has no well-defined antiderivative
    return mean, anti, 2.0 * np.pi * np.fft.fftfreq(m, d=1.0 / m)


def _periodic_rotation(anti: np.ndarray, m: int, times: np.ndarray | None) -> np.ndarray:
    """beta_p with beta_p(0) = 0 on the sample grid (times None) or at `times`, (G, ...)."""
    if times is None:
        beta_p = np.fft.irfft(anti, n=m, axis=-1)
    else:
        k = np.arange(anti.shape[-1])
        phases = np.exp(2j * np.pi * k[None, :] * times[:, None])  # (T, K)
        beta_p = 2.0 * (phases @ anti.T).T.real / m  # anti_0 = 0
    start = np.fft.irfft(anti, n=m, axis=-1)[:, :1]
    return beta_p - start


def _filon_weights(rate: np.ndarray, times: np.ndarray) -> np.ndarray:
    """integral_0^t exp(i*rate*s) ds = t exp(i*rate*t/2) sinc(rate*t/2pi), broadcast."""
    return times * np.exp(0.5j * rate * times) * np.sinc(rate * times / (2.0 * np.pi))


def _spectral_positions(
    u: np.ndarray,
    w: np.ndarray,
    mean: np.ndarray,
    beta_p: np.ndarray,
    freqs: np.ndarray,
    times: np.ndarray,
) -> np.ndarray:
    """x + i*y at `times` (G, T) from the integrand samples: exact for the trigonometric
    interpolant of g = exp(i*beta_p)(u + i*w); the Nyquist weight is averaged over +/-."""
    m = freqs.size
    g_hat = np.fft.fft(np.exp(1j * beta_p) * (u + 1j * w), axis=-1) / m
    rate = mean[:, None, None] + freqs[None, None, :]
    weights = _filon_weights(rate, times[None, :, None])
    if m % 2 == 0:
        other = _filon_weights(mean[:, None] + np.pi * m, times[None, :])
        weights[..., m // 2] = 0.5 * (weights[..., m // 2] + other)
    return np.einsum('gk,gtk->gt', g_hat, weights)


def net_from_twists(twist: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Net (X, Y, dbeta), each (G,), from uniformly sampled twists (3, G, M) over s in [0, 1)."""
    u, w, omega = twist
    mean, anti, freqs = _rotation_parts(omega)
    beta_p = _periodic_rotation(anti, omega.shape[-1], None)
    z = _spectral_positions(u, w, mean, beta_p, freqs, np.ones(1))[:, 0]
    return z.real, z.imag, mean


def trajectory_from_twists(twist: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Poses (G, T, 3) at normalised times (T,) in [0, 1] from twists (3, G, M)."""
    u, w, omega = twist
    mean, anti, freqs = _rotation_parts(omega)
    m = omega.shape[-1]
    z = _spectral_positions(u, w, mean, _periodic_rotation(anti, m, None), freqs, times)
    beta = mean[:, None] * times + _periodic_rotation(anti, m, times)
    return np.stack([z.real, z.imag, beta], axis=-1)


def _net_with_estimate(
    swimmer: Swimmer, sampler: Sampler, which: np.ndarray, samples: int
) -> tuple[np.ndarray, np.ndarray]:
    """(X, Y, dbeta) as (3, len(which)) at `samples`, and the error estimate vs samples/2."""
    out = np.empty((3, len(which)))
    err = np.empty(len(which))
    chunk = max(1, CHUNK_SAMPLES // samples)
    scale = np.array([1.0 / swimmer.length, 1.0 / swimmer.length, 1.0])[:, None]
    for start in range(0, len(which), chunk):
        part = which[start : start + chunk]
        twist = sampled_twists(swimmer, sampler, part, samples)
        fine = np.array(net_from_twists(twist))
        coarse = np.array(net_from_twists(twist[:, :, ::2]))
        out[:, start : start + chunk] = fine
        err[start : start + chunk] = np.max(np.abs(fine - coarse) * scale, axis=0)
    return out, err


def net_motion_sampled(
    swimmer: Swimmer,
    sampler: Sampler,
    n_gaits: int,
    tol: float = DEFAULT_TOL,
    min_samples: int = MIN_SAMPLES,
    max_samples: int = MAX_SAMPLES,
) -> NetMotion:
    """Net motion of `n_gaits` gaits given by `sampler`, each to accuracy `tol` (see module).

    Arrays of shape (n_gaits,) in the returned NetMotion.
    """
    if not tol > 0:
        raise ToleranceError(f'tol must be positive, got {tol!r}')
    result = np.zeros((3, n_gaits))
    error = np.full(n_gaits, np.inf)
    used = np.zeros(n_gaits, dtype=int)
    pending = np.arange(n_gaits)
    samples = max(4, int(min_samples))
    while pending.size:
        values, err = _net_with_estimate(swimmer, sampler, pending, samples)
        result[:, pending] = values
        error[pending] = err
        used[pending] = samples
        pending = pending[~(err < tol)]
        if samples * 2 > max_samples:
            break
        samples *= 2
    if pending.size:
        warnings.warn(
            f'{pending.size} gait(s) reached only error {np.max(error[pending]):.2e} '
            f'with {max_samples} samples per period (tol {tol:.1e})',
            ConvergenceWarning,
            stacklevel=2,
        )
    return NetMotion(result[0], result[1], result[2], swimmer.length, error, used)
