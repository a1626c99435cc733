"""Small-amplitude expansion of the net motion, for any geometry (swimmer_model/doc/model.md).

For a harmonic gait theta = theta0 + eps*psi(t) the net motion is analytic in eps:
X = sum_n eps^n X_n (likewise Y, Delta_beta). Two independent routes give the coefficients:

- "series" (the one used for results): Taylor coefficients in eps of the body velocity
  xi(t; eps) = A(theta0 + eps psi) eps psi_dot, taken exactly by evaluating the connection
  on a circle of complex amplitudes (Cauchy integral by FFT), then the perturbation
  expansion of the reconstruction equation: beta_n = int Omega_n, exp(i beta) expanded as a
  power series, z_n = int sum_k E_k v_{n-k}. The time integrals involve secular terms
  (t^p times periodic functions); they are done exactly on trigonometric polynomials.
- "fit": least-squares polynomial fit of the full numerical net motion at small real
  amplitudes (spectral engine), an independent check of the series.

For the 3-link gait, X2 = f1 sin(phi) and X4 = f2 sin(phi) + f3 sin(2 phi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.gaits.families import three_link_parameters
from swimmer_model.physics.batch import harmonic_arrays, net_motion_harmonic
from swimmer_model.physics.connection import body_velocity_jm
from swimmer_model.physics.geometry import Swimmer

CAUCHY_RADIUS = 0.25
"""Radius of the circle of complex amplitudes [rad]: well inside the connection's domain
of analyticity, so that aliasing (radius/R)^CAUCHY_POINTS is negligible."""
CAUCHY_POINTS = 32
SERIES_SAMPLES = 64
"""Time samples per period: exact for the trigonometric polynomials up to order 4 (degree < 32)."""

FIT_AMPLITUDES = (0.02, 0.3)
FIT_POINTS = 24
FIT_DEGREE = 12
"""Small-amplitude fit: FIT_POINTS Chebyshev amplitudes in FIT_AMPLITUDES [rad], polynomial
of degree FIT_DEGREE without constant term."""

THREE_LINK_FIT_PHASES = np.linspace(0.2, math.pi - 0.2, 7)
"""Phases [rad] at which X2, X4 are evaluated to extract f1, f2, f3 by least squares."""

CURVATURE_STEP = 1e-2
"""Offset step [rad] of the Richardson-extrapolated derivative of Delta_beta in gamma."""


class AsymptoticError(ValueError):
    """The expansion cannot answer (e.g. no extremum of the truncated series)."""


@dataclass(frozen=True)
class Coefficients:
    """Coefficients of eps^n, n = 0..order (axis 0), of X, Y [length] and dbeta [rad]."""

    X: np.ndarray
    Y: np.ndarray
    dbeta: np.ndarray
    length: float


@dataclass(frozen=True)
class ThreeLinkCoefficients:
    """f1, f2, f3 of swimmer_model/doc/model.md [length]:
    X2 = f1 sin(phi), X4 = f2 sin(phi) + f3 sin(2 phi)."""

    f1: float
    f2: float
    f3: float
    length: float
    residual: float
    """Largest misfit of the sin(phi), sin(2 phi) form over the fitted phases [length]."""

    def x2(self, phi: ArrayLike) -> np.ndarray:
        return self.f1 * np.sin(phi)

    def x4(self, phi: ArrayLike) -> np.ndarray:
        return self.f2 * np.sin(phi) + self.f3 * np.sin(2.0 * np.asarray(phi))


# ---- polynomial-times-periodic functions on [0, 1] -----------------------------------
# f(s) = sum_p s^p g_p(s), stored as an array (P+1, ..., M) of samples of periodic g_p.


def _periodic_antiderivative(g: np.ndarray) -> np.ndarray:
    """Zero-mean periodic antiderivative (period 1) of the zero-mean part of g (..., M)."""
    m = g.shape[-1]
    coeffs = np.fft.fft(g, axis=-1)
    k = np.fft.fftfreq(m, d=1.0 / m)
    k[0] = 1.0
    coeffs = coeffs / (2j * np.pi * k)
    coeffs[..., 0] = 0.0
    if m % 2 == 0:
        coeffs[..., m // 2] = 0.0
    return np.fft.ifft(coeffs, axis=-1)


def _antiderivative_term(power: int, g: np.ndarray) -> np.ndarray:
    """int_0^s tau^power g(tau) dtau as a polynomial-times-periodic array (power+2, ..., M)."""
    out = np.zeros((power + 2,) + g.shape, dtype=complex)
    out[power + 1] += g.mean(axis=-1, keepdims=True) / (power + 1)
    anti = _periodic_antiderivative(g)
    if power == 0:
        out[0] += anti - anti[..., :1]
    else:  # integrate by parts: s^p G(s) - p int_0^s tau^(p-1) G
        out[power] += anti
        out[: power + 1] -= power * _antiderivative_term(power - 1, anti)
    return out


def _antiderivative(f: np.ndarray) -> np.ndarray:
    out = np.zeros((f.shape[0] + 1,) + f.shape[1:], dtype=complex)
    for power in range(f.shape[0]):
        out[: power + 2] += _antiderivative_term(power, f[power])
    return out


def _product(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.zeros(
        (f.shape[0] + g.shape[0] - 1,) + np.broadcast_shapes(f.shape[1:], g.shape[1:]),
        dtype=complex,
    )
    for p in range(f.shape[0]):
        for q in range(g.shape[0]):
            out[p + q] += f[p] * g[q]
    return out


def _add(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    if f.shape[0] < g.shape[0]:
        f, g = g, f
    out = f.astype(complex, copy=True)
    out[: g.shape[0]] += g
    return out


def _at_one(f: np.ndarray) -> np.ndarray:
    """f(1) = sum_p g_p(1) = sum_p g_p(0) by periodicity."""
    return f[..., 0].sum(axis=0)


# ---- the series route -------------------------------------------------------------------
def twist_taylor(
    swimmer: Swimmer,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None = None,
    order: int = 4,
) -> np.ndarray:
    """Taylor coefficients in eps of the body velocity per unit normalised time for
    theta = offsets + eps*amplitudes*cos(2 pi s + phases): (order+1, 3, ..., SERIES_SAMPLES)."""
    amp, ph, off = harmonic_arrays(swimmer, amplitudes, phases, offsets, AsymptoticError)
    lead = amp.shape[:-1]
    s = np.arange(SERIES_SAMPLES) / SERIES_SAMPLES
    arg = 2.0 * np.pi * s + ph[..., None]  # (..., N-1, M)
    psi, psi_rate = amp[..., None] * np.cos(arg), -2.0 * np.pi * amp[..., None] * np.sin(arg)
    circle = CAUCHY_RADIUS * np.exp(2j * np.pi * np.arange(CAUCHY_POINTS) / CAUCHY_POINTS)
    grow = (slice(None),) + (None,) * (len(lead) + 2)
    theta = off[..., None] + circle[grow] * psi  # (K, ..., N-1, M)
    rate = circle[grow] * psi_rate
    theta_jm, rate_jm = (np.moveaxis(x, -2, 0).reshape(swimmer.n_joints, -1) for x in (theta, rate))
    xi = body_velocity_jm(swimmer, theta_jm, rate_jm)
    xi = xi.reshape((3, CAUCHY_POINTS) + lead + (SERIES_SAMPLES,))
    coeffs = np.fft.fft(xi, axis=1)[:, : order + 1] / CAUCHY_POINTS
    radius_powers = CAUCHY_RADIUS ** np.arange(order + 1)
    coeffs = coeffs / radius_powers[(None, slice(None)) + (None,) * (len(lead) + 1)]
    return np.moveaxis(coeffs.real, 1, 0)


def series_coefficients(
    swimmer: Swimmer,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None = None,
    order: int = 4,
) -> Coefficients:
    """Coefficients of eps^n (n <= order) of the net motion by the perturbation series.

    The gait is theta_k = offsets_k + eps*amplitudes_k*cos(omega t + phases_k); parameters
    broadcast to (..., N-1) and the coefficient arrays have shape (order+1, ...).
    """
    if not (isinstance(order, int) and 1 <= order <= 8):
        raise AsymptoticError(f'order must be an integer in [1, 8], got {order!r}')
    xi = twist_taylor(swimmer, amplitudes, phases, offsets, order)
    rotation = [None] + [_antiderivative(xi[n, 2][None]) for n in range(1, order + 1)]
    exp_terms = [np.ones((1,) + xi.shape[2:], dtype=complex)]
    for n in range(1, order + 1):  # exp of a power series: n E_n = i sum_k k beta_k E_{n-k}
        total = np.zeros((1,) + xi.shape[2:], dtype=complex)
        for k in range(1, n + 1):
            total = _add(total, k * _product(rotation[k], exp_terms[n - k]))
        exp_terms.append(1j * total / n)
    velocity = [None] + [(xi[n, 0] + 1j * xi[n, 1])[None] for n in range(1, order + 1)]
    zeros = np.zeros((order + 1,) + xi.shape[2:-1])
    x, y, beta = zeros.copy(), zeros.copy(), zeros.copy()
    for n in range(1, order + 1):
        integrand = np.zeros((1,) + xi.shape[2:], dtype=complex)
        for k in range(n):
            integrand = _add(integrand, _product(exp_terms[k], velocity[n - k]))
        z = _at_one(_antiderivative(integrand))
        x[n], y[n] = z.real, z.imag
        beta[n] = _at_one(rotation[n]).real
    return Coefficients(x, y, beta, swimmer.length)


# ---- the fit route ----------------------------------------------------------------------
def fit_coefficients(
    swimmer: Swimmer,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None = None,
    order: int = 4,
) -> Coefficients:
    """Coefficients of eps^n (n <= order) by fitting the numerical net motion at small eps.

    Same gait convention and shapes as `series_coefficients`; slower, used as a check.
    """
    amp, ph, off = harmonic_arrays(swimmer, amplitudes, phases, offsets, AsymptoticError)
    lo, hi = FIT_AMPLITUDES
    nodes = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.cos(
        np.pi * (np.arange(FIT_POINTS) + 0.5) / FIT_POINTS
    )
    eps = nodes.reshape((-1,) + (1,) * amp.ndim)
    motion = net_motion_harmonic(swimmer, eps * amp, ph, off, tol=1e-14)
    design = nodes[:, None] ** np.arange(1, FIT_DEGREE + 1)
    scale = hi ** np.arange(1, FIT_DEGREE + 1)
    solve = np.linalg.pinv(design / scale)

    def fit(values: np.ndarray) -> np.ndarray:
        flat = values.reshape(FIT_POINTS, -1)
        coeffs = (solve @ flat) / scale[:, None]
        out = np.vstack([np.zeros((1, flat.shape[1])), coeffs[:order]])
        return out.reshape((order + 1,) + values.shape[1:])

    return Coefficients(fit(motion.X), fit(motion.Y), fit(motion.dbeta), swimmer.length)


def coefficients(
    swimmer: Swimmer,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None = None,
    order: int = 4,
    method: str = 'series',
) -> Coefficients:
    """Net-motion coefficients by `method` "series" (default) or "fit" (see module)."""
    routes = {'series': series_coefficients, 'fit': fit_coefficients}
    if method not in routes:
        raise AsymptoticError(f'method must be one of {sorted(routes)}, got {method!r}')
    return routes[method](swimmer, amplitudes, phases, offsets, order)


# ---- the 3-link case ----------------------------------------------------------------------
def three_link_coefficients(
    swimmer: Swimmer, phi: ArrayLike, gamma: ArrayLike = 0.0, order: int = 4, method: str = 'series'
) -> Coefficients:
    """Coefficients of eps^n of the 3-link gait (eps, phi, gamma) [rad], broadcast (phi, gamma)."""
    _require_three_links(swimmer)
    return coefficients(
        swimmer, *three_link_parameters(1.0, phi, gamma), order=order, method=method
    )


def three_link_f(swimmer: Swimmer, method: str = 'series') -> ThreeLinkCoefficients:
    """f1, f2, f3 of the symmetric 3-link gait [length], by least squares over phases."""
    coeffs = three_link_coefficients(swimmer, THREE_LINK_FIT_PHASES, method=method)
    phi = THREE_LINK_FIT_PHASES
    f1 = float(np.dot(np.sin(phi), coeffs.X[2]) / np.dot(np.sin(phi), np.sin(phi)))
    basis = np.stack([np.sin(phi), np.sin(2.0 * phi)], axis=1)
    (f2, f3), *_ = np.linalg.lstsq(basis, coeffs.X[4], rcond=None)
    residual = max(
        np.max(np.abs(coeffs.X[2] - f1 * np.sin(phi))),
        np.max(np.abs(coeffs.X[4] - basis @ np.array([f2, f3]))),
    )
    return ThreeLinkCoefficients(f1, float(f2), float(f3), swimmer.length, float(residual))


def _require_three_links(swimmer: Swimmer) -> None:
    if swimmer.n_links != 3:
        raise AsymptoticError(f'this needs a 3-link swimmer, got {swimmer.n_links} links')


# ---- what the coefficients predict ----------------------------------------------------------
def optimal_amplitude(x2: float, x4: float) -> tuple[float, float]:
    """Amplitude eps* = sqrt(X2 / (2|X4|)) maximising eps^2 X2 + eps^4 X4, and that maximum.

    Needs X2 > 0 > X4 (forward motion that saturates).
    """
    if not (x2 > 0 > x4):
        raise AsymptoticError(
            f'the truncated series has no forward maximum (X2 = {x2:.3g}, '
            f'X4 = {x4:.3g}; need X2 > 0 > X4)'
        )
    eps = math.sqrt(x2 / (2.0 * abs(x4)))
    return eps, x2 * eps**2 + x4 * eps**4


def optimal_phase(f: ThreeLinkCoefficients, eps: float) -> tuple[float, float]:
    """Phase phi in (0, pi) maximising eps^2 X2(phi) + eps^4 X4(phi), and that maximum.

    a sin(phi) + b sin(2 phi) is stationary where 4b cos^2 + a cos - 2b = 0.
    """
    a = eps**2 * f.f1 + eps**4 * f.f2
    b = eps**4 * f.f3
    if b == 0.0:
        candidates = [math.pi / 2.0]
    else:
        root = math.sqrt(a * a + 32.0 * b * b)
        candidates = [
            math.acos(c) for c in ((-a + root) / (8 * b), (-a - root) / (8 * b)) if -1.0 <= c <= 1.0
        ]
    values = [a * math.sin(p) + b * math.sin(2 * p) for p in candidates]
    best = int(np.argmax(values))
    return candidates[best], values[best]


def curvature_constant(swimmer: Swimmer, phi: float = math.pi / 2.0) -> float:
    """Small-amplitude, small-offset limit of kappa * L / gamma for the 3-link gait.

    kappa = Delta_beta / X; to leading order Delta_beta_2 = gamma * dDelta_beta_2/dgamma and
    X = X_2(gamma = 0). The derivative is a Richardson-extrapolated central difference.
    """
    _require_three_links(swimmer)
    h = CURVATURE_STEP
    gammas = np.array([h, -h, h / 2.0, -h / 2.0, 0.0])
    coeffs = three_link_coefficients(swimmer, phi, gammas, order=2)
    rot, x2 = coeffs.dbeta[2], coeffs.X[2][-1]
    coarse = (rot[0] - rot[1]) / (2 * h)
    fine = (rot[2] - rot[3]) / h
    return float(swimmer.length * (4.0 * fine - coarse) / 3.0 / x2)
