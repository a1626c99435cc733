"""Optimisers against brute-force scans, with feasibility and the forward direction."""

import math

import numpy as np
import pytest

from swimmer_model.gaits.families import three_link_parameters, travelling_wave_parameters
from swimmer_model.physics.batch import net_motion_three_link, net_motion_wave
from swimmer_model.physics.feasibility import contact_scale, harmonic_feasible
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.theory.asymptotics import three_link_f
from swimmer_model.theory.optimize import (
    OptimizationError,
    optimal_eps,
    optimal_eta,
    optimal_eta_leading_order,
    optimal_phi,
    optimal_three_link,
    optimal_wave,
)

PAPER3 = Swimmer.paper_three_link()
PAPER5 = Swimmer.paper_five_link()


def test_optimal_eps_against_a_dense_scan():
    result = optimal_eps(PAPER3, math.pi / 2)
    eps = np.linspace(0.01, math.pi - 0.01, 3000)
    x = net_motion_three_link(PAPER3, eps, math.pi / 2).X_over_L
    assert result.parameters['eps'] == pytest.approx(eps[np.argmax(x)], abs=2e-3)
    assert x.max() <= result.value + 1e-12
    assert result.value == pytest.approx(x.max(), abs=1e-7)
    assert not result.on_boundary
    reversed_ = [e for e in result.excluded if e.reason == 'reversed']
    assert reversed_ and reversed_[0].value < -result.value  # larger but backwards


def test_optimal_phi_against_a_dense_scan():
    result = optimal_phi(PAPER3, math.pi / 4)
    phi = np.linspace(0.0, math.pi, 3001)
    x = net_motion_three_link(PAPER3, math.pi / 4, phi).X_over_L
    assert result.parameters['phi'] == pytest.approx(phi[np.argmax(x)], abs=2e-3)
    assert result.value == pytest.approx(x.max(), abs=1e-8)


def test_global_three_link_optimum():
    result = optimal_three_link(PAPER3)
    eps0, phi0 = result.parameters['eps'], result.parameters['phi']
    assert 0 < eps0 < math.pi and 0 < phi0 < math.pi
    coarse = np.linspace(0.02, math.pi - 0.02, 60)
    grid = net_motion_three_link(PAPER3, coarse[:, None], coarse[None, :]).X_over_L
    assert grid.max() <= result.value + 1e-12
    local = np.linspace(-0.02, 0.02, 21)
    near = net_motion_three_link(PAPER3, eps0 + local[:, None], phi0 + local[None, :]).X_over_L
    assert near.max() <= result.value + 1e-10


def test_wave_optimum_is_feasible_and_beats_the_feasible_grid():
    result = optimal_wave(PAPER5)
    amp, phi = result.parameters['A'], result.parameters['phi']
    assert harmonic_feasible(PAPER5, *travelling_wave_parameters(4, amp, phi))
    coarse = np.linspace(0.05, math.pi - 0.05, 40)
    grid_a, grid_p = np.meshgrid(coarse, coarse, indexing='ij')
    d = net_motion_wave(PAPER5, grid_a, grid_p).d_over_L
    ok = harmonic_feasible(PAPER5, *travelling_wave_parameters(4, grid_a, grid_p))
    assert d[ok].max() <= result.value + 1e-12
    assert any(e.reason == 'infeasible' and e.value > result.value for e in result.excluded)


def test_optimum_stops_at_the_collision_boundary():
    """Links with a small gap (l = 1.05 a) collide at a joint angle well below the
    unconstrained optimum near 1.6 rad: the optimum sits on that boundary, found here by
    bisection on the contact scale of the bent neighbours."""
    swimmer = Swimmer.uniform(3, 1.0, 0.5, 1.05)
    lo, hi = 0.1, 1.5
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if contact_scale(swimmer, [mid, 0.0])[0] > 1 else (lo, mid)
    result = optimal_eps(swimmer, math.pi / 2)
    assert result.on_boundary
    assert result.parameters['eps'] == pytest.approx(lo, abs=2e-3)  # cycle sampled at 128
    x = net_motion_three_link(swimmer, lo, math.pi / 2).X_over_L
    assert result.value == pytest.approx(x, rel=1e-2)
    assert any(e.reason == 'infeasible' and e.value > result.value for e in result.excluded)


def test_optimal_eta_against_a_scan():
    result = optimal_eta(math.pi / 4, math.pi / 2, 0.5)
    eta = np.linspace(0.28, 0.38, 41)
    x = [
        float(net_motion_three_link(Swimmer.three_link(e, 0.5), math.pi / 4, math.pi / 2).X_over_L)
        for e in eta
    ]
    assert result.parameters['eta'] == pytest.approx(eta[int(np.argmax(x))], abs=3e-3)
    assert max(x) <= result.value + 1e-12


def test_leading_order_eta_maximises_f1():
    result = optimal_eta_leading_order(0.5)
    eta = result.parameters['eta']
    f1 = [three_link_f(Swimmer.three_link(e, 0.5)).f1 for e in (eta - 0.01, eta, eta + 0.01)]
    assert f1[1] > f1[0] and f1[1] > f1[2]
    assert result.value == pytest.approx(f1[1], rel=1e-9)


def test_errors():
    with pytest.raises(OptimizationError, match='joints'):
        optimal_eps(PAPER5, 1.0)
    with pytest.raises(OptimizationError, match='feasible'):
        optimal_phi(Swimmer.prototype_three_link(), 2.5)
    assert not harmonic_feasible(PAPER3, *three_link_parameters(math.pi, 1.0))
