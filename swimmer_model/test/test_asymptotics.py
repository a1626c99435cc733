"""Small-amplitude coefficients: two independent routes, the 3-link f's and their predictions."""

import math

import numpy as np
import pytest

from swimmer_model.gaits.families import travelling_wave_parameters
from swimmer_model.physics.batch import net_motion_harmonic, net_motion_three_link
from swimmer_model.physics.geometry import Link, Swimmer
from swimmer_model.theory.asymptotics import (
    AsymptoticError,
    coefficients,
    curvature_constant,
    optimal_amplitude,
    optimal_phase,
    three_link_coefficients,
    three_link_f,
)
from swimmer_model.theory.optimize import turning_curvature

PAPER3 = Swimmer.paper_three_link()
IRREGULAR = Swimmer(
    (Link(0.1, 0.04, 0.12), Link(0.2, 0.05, 0.2), Link(0.15, 0.1, 0.18), Link(0.1, 0.09, 0.1)),
    base_link=2,
    delta=0.7,
)
GAITS = [
    (PAPER3, [1.0, 1.0], [-0.6, 0.6], [0.0, 0.0]),
    (PAPER3, [1.0, 1.0], [-0.4, 0.4], [0.3, 0.3]),
    (Swimmer.paper_five_link(), *travelling_wave_parameters(4, 1.0, 0.8)),
    (IRREGULAR, [0.6, 0.9, 0.4], [0.3, -1.0, 2.0], [0.2, 0.0, -0.4]),
]


@pytest.mark.parametrize('swimmer, amplitudes, phases, offsets', GAITS)
def test_series_and_fit_agree(swimmer, amplitudes, phases, offsets):
    series = coefficients(swimmer, amplitudes, phases, offsets, method='series')
    fit = coefficients(swimmer, amplitudes, phases, offsets, method='fit')
    for name in ('X', 'Y', 'dbeta'):
        a, b = getattr(series, name), getattr(fit, name)
        scale = max(np.abs(a).max(), 1e-3 * swimmer.length)
        np.testing.assert_allclose(a[:3], b[:3], atol=1e-9 * scale)
        np.testing.assert_allclose(a[3:], b[3:], atol=1e-5 * scale)


def test_series_predicts_small_amplitude_numerics_to_sixth_order():
    """X - (eps^2 X2 + eps^4 X4) is O(eps^6): halving eps divides it by 64."""
    c = three_link_coefficients(PAPER3, 1.1)
    eps = np.array([0.1, 0.05])
    x = net_motion_three_link(PAPER3, eps, 1.1, tol=1e-15).X
    residual = x - (eps**2 * c.X[2] + eps**4 * c.X[4])
    assert residual[0] / residual[1] == pytest.approx(64, rel=0.02)


def test_three_link_f_form_and_values():
    f = three_link_f(PAPER3)
    assert f.residual < 1e-12 * PAPER3.length
    assert f.f1 > 0 > f.f2
    phi = np.array([0.33, 2.7])
    c = three_link_coefficients(PAPER3, phi, method='fit')
    np.testing.assert_allclose(c.X[2], f.x2(phi), rtol=1e-9)
    np.testing.assert_allclose(c.X[4], f.x4(phi), rtol=1e-5)
    fitted = three_link_f(PAPER3, method='fit')
    assert fitted.f1 == pytest.approx(f.f1, rel=1e-9)
    assert fitted.f2 == pytest.approx(f.f2, rel=1e-5)
    assert fitted.f3 == pytest.approx(f.f3, rel=1e-5)


def test_coefficients_scale_with_length():
    small = three_link_f(Swimmer.three_link(0.4, 0.3))
    large = three_link_f(Swimmer.three_link(0.4, 0.3, length=2.5))
    assert large.f1 == pytest.approx(2.5 * small.f1, rel=1e-12)
    assert large.f3 == pytest.approx(2.5 * small.f3, rel=1e-10)


def test_optimal_amplitude_is_the_truncated_series_maximum():
    eps, value = optimal_amplitude(0.06, -0.012)

    def series(e):
        return 0.06 * e**2 - 0.012 * e**4

    assert eps == pytest.approx(math.sqrt(0.06 / 0.024))
    assert value == pytest.approx(series(eps))
    assert series(eps) > max(series(eps * 0.99), series(eps * 1.01))
    with pytest.raises(AsymptoticError):
        optimal_amplitude(0.06, 0.01)


def test_optimal_phase_against_a_dense_scan():
    f = three_link_f(PAPER3)
    for eps in (0.3, math.pi / 4, 1.3):
        phi = np.linspace(0, math.pi, 200001)
        series = eps**2 * f.x2(phi) + eps**4 * f.x4(phi)
        best, value = optimal_phase(f, eps)
        assert best == pytest.approx(phi[np.argmax(series)], abs=1e-4)
        assert value == pytest.approx(series.max(), rel=1e-9)


def test_curvature_constant_is_the_small_amplitude_limit_of_the_numerics():
    """kappa L / gamma(eps) = k0 + k2 eps^2 + ...: Richardson on two small amplitudes."""
    kappa = turning_curvature(PAPER3, np.array([0.1, 0.05]))
    limit = (4 * kappa[1] - kappa[0]) / 3
    assert curvature_constant(PAPER3) == pytest.approx(limit, rel=1e-5)
    # the leading-order constant does not depend on the phase
    assert curvature_constant(PAPER3, 0.7) == pytest.approx(curvature_constant(PAPER3), rel=1e-9)


def test_turning_direction_matches_direct_simulation():
    """A positive offset gamma bends the chain and turns it; the sign and size of
    Delta_beta / X agree with a direct run at finite gamma."""
    gamma, eps = 0.005, 0.3
    motion = net_motion_harmonic(PAPER3, [eps, eps], [-0.8, 0.8], [gamma, gamma])
    direct = motion.dbeta / motion.X * PAPER3.length / gamma
    predicted = turning_curvature(PAPER3, np.array([eps]), 1.6)[0]
    assert direct == pytest.approx(predicted, rel=1e-3)


def test_errors():
    with pytest.raises(AsymptoticError, match='method'):
        coefficients(PAPER3, [1, 1], [0, 1], method='magic')
    with pytest.raises(AsymptoticError, match='order'):
        coefficients(PAPER3, [1, 1], [0, 1], order=0)
    with pytest.raises(AsymptoticError, match='3-link'):
        three_link_f(Swimmer.paper_five_link())
    with pytest.raises(AsymptoticError, match='joints'):
        coefficients(PAPER3, [1, 1, 1], [0, 1, 2])
