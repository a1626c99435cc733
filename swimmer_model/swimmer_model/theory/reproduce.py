"""The paper's theoretical section, recomputed: figures, grids and the summary JSON.

3-link theory case eta = 1/3, alpha = 0.5 (a_k = l_k, L = 1, delta = 1) and the 5-link case
a = 1, b = 0.5, l = 1.1. Optima are the feasible, forward ones (optimize.py); the larger
reversed or infeasible values the rules exclude are listed in details.json.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from swimmer_model.physics.batch import net_motion_three_link
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.theory import asymptotics, optimize, plots
from swimmer_model.theory.parameter_sweep import sweep

PAPER_ETA = 1.0 / 3.0
PAPER_ALPHA = 0.5
EPS_QUARTER_PI = math.pi / 4.0
PHI_HALF_PI = math.pi / 2.0

CURVE_POINTS = 200
ETA_POINTS = 49
GRID_3LINK = 100
GRID_5LINK = 60


def _three_link_optima(sw3: Swimmer, f: asymptotics.ThreeLinkCoefficients) -> dict:
    """All 3-link answers, as Optimum objects or (parameter, value) pairs."""
    eps_asym, x_eps_asym = asymptotics.optimal_amplitude(f.f1, f.f2)  # sin(2 phi) = 0
    phi_asym, x_phi_asym = asymptotics.optimal_phase(f, EPS_QUARTER_PI)
    return {
        'eps': optimize.optimal_eps(sw3, PHI_HALF_PI),
        'eps_asymptotic': (eps_asym, x_eps_asym / sw3.length),
        'phi': optimize.optimal_phi(sw3, EPS_QUARTER_PI),
        'phi_asymptotic': (phi_asym, x_phi_asym / sw3.length),
        'eta': optimize.optimal_eta(EPS_QUARTER_PI, PHI_HALF_PI, PAPER_ALPHA),
        'eta_leading': optimize.optimal_eta_leading_order(PAPER_ALPHA),
        'global': optimize.optimal_three_link(sw3),
        'kappa': asymptotics.curvature_constant(sw3),
    }


def summary_json(
    sw3: Swimmer, f: asymptotics.ThreeLinkCoefficients, three: dict, five: optimize.Optimum
) -> dict:
    """The summary with exactly the keys of the issue; X and d as fractions of L."""
    length = sw3.length
    return {
        'three_link': {
            'eps_opt_at_phi_half_pi': {
                'eps': three['eps'].parameters['eps'],
                'X_over_L': three['eps'].value,
            },
            'eps_opt_asymptotic': {
                'eps': three['eps_asymptotic'][0],
                'X_over_L': three['eps_asymptotic'][1],
            },
            'phi_opt_at_eps_quarter_pi': {
                'phi': three['phi'].parameters['phi'],
                'X_over_L': three['phi'].value,
            },
            'phi_opt_asymptotic_at_eps_quarter_pi': {
                'phi': three['phi_asymptotic'][0],
                'X_over_L': three['phi_asymptotic'][1],
            },
            'eta_opt_at_eps_quarter_pi': {
                'eta': three['eta'].parameters['eta'],
                'X_over_L': three['eta'].value,
            },
            'eta_opt_leading_order': {'eta': three['eta_leading'].parameters['eta']},
            'global_opt': {
                'eps': three['global'].parameters['eps'],
                'phi': three['global'].parameters['phi'],
                'X_over_L': three['global'].value,
            },
            'f1_over_L': f.f1 / length,
            'f2_over_L': f.f2 / length,
            'f3_over_L': f.f3 / length,
            'kappa_L_over_gamma': three['kappa'],
        },
        'five_link': {
            'global_opt': {
                'A': five.parameters['A'],
                'phi': five.parameters['phi'],
                'd_over_L': five.value,
            }
        },
    }


def _figure_eps(sw3: Swimmer, f: asymptotics.ThreeLinkCoefficients, three: dict, out: Path) -> Path:
    eps = np.linspace(0.0, math.pi, CURVE_POINTS + 1)[1:]
    numeric = net_motion_three_link(sw3, eps, PHI_HALF_PI).X_over_L
    leading = eps**2 * f.f1 / sw3.length
    following = leading + eps**4 * f.f2 / sw3.length
    best, (eps_a, x_a) = three['eps'], three['eps_asymptotic']
    return plots.plot_curves(
        [
            plots.Curve(eps, numeric, 'numerical'),
            plots.Curve(eps, leading, 'eps^2 X2 (leading order)', '--'),
            plots.Curve(eps, following, 'eps^2 X2 + eps^4 X4 (next order)', ':'),
        ],
        [
            plots.Marker(
                best.parameters['eps'],
                best.value,
                f'optimum eps = {best.parameters["eps"]:.3f}, X/L = {best.value:.4f}',
            ),
            plots.Marker(eps_a, x_a, f'asymptotic eps* = {eps_a:.3f}, X/L = {x_a:.4f}', 's'),
        ],
        out / 'x_vs_eps.png',
        'eps [rad]',
        'X / L',
        '3-link (eta = 1/3, alpha = 0.5), phi = pi/2; X < 0: reversed',
        _limits(numeric),
    )


def _figure_phi(sw3: Swimmer, f: asymptotics.ThreeLinkCoefficients, three: dict, out: Path) -> Path:
    phi = np.linspace(0.0, math.pi, CURVE_POINTS + 1)
    eps = EPS_QUARTER_PI
    numeric = net_motion_three_link(sw3, eps, phi).X_over_L
    leading = eps**2 * f.x2(phi) / sw3.length
    following = leading + eps**4 * f.x4(phi) / sw3.length
    best, (phi_a, x_a) = three['phi'], three['phi_asymptotic']
    return plots.plot_curves(
        [
            plots.Curve(phi, numeric, 'numerical'),
            plots.Curve(phi, leading, 'eps^2 X2 (leading order)', '--'),
            plots.Curve(phi, following, 'eps^2 X2 + eps^4 X4 (next order)', ':'),
        ],
        [
            plots.Marker(
                best.parameters['phi'],
                best.value,
                f'optimum phi = {best.parameters["phi"]:.3f}, X/L = {best.value:.4f}',
            ),
            plots.Marker(phi_a, x_a, f'asymptotic phi = {phi_a:.3f}, X/L = {x_a:.4f}', 's'),
        ],
        out / 'x_vs_phi.png',
        'phi [rad]',
        'X / L',
        '3-link (eta = 1/3, alpha = 0.5), eps = pi/4',
    )


def _figure_eta(three: dict, out: Path) -> Path:
    eta = np.linspace(0.02, 0.98, ETA_POINTS)
    numeric, leading, following = [], [], []
    eps = EPS_QUARTER_PI
    for value in eta:
        swimmer = Swimmer.three_link(float(value), PAPER_ALPHA)
        numeric.append(float(net_motion_three_link(swimmer, eps, PHI_HALF_PI).X_over_L))
        coeffs = asymptotics.three_link_coefficients(swimmer, PHI_HALF_PI)
        leading.append(eps**2 * coeffs.X[2] / swimmer.length)
        following.append(leading[-1] + eps**4 * coeffs.X[4] / swimmer.length)
    best, lead = three['eta'], three['eta_leading']
    lead_eta = lead.parameters['eta']
    return plots.plot_curves(
        [
            plots.Curve(eta, np.array(numeric), 'numerical'),
            plots.Curve(eta, np.array(leading), 'eps^2 X2 (leading order)', '--'),
            plots.Curve(eta, np.array(following), 'eps^2 X2 + eps^4 X4 (next order)', ':'),
        ],
        [
            plots.Marker(
                best.parameters['eta'],
                best.value,
                f'optimum eta = {best.parameters["eta"]:.3f}, X/L = {best.value:.4f}',
            ),
            plots.Marker(
                lead_eta, eps**2 * lead.value, f'leading-order optimum eta = {lead_eta:.3f}', 's'
            ),
        ],
        out / 'x_vs_eta.png',
        'eta = 2 l_middle / L',
        'X / L',
        '3-link (alpha = 0.5), eps = pi/4, phi = pi/2',
    )


TURNING_EPS_MAX = 2.0
"""Largest amplitude of the turning curve [rad]: X vanishes at the reversal (near 2.4 rad
for the paper's case), where kappa = Delta_beta / X diverges."""


def _figure_turning(sw3: Swimmer, kappa: float, out: Path) -> Path:
    eps = np.linspace(0.05, TURNING_EPS_MAX, 60)
    curve = optimize.turning_curvature(sw3, eps, PHI_HALF_PI)
    return plots.plot_curves(
        [
            plots.Curve(eps, curve, 'numerical, gamma -> 0'),
            plots.Curve(
                eps, np.full_like(eps, kappa), f'small-amplitude constant {kappa:.4f}', '--'
            ),
        ],
        [],
        out / 'turning_curvature.png',
        'eps [rad]',
        'kappa L / gamma',
        '3-link (eta = 1/3, alpha = 0.5), phi = pi/2: turning with offset gamma',
    )


def _limits(values: np.ndarray) -> tuple[float, float]:
    span = float(np.max(values) - np.min(values))
    return float(np.min(values)) - 0.15 * span, float(np.max(values)) + 0.3 * span


def reproduce(
    out_dir: str | Path,
    grid_3link: int = GRID_3LINK,
    grid_5link: int = GRID_5LINK,
    workers: int = 2,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Write figures, grid CSVs, summary.json and details.json to out_dir; return the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda message: None)
    sw3, sw5 = Swimmer.three_link(PAPER_ETA, PAPER_ALPHA), Swimmer.paper_five_link()
    say('3-link coefficients and optima')
    f = asymptotics.three_link_f(sw3)
    three = _three_link_optima(sw3, f)
    say('5-link optimum')
    five = optimize.optimal_wave(sw5)
    say('curves')
    _figure_eps(sw3, f, three, out)
    _figure_phi(sw3, f, three, out)
    _figure_eta(three, out)
    _figure_turning(sw3, three['kappa'], out)
    say(f'3-link map {grid_3link} x {grid_3link}')
    amplitude = np.linspace(0.0, math.pi, grid_3link + 1)[1:]
    phi = np.linspace(0.0, math.pi, grid_3link)
    map3 = sweep(sw3, 'harmonic_3link', amplitude, phi, workers=workers)
    map3.write_csv(out / 'map_3link.csv')
    plots.plot_sweep(
        map3,
        'X',
        out / 'map_3link.png',
        three['global'],
        '3-link (eta = 1/3, alpha = 0.5): X / L; dashed: X = 0 (reversal)',
    )
    say(f'5-link map {grid_5link} x {grid_5link}')
    amplitude = np.linspace(0.0, math.pi, grid_5link + 1)[1:]
    phi = np.linspace(0.0, math.pi, grid_5link)
    map5 = sweep(sw5, 'travelling_wave', amplitude, phi, workers=workers)
    map5.write_csv(out / 'map_5link.csv')
    plots.plot_sweep(
        map5, 'd', out / 'map_5link.png', five, '5-link (a = 1, b = 0.5, l = 1.1): d / L'
    )
    summary = summary_json(sw3, f, three, five)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    details = {
        name: value.as_dict()
        for name, value in three.items()
        if isinstance(value, optimize.Optimum)
    }
    details['five_link_global'] = five.as_dict()
    details['three_link_f_residual'] = f.residual
    (out / 'details.json').write_text(json.dumps(details, indent=2) + '\n')
    return summary
