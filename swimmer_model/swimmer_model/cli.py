"""`python -m swimmer_model`: simulate, sweep, optimize, asymptotic, reproduce.

Each subcommand takes a swimmer (a paper case, a prototype, or a robot YAML) and prints
its answer; optimize, asymptotic and reproduce also print JSON with --json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.gaits.families import (
    GAIT_FAMILIES,
    TWO_PARAMETER_FAMILIES,
    AmplitudeRamp,
    Gait,
    GaitError,
    HarmonicGait,
    ThreeLinkHarmonic,
    TravellingWave,
    family_parameters,
)
from swimmer_model.physics.geometry import GeometryError, Swimmer
from swimmer_model.physics.simulate import net_motion, trajectory
from swimmer_model.theory.asymptotics import (
    AsymptoticError,
    coefficients,
    curvature_constant,
    optimal_amplitude,
    optimal_phase,
    three_link_f,
)
from swimmer_model.theory.optimize import (
    OptimizationError,
    Optimum,
    optimal_eps,
    optimal_eta,
    optimal_eta_leading_order,
    optimal_phi,
    optimal_three_link,
    optimal_wave,
    turning_curvature,
)

SWIMMERS = {
    'paper-3link': lambda eta, alpha: Swimmer.three_link(eta, alpha),
    'paper-5link': lambda eta, alpha: Swimmer.paper_five_link(),
    'prototype-3link': lambda eta, alpha: Swimmer.prototype_three_link(),
    'prototype-5link': lambda eta, alpha: Swimmer.prototype_five_link(),
}
DEFAULT_WORKERS = min(2, os.cpu_count() or 1)


class Progress:
    """A one-line progress bar on a stream, redrawn at most every REDRAW seconds."""

    WIDTH = 30
    REDRAW = 0.1

    def __init__(
        self, total: int, label: str, stream: TextIO | None = None, enabled: bool = True
    ) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = stream or sys.stderr
        self.done, self.start, self.drawn = 0, time.monotonic(), 0.0

    def __call__(self, count: int) -> None:
        self.done += count
        now = time.monotonic()
        if self.enabled and (now - self.drawn >= self.REDRAW or self.done >= self.total):
            filled = int(self.WIDTH * self.done / self.total)
            self.stream.write(
                f'\r{self.label} [{"#" * filled}{"." * (self.WIDTH - filled)}] '
                f'{self.done}/{self.total} {now - self.start:.1f} s'
            )
            if self.done >= self.total:
                self.stream.write('\n')
            self.stream.flush()
            self.drawn = now


# ---- arguments ---------------------------------------------------------------------------
def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.replace(',', ' ').split()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'expected numbers separated by commas, got {text!r}'
        ) from None


def _add_swimmer(parser: argparse.ArgumentParser, default: str = 'paper-3link') -> None:
    group = parser.add_argument_group('swimmer')
    group.add_argument(
        '--swimmer',
        choices=sorted(SWIMMERS),
        default=default,
        help=f'a paper case or prototype of swimmer_model/doc/model.md (default {default})',
    )
    group.add_argument(
        '--robot', type=Path, help='robot YAML (swimmer_bringup/config); overrides --swimmer'
    )
    group.add_argument(
        '--eta',
        type=float,
        default=1.0 / 3.0,
        help='paper-3link length ratio 2*l_middle/L (default 1/3)',
    )
    group.add_argument(
        '--alpha', type=float, default=0.5, help='paper-3link aspect ratio b/a (default 0.5)'
    )
    group.add_argument('--delta', type=float, help='added-mass factor in (0, 1]')
    group.add_argument('--base-link', type=int, help='0-based body-frame link')


def _swimmer(args: argparse.Namespace) -> Swimmer:
    if args.robot is not None:
        swimmer = load_robot(args.robot).swimmer
    else:
        swimmer = SWIMMERS[args.swimmer](args.eta, args.alpha)
    if args.delta is not None:
        swimmer = swimmer.with_delta(args.delta)
    if args.base_link is not None:
        swimmer = swimmer.with_base_link(args.base_link)
    return swimmer


def _add_gait(parser: argparse.ArgumentParser, timing: bool = True) -> None:
    group = parser.add_argument_group('gait')
    group.add_argument(
        '--family',
        choices=GAIT_FAMILIES,
        help='3-link harmonic (eps, phi, gamma), travelling wave (amplitude, '
        'phi) or per-joint harmonic (default: harmonic_3link for 3 links, '
        'travelling_wave otherwise)',
    )
    group.add_argument('--eps', type=float, default=math.pi / 4, help='3-link amplitude [rad]')
    group.add_argument('--phi', type=float, default=math.pi / 2, help='phase difference [rad]')
    group.add_argument('--gamma', type=float, default=0.0, help='3-link offset [rad]')
    group.add_argument('--amplitude', type=float, default=0.48, help='wave amplitude A [rad]')
    group.add_argument('--amplitudes', type=_floats, help='harmonic: per-joint amplitudes [rad]')
    group.add_argument('--phases', type=_floats, help='harmonic: per-joint phases [rad]')
    group.add_argument('--offsets', type=_floats, help='harmonic: per-joint offsets [rad]')
    if not timing:
        return
    group.add_argument(
        '--frequency',
        type=float,
        default=1.0 / (2.0 * math.pi),
        help='cycles per second [Hz] (default 1/(2 pi): period 2 pi)',
    )
    group.add_argument(
        '--ramp-cycles',
        type=int,
        default=0,
        help='whole cycles to ramp in and out (0: steady periodic gait)',
    )


def _family(args: argparse.Namespace, swimmer: Swimmer) -> str:
    """--family, or the default: the 3-link harmonic for 3 links, else the travelling wave."""
    return args.family or ('harmonic_3link' if swimmer.n_joints == 2 else 'travelling_wave')


def _gait(args: argparse.Namespace, swimmer: Swimmer) -> Gait:
    family = _family(args, swimmer)
    omega = 2.0 * math.pi * args.frequency
    if family == 'harmonic_3link':
        gait: Gait = ThreeLinkHarmonic(args.eps, args.phi, args.gamma, omega)
    elif family == 'travelling_wave':
        gait = TravellingWave(swimmer.n_joints, args.amplitude, args.phi, omega)
    else:
        if args.amplitudes is None or args.phases is None:
            raise GaitError('--family harmonic needs --amplitudes and --phases')
        gait = HarmonicGait(args.amplitudes, args.phases, args.offsets, omega)
    if gait.n_joints != swimmer.n_joints:
        raise GaitError(f'the gait has {gait.n_joints} joints, the swimmer {swimmer.n_joints}')
    if args.ramp_cycles > 0:
        gait = AmplitudeRamp(gait, args.ramp_cycles, args.periods)
    return gait


def _print_json(data: dict, stream: TextIO) -> None:
    stream.write(json.dumps(data, indent=2) + '\n')


def _describe(optimum: Optimum) -> str:
    params = ', '.join(f'{k} = {v:.6g}' for k, v in optimum.parameters.items())
    lines = [
        f'optimum: {params}: {optimum.objective}/L = {optimum.value:.6g}'
        + (' (on the feasibility boundary)' if optimum.on_boundary else '')
    ]
    for item in optimum.excluded:
        where = ', '.join(f'{k} = {v:.4g}' for k, v in item.parameters.items())
        lines.append(
            f'  excluded ({item.reason}): {optimum.objective}/L = {item.value:.4g} at {where}'
        )
    return '\n'.join(lines)


# ---- subcommands -----------------------------------------------------------------------
def cmd_simulate(args: argparse.Namespace, out: TextIO) -> int:
    swimmer = _swimmer(args)
    gait = _gait(args, swimmer)
    path = trajectory(swimmer, gait, args.periods, args.samples)
    csv = path.write_csv(args.out / 'trajectory.csv')
    from swimmer_model.theory.plots import plot_trajectory  # matplotlib only when plotting

    png = plot_trajectory(swimmer, path, args.out / 'trajectory.png', f'{swimmer.name}: {gait!r}')
    x, y, beta = path.net()
    periods = path.t[-1] / gait.period
    out.write(
        f'swimmer {swimmer.name}, L = {swimmer.length:.6g}\n'
        f'gait {gait!r}\n'
        f'over {periods:.6g} periods: X/L = {x / swimmer.length:.6g}, '
        f'Y/L = {y / swimmer.length:.6g}, dbeta = {beta:.6g} rad\n'
    )
    if gait.is_periodic:
        motion = net_motion(swimmer, gait)
        out.write(
            f'per period: X/L = {motion.X_over_L:.9g}, Y/L = {motion.Y_over_L:.9g}, '
            f'dbeta = {motion.dbeta:.9g} rad, d/L = {motion.d_over_L:.9g}\n'
        )
    out.write(f'wrote {csv}\nwrote {png}\n')
    return 0


def cmd_sweep(args: argparse.Namespace, out: TextIO) -> int:
    from swimmer_model.theory.parameter_sweep import sweep
    from swimmer_model.theory.plots import plot_sweep

    swimmer = _swimmer(args)
    family = _family(args, swimmer)
    quantity = args.quantity or ('X' if family == 'harmonic_3link' else 'd')
    family_parameters(family, swimmer.n_joints, 0.0, 0.0, args.gamma)  # validate early
    amplitude = np.linspace(0.0, args.amp_max, args.n_amp + 1)[1:]
    phi = np.linspace(0.0, args.phi_max, args.n_phi)
    progress = Progress(amplitude.size * phi.size, 'sweep', enabled=not args.no_progress)
    result = sweep(swimmer, family, amplitude, phi, args.gamma, args.workers, progress=progress)
    optimum = None  # the optimisers search (0, pi) x (0, pi): mark theirs on that grid
    if args.amp_max == math.pi and args.phi_max == math.pi:
        if family == 'harmonic_3link' and quantity == 'X':
            optimum = optimal_three_link(swimmer, args.gamma)
        elif family == 'travelling_wave' and quantity == 'd':
            optimum = optimal_wave(swimmer)
    csv = result.write_csv(args.out / 'sweep.csv')
    png = plot_sweep(
        result,
        quantity,
        args.out / 'sweep.png',
        optimum,
        f'{swimmer.name}: {quantity} / L, {family}',
    )
    values = result.X if quantity == 'X' else result.d
    ok = result.feasible & np.isfinite(values)
    if np.any(ok):
        i, j = np.unravel_index(np.argmax(np.where(ok, values, -np.inf)), values.shape)
        out.write(
            f'best feasible grid point: {result.amplitude_name} = {amplitude[i]:.6g}, '
            f'phi = {phi[j]:.6g}: {quantity}/L = {values[i, j]:.6g}\n'
        )
    if optimum is not None:
        out.write(_describe(optimum) + '\n')
    out.write(
        f'largest error estimate {np.max(result.error):.2e} (units of L)\n'
        f'wrote {csv}\nwrote {png}\n'
    )
    return 0


def cmd_optimize(args: argparse.Namespace, out: TextIO) -> int:
    swimmer = _swimmer(args)
    what = args.what
    if what == 'turning':
        eps = np.linspace(args.eps_min, args.eps_max, args.points)
        curve = turning_curvature(swimmer, eps, args.phi)
        limit = curvature_constant(swimmer, args.phi)
        result = {
            'kappa_L_over_gamma_small_amplitude': limit,
            'phi': args.phi,
            'eps': eps.tolist(),
            'kappa_L_over_gamma': curve.tolist(),
        }
        text = '\n'.join(
            [f'kappa L / gamma -> {limit:.6g} as eps -> 0']
            + [f'  eps = {e:.4g}: {k:.6g}' for e, k in zip(eps, curve, strict=True)]
        )
    else:
        optimizers = {
            'eps': lambda: optimal_eps(swimmer, args.phi, args.gamma),
            'phi': lambda: optimal_phi(swimmer, args.eps, args.gamma),
            'eta': lambda: optimal_eta(args.eps, args.phi, args.alpha),
            'eta-leading': lambda: optimal_eta_leading_order(args.alpha),
            'global': lambda: (
                optimal_three_link(swimmer, args.gamma)
                if swimmer.n_joints == 2
                else optimal_wave(swimmer)
            ),
            'travelling_wave': lambda: optimal_wave(swimmer),
        }
        optimum = optimizers[what]()
        result, text = optimum.as_dict(), _describe(optimum)
    if args.json:
        _print_json({'swimmer': swimmer.name, 'what': what, **result}, out)
    else:
        out.write(f'{swimmer.name}: {what}\n{text}\n')
    return 0


def cmd_asymptotic(args: argparse.Namespace, out: TextIO) -> int:
    swimmer = _swimmer(args)
    family = _family(args, swimmer)
    if family == 'harmonic':
        if args.amplitudes is None or args.phases is None:
            raise GaitError('--family harmonic needs --amplitudes and --phases')
        params = (
            np.array(args.amplitudes),
            np.array(args.phases),
            None if args.offsets is None else np.array(args.offsets),
        )
    else:
        params = family_parameters(family, swimmer.n_joints, 1.0, args.phi, args.gamma)
    coeffs = coefficients(swimmer, *params, order=4, method=args.method)
    length = swimmer.length
    result: dict = {
        'swimmer': swimmer.name,
        'gait': family,
        'phi': args.phi,
        'method': args.method,
        'X2_over_L': float(coeffs.X[2]) / length,
        'X4_over_L': float(coeffs.X[4]) / length,
        'Y2_over_L': float(coeffs.Y[2]) / length,
        'dbeta2': float(coeffs.dbeta[2]),
    }
    try:
        eps, value = optimal_amplitude(float(coeffs.X[2]), float(coeffs.X[4]))
        result['eps_opt_asymptotic'] = {'eps': eps, 'X_over_L': value / length}
    except AsymptoticError as error:
        result['eps_opt_asymptotic'] = str(error)
    if family == 'harmonic_3link' and swimmer.n_links == 3:
        f = three_link_f(swimmer, args.method)
        phase, value = optimal_phase(f, args.eps)
        result.update(
            {
                'f1_over_L': f.f1 / length,
                'f2_over_L': f.f2 / length,
                'f3_over_L': f.f3 / length,
                'phi_opt_asymptotic': {'eps': args.eps, 'phi': phase, 'X_over_L': value / length},
                'kappa_L_over_gamma': curvature_constant(swimmer),
            }
        )
    if args.json:
        _print_json(result, out)
    else:
        for key, value in result.items():
            out.write(f'{key}: {value}\n')
    return 0


def cmd_reproduce(args: argparse.Namespace, out: TextIO) -> int:
    from swimmer_model.theory.reproduce import reproduce

    start = time.monotonic()

    def say(message: str) -> None:
        sys.stderr.write(f'[{time.monotonic() - start:6.1f} s] {message}\n')

    summary = reproduce(
        args.out, args.grid_3link, args.grid_5link, args.workers, None if args.quiet else say
    )
    if args.json:
        _print_json(summary, out)
    else:
        three, five = summary['three_link'], summary['five_link']['global_opt']
        out.write(
            f'3-link (eta = 1/3, alpha = 0.5): f1/L = {three["f1_over_L"]:.6g}, '
            f'f2/L = {three["f2_over_L"]:.6g}, f3/L = {three["f3_over_L"]:.6g}\n'
        )
        for key in (
            'eps_opt_at_phi_half_pi',
            'eps_opt_asymptotic',
            'phi_opt_at_eps_quarter_pi',
            'phi_opt_asymptotic_at_eps_quarter_pi',
            'eta_opt_at_eps_quarter_pi',
            'eta_opt_leading_order',
            'global_opt',
        ):
            out.write(f'  {key}: {three[key]}\n')
        out.write(
            f'  kappa L / gamma = {three["kappa_L_over_gamma"]:.6g}\n'
            f'5-link (a = 1, b = 0.5, l = 1.1): optimum {five}\n'
            f'wrote figures, grids, summary.json and details.json to {args.out}\n'
        )
    return 0


# ---- parser -----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='python -m swimmer_model',
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    simulate = commands.add_parser(
        'simulate',
        help='a gait in, trajectory CSV and plot out',
        description='Body trajectory of a swimmer following a gait, '
        'from rest at the origin: trajectory.csv and trajectory.png.',
    )
    _add_swimmer(simulate)
    _add_gait(simulate)
    simulate.add_argument(
        '--periods',
        type=int,
        default=3,
        help='whole periods to simulate (held periods when ramped)',
    )
    simulate.add_argument('--samples', type=int, default=200, help='poses per period')
    simulate.add_argument('--out', type=Path, default=Path('.'), help='output directory')
    simulate.set_defaults(run=cmd_simulate)

    sweep = commands.add_parser(
        'sweep',
        help='X or d over an (amplitude, phi) grid',
        description='Net motion per period over a grid of amplitude '
        'and phase: sweep.csv and a contour plot sweep.png with the '
        'optimum marked and infeasible gaits hatched.',
    )
    _add_swimmer(sweep)
    sweep.add_argument(
        '--family',
        choices=TWO_PARAMETER_FAMILIES,
        help='gait family (default: harmonic_3link for 3 links, travelling_wave otherwise)',
    )
    sweep.add_argument(
        '--quantity',
        choices=('X', 'd'),
        help='plotted quantity (default X for harmonic_3link, d for travelling_wave)',
    )
    sweep.add_argument('--gamma', type=float, default=0.0, help='3-link offset [rad]')
    sweep.add_argument('--n-amp', type=int, default=100, help='amplitudes in (0, amp-max]')
    sweep.add_argument('--n-phi', type=int, default=100, help='phases in [0, phi-max]')
    sweep.add_argument('--amp-max', type=float, default=math.pi, help='largest amplitude [rad]')
    sweep.add_argument('--phi-max', type=float, default=math.pi, help='largest phase [rad]')
    sweep.add_argument(
        '--workers',
        type=int,
        default=DEFAULT_WORKERS,
        help=f'processes (default {DEFAULT_WORKERS})',
    )
    sweep.add_argument('--no-progress', action='store_true', help='no progress bar')
    sweep.add_argument('--out', type=Path, default=Path('.'), help='output directory')
    sweep.set_defaults(run=cmd_sweep)

    optimize = commands.add_parser(
        'optimize',
        help='optimal amplitude, phase, eta, turning',
        description='Feasible forward optima (swimmer_model/doc/model.md): eps at '
        'fixed phi, phi at fixed eps, eta at a fixed gait, eta of '
        'the leading order, the global (amplitude, phi) optimum, '
        'and the turning curvature kappa L / gamma.',
    )
    _add_swimmer(optimize)
    optimize.add_argument(
        'what',
        choices=('eps', 'phi', 'eta', 'eta-leading', 'global', 'travelling_wave', 'turning'),
    )
    optimize.add_argument('--eps', type=float, default=math.pi / 4, help='fixed eps [rad]')
    optimize.add_argument('--phi', type=float, default=math.pi / 2, help='fixed phi [rad]')
    optimize.add_argument('--gamma', type=float, default=0.0, help='3-link offset [rad]')
    optimize.add_argument('--eps-min', type=float, default=0.05, help='turning: first eps')
    optimize.add_argument(
        '--eps-max',
        type=float,
        default=2.0,
        help='turning: last eps (kappa diverges where X reverses)',
    )
    optimize.add_argument('--points', type=int, default=11, help='turning: eps values')
    optimize.add_argument('--json', action='store_true', help='print JSON')
    optimize.set_defaults(run=cmd_optimize)

    asymptotic = commands.add_parser(
        'asymptotic',
        help='small-amplitude coefficients',
        description='X = eps^2 X2 + eps^4 X4 + ... for the gait '
        'direction given (amplitude 1); for the 3-link also '
        'f1, f2, f3, the asymptotic optima and kappa L / gamma.',
    )
    _add_swimmer(asymptotic)
    _add_gait(asymptotic, timing=False)
    asymptotic.add_argument(
        '--method',
        choices=('series', 'fit'),
        default='series',
        help='perturbation series (default) or fit of the numerics',
    )
    asymptotic.add_argument('--json', action='store_true', help='print JSON')
    asymptotic.set_defaults(run=cmd_asymptotic)

    reproduce = commands.add_parser(
        'reproduce',
        help="the paper's theoretical results",
        description='Figures of X against eps, phi and eta with '
        'their asymptotic approximations, 3-link and 5-link maps '
        'with optima, the turning curvature, and summary.json.',
    )
    reproduce.add_argument('--out', type=Path, required=True, help='output directory')
    reproduce.add_argument('--json', action='store_true', help='print the summary JSON')
    reproduce.add_argument('--grid-3link', type=int, default=100, help='3-link map size')
    reproduce.add_argument('--grid-5link', type=int, default=60, help='5-link map size')
    reproduce.add_argument('--workers', type=int, default=DEFAULT_WORKERS, help='processes')
    reproduce.add_argument('--quiet', action='store_true', help='no progress messages')
    reproduce.set_defaults(run=cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    """Run the command line (output to `out`, default stdout); errors in the input are
    reported without a traceback."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args, out or sys.stdout)
    except (GeometryError, GaitError, OptimizationError, AsymptoticError, ConfigError) as error:
        parser.exit(2, f'error: {error}\n')
    return 0
