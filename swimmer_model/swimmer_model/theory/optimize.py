"""Optimal gaits and geometry (swimmer_model/doc/model.md "Optima"), with feasibility made explicit.

Every optimiser maximises a signed objective in units of L over feasible parameters only:
- the 3-link objective is X, the displacement in the forward direction (the direction of
  small-amplitude motion, +X for phi in (0, pi)); larger reversed displacements (X < 0)
  are not optima;
- the wave objective is the distance d per period;
- feasibility follows the swimmer's rule (feasibility.py): no overlap where links have
  gaps, joint angles below pi where they touch at the joints.
The search scans a grid with the batch engine, then refines the best feasible point with
bounded Brent steps (nested for two parameters), stopping at a feasibility boundary found by
bisection. Each Optimum also lists what the rules excluded: larger reversed or infeasible
values seen on the scan, and where.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from swimmer_model.gaits.families import family_parameters, three_link_parameters
from swimmer_model.physics.batch import net_motion_harmonic
from swimmer_model.physics.feasibility import harmonic_feasible
from swimmer_model.physics.geometry import GeometryError, Swimmer
from swimmer_model.theory.asymptotics import three_link_coefficients

FEASIBLE_UPPER = math.pi
"""Upper end of the amplitude and phase ranges searched [rad]
(swimmer_model/doc/model.md: eps < pi)."""

SCAN_POINTS = 48
INNER_SCAN_POINTS = 9
"""Grid points of the first scan (per parameter) and of the inner amplitude scans."""
BRENT_XTOL = 1e-9
BOUNDARY_BISECTIONS = 40
BOUNDARY_SNAP = 1e-5
"""A refined optimum this close [rad] to a feasibility boundary is checked against it."""


class OptimizationError(ValueError):
    """No feasible candidate, or a request outside the searchable ranges."""


@dataclass(frozen=True)
class Excluded:
    """A larger value the rules excluded: why, where, and its objective in units of L."""

    reason: str
    parameters: dict[str, float]
    value: float


@dataclass(frozen=True)
class Optimum:
    """The best feasible parameters, the objective there [L], and what was excluded."""

    parameters: dict[str, float]
    value: float
    objective: str
    on_boundary: bool = False
    excluded: tuple[Excluded, ...] = field(default_factory=tuple)

    def as_dict(self) -> dict:
        """Plain-number summary for JSON."""
        return {
            'parameters': dict(self.parameters),
            'value': self.value,
            'objective': self.objective,
            'on_boundary': self.on_boundary,
            'excluded': [
                {'reason': e.reason, 'parameters': dict(e.parameters), 'value': e.value}
                for e in self.excluded
            ],
        }


Objective = Callable[[np.ndarray], np.ndarray]
"""Vectorised objective or feasibility of a 1-D array of parameter values."""


# ---- one parameter ------------------------------------------------------------------------
def _boundary(feasible: Objective, inside: float, outside: float) -> float:
    """The last feasible point between a feasible and an infeasible one (bisection)."""
    for _ in range(BOUNDARY_BISECTIONS):
        middle = 0.5 * (inside + outside)
        if feasible(np.array([middle]))[0]:
            inside = middle
        else:
            outside = middle
    return inside


def _refine(
    objective: Objective,
    feasible: Objective,
    grid: np.ndarray,
    values: np.ndarray,
    ok: np.ndarray,
    lo: float,
    hi: float,
) -> tuple[float, float, bool]:
    """Refine the best admissible grid point: (argmax, max, on_boundary)."""
    best = int(np.argmax(np.where(ok, values, -np.inf)))
    left = grid[best - 1] if best > 0 else lo
    right = grid[best + 1] if best + 1 < grid.size else hi
    left_cut = best > 0 and not ok[best - 1]
    right_cut = best + 1 < grid.size and not ok[best + 1]
    if left_cut:
        left = _boundary(feasible, grid[best], left)
    if right_cut:
        right = _boundary(feasible, grid[best], right)
    if right - left <= BRENT_XTOL:
        return float(grid[best]), float(values[best]), left_cut or right_cut
    result = minimize_scalar(
        lambda x: -objective(np.array([x]))[0],
        bounds=(left, right),
        method='bounded',
        options={'xatol': BRENT_XTOL},
    )
    x, value = float(result.x), float(-result.fun)
    if value < values[best]:
        x, value = float(grid[best]), float(values[best])
    at_edge = False
    for edge, cut in ((left, left_cut), (right, right_cut)):
        if cut and abs(edge - x) < BOUNDARY_SNAP:  # Brent stops just short of a bound
            edge_value = float(objective(np.array([edge]))[0])
            if edge_value >= value:
                x, value, at_edge = float(edge), edge_value, True
    return x, value, at_edge


def _excluded(
    params: dict[str, np.ndarray],
    values: np.ndarray,
    feasible_mask: np.ndarray,
    optimum: float,
    signed: bool,
) -> tuple[Excluded, ...]:
    """Scan points beating the optimum that the rules exclude: the largest infeasible value
    and (signed objectives) the largest reversed |value|. params: name -> grid of values."""
    values, feasible_mask = values.ravel(), feasible_mask.ravel()
    flat = {name: grid.ravel() for name, grid in params.items()}

    def at(i: int, reason: str) -> Excluded:
        return Excluded(
            reason, {name: float(grid[i]) for name, grid in flat.items()}, float(values[i])
        )

    found = []
    infeasible = ~feasible_mask & (values > optimum)
    if np.any(infeasible):
        found.append(at(int(np.argmax(np.where(infeasible, values, -np.inf))), 'infeasible'))
    reversed_ = -values > optimum
    if signed and np.any(reversed_):
        i = int(np.argmin(np.where(reversed_, values, np.inf)))
        found.append(at(i, 'reversed' if feasible_mask[i] else 'reversed, infeasible'))
    return tuple(found)


def _maximize_1d(
    name: str,
    objective: Objective,
    feasible: Objective,
    lo: float,
    hi: float,
    label: str,
    signed: bool,
    scan: int = SCAN_POINTS,
    fixed: dict[str, float] | None = None,
) -> Optimum:
    grid = np.linspace(lo, hi, scan + 2)[1:-1]
    values, feasible_mask = objective(grid), feasible(grid)
    ok = feasible_mask & np.isfinite(values)
    if not np.any(ok):
        raise OptimizationError(f'no feasible {name} in ({lo:.4g}, {hi:.4g})')
    x, value, edge = _refine(objective, feasible, grid, values, ok, lo, hi)
    return Optimum(
        {**(fixed or {}), name: x},
        value,
        label,
        edge,
        _excluded({name: grid}, values, feasible_mask, value, signed),
    )


# ---- gait families ------------------------------------------------------------------------
def _family_objective(
    swimmer: Swimmer, family: str, quantity: str, gamma: float = 0.0
) -> tuple[Callable, Callable]:
    """Objective (X/L or d/L) and feasibility of a gait family at (amplitude, phi)."""

    def objective(amplitude: np.ndarray, phi: np.ndarray) -> np.ndarray:
        params = family_parameters(family, swimmer.n_joints, amplitude, phi, gamma)
        motion = net_motion_harmonic(swimmer, *params)
        return motion.X_over_L if quantity == 'X' else motion.d_over_L

    def feasible(amplitude: np.ndarray, phi: np.ndarray) -> np.ndarray:
        return harmonic_feasible(
            swimmer, *family_parameters(family, swimmer.n_joints, amplitude, phi, gamma)
        )

    return objective, feasible


def _require_joints(swimmer: Swimmer, n_joints: int) -> None:
    if swimmer.n_joints != n_joints:
        raise OptimizationError(
            f'this optimiser needs {n_joints} joints, the swimmer has {swimmer.n_joints}'
        )


def optimal_eps(
    swimmer: Swimmer,
    phi: float,
    gamma: float = 0.0,
    eps_max: float = FEASIBLE_UPPER,
    scan: int = SCAN_POINTS,
) -> Optimum:
    """3-link amplitude eps in (0, eps_max) maximising forward X at fixed phi, gamma [rad]."""
    _require_joints(swimmer, 2)
    objective, feasible = _family_objective(swimmer, 'harmonic_3link', 'X', gamma)
    return _maximize_1d(
        'eps',
        lambda e: objective(e, phi),
        lambda e: feasible(e, phi),
        0.0,
        eps_max,
        'X',
        True,
        scan,
        {'phi': phi},
    )


def optimal_phi(
    swimmer: Swimmer, eps: float, gamma: float = 0.0, scan: int = SCAN_POINTS
) -> Optimum:
    """3-link phase phi in (0, pi) maximising forward X at fixed eps, gamma [rad]."""
    _require_joints(swimmer, 2)
    objective, feasible = _family_objective(swimmer, 'harmonic_3link', 'X', gamma)
    if not np.all(feasible(np.array([eps]), np.array([math.pi / 2]))):
        raise OptimizationError(f'amplitude eps = {eps} is not feasible for {swimmer.name}')
    return _maximize_1d(
        'phi',
        lambda p: objective(eps, p),
        lambda p: feasible(eps, p),
        0.0,
        math.pi,
        'X',
        True,
        scan,
        {'eps': eps},
    )


def optimal_eta(
    eps: float, phi: float, alpha: float, delta: float = 1.0, scan: int = 40
) -> Optimum:
    """Length ratio eta in (0, 1) of the paper's 3-link family (a_k = l_k, b = alpha*a)
    maximising forward X / L of the fixed gait (eps, phi) [rad]."""

    def objective(eta: np.ndarray) -> np.ndarray:
        return np.array([_three_link_x(float(e), alpha, delta, eps, phi) for e in eta])

    def feasible(eta: np.ndarray) -> np.ndarray:
        return np.full(eta.shape, abs(eps) < FEASIBLE_UPPER)

    return _maximize_1d(
        'eta', objective, feasible, 0.0, 1.0, 'X', True, scan, {'eps': eps, 'phi': phi}
    )


def _three_link_x(eta: float, alpha: float, delta: float, eps: float, phi: float) -> float:
    try:
        swimmer = Swimmer.three_link(eta, alpha, delta)
    except GeometryError as error:
        raise OptimizationError(str(error)) from None
    return float(net_motion_harmonic(swimmer, *three_link_parameters(eps, phi)).X_over_L)


def optimal_eta_leading_order(alpha: float, delta: float = 1.0, scan: int = 40) -> Optimum:
    """Length ratio eta in (0, 1) maximising the leading-order coefficient f1(eta) / L of the
    paper's 3-link family (X2 = f1 sin(phi), so the optimum holds for every phi)."""

    def objective(eta: np.ndarray) -> np.ndarray:
        return np.array([_three_link_f1(float(e), alpha, delta) for e in eta])

    return _maximize_1d(
        'eta', objective, lambda eta: np.ones(eta.shape, dtype=bool), 0.0, 1.0, 'f1', False, scan
    )


def _three_link_f1(eta: float, alpha: float, delta: float) -> float:
    try:
        swimmer = Swimmer.three_link(eta, alpha, delta)
    except GeometryError as error:
        raise OptimizationError(str(error)) from None
    return float(three_link_coefficients(swimmer, math.pi / 2.0, order=2).X[2] / swimmer.length)


# ---- two parameters -----------------------------------------------------------------------
def _maximize_2d(
    names: tuple[str, str],
    objective: Callable,
    feasible: Callable,
    label: str,
    signed: bool,
    scan: int,
) -> Optimum:
    """Maximise over (amplitude, phi) in (0, pi) x (0, pi): scan, then nested Brent."""
    amp_name, phase_name = names
    grid = np.linspace(0.0, FEASIBLE_UPPER, scan + 2)[1:-1]
    amp, phase = np.meshgrid(grid, grid, indexing='ij')
    values, feasible_mask = objective(amp, phase), feasible(amp, phase)
    ok = feasible_mask & np.isfinite(values)
    if not np.any(ok):
        raise OptimizationError('no feasible gait on the scan grid')
    i, j = np.unravel_index(np.argmax(np.where(ok, values, -np.inf)), values.shape)
    # the amplitude optimum moves little with phi: search two scan steps either side
    amp_lo = grid[i - 2] if i >= 2 else 0.0
    amp_hi = grid[i + 2] if i + 2 < scan else FEASIBLE_UPPER

    def inner(phi: float) -> Optimum:
        return _maximize_1d(
            amp_name,
            lambda a: objective(a, phi),
            lambda a: feasible(a, phi),
            amp_lo,
            amp_hi,
            label,
            False,
            INNER_SCAN_POINTS,
            {phase_name: phi},
        )

    def outer(phi: np.ndarray) -> np.ndarray:
        out = []
        for p in phi:
            try:
                out.append(inner(float(p)).value)
            except OptimizationError:
                out.append(-1e9)  # no feasible amplitude: worse than any value
        return np.array(out)

    phi_lo = grid[j - 1] if j > 0 else 0.0
    phi_hi = grid[j + 1] if j + 1 < scan else math.pi
    result = minimize_scalar(
        lambda p: -outer(np.array([p]))[0],
        bounds=(phi_lo, phi_hi),
        method='bounded',
        options={'xatol': BRENT_XTOL},
    )
    best = inner(float(result.x))
    if best.value < values[i, j]:
        best = Optimum(
            {amp_name: float(grid[i]), phase_name: float(grid[j])}, float(values[i, j]), label
        )
    return Optimum(
        best.parameters,
        best.value,
        label,
        best.on_boundary,
        _excluded({amp_name: amp, phase_name: phase}, values, feasible_mask, best.value, signed),
    )


def optimal_three_link(swimmer: Swimmer, gamma: float = 0.0, scan: int = SCAN_POINTS) -> Optimum:
    """The 3-link global optimum of forward X over (eps, phi) in (0, pi) x (0, pi)."""
    _require_joints(swimmer, 2)
    objective, feasible = _family_objective(swimmer, 'harmonic_3link', 'X', gamma)
    return _maximize_2d(('eps', 'phi'), objective, feasible, 'X', True, scan)


def optimal_wave(swimmer: Swimmer, scan: int = SCAN_POINTS) -> Optimum:
    """The travelling-wave optimum of the distance d over (A, phi) in (0, pi) x (0, pi)."""
    objective, feasible = _family_objective(swimmer, 'travelling_wave', 'd')
    return _maximize_2d(('A', 'phi'), objective, feasible, 'd', False, scan)


# ---- turning ------------------------------------------------------------------------------
TURNING_OFFSET = 1e-3
"""Offset gamma [rad] of the central difference giving kappa * L / gamma at gamma -> 0."""


def turning_curvature(
    swimmer: Swimmer, eps: np.ndarray, phi: float = math.pi / 2.0, gamma: float = TURNING_OFFSET
) -> np.ndarray:
    """kappa * L / gamma of the 3-link gait at amplitudes eps [rad], in the small-gamma limit.

    kappa = Delta_beta / X; Delta_beta is odd and X even in gamma, so the central difference
    (Delta_beta(+gamma) - Delta_beta(-gamma)) / (2 gamma X(0)) has an O(gamma^2) error.
    """
    _require_joints(swimmer, 2)
    eps = np.asarray(eps, dtype=float)
    offsets = np.array([gamma, -gamma, 0.0]).reshape((3,) + (1,) * eps.ndim)
    motion = net_motion_harmonic(swimmer, *three_link_parameters(eps, phi, offsets))
    slope = (motion.dbeta[0] - motion.dbeta[1]) / (2.0 * gamma)
    return swimmer.length * slope / motion.X[2]
