"""The paper's phase sweep as one command, on simulated or real hardware.

At the session's amplitude, the phase goes from --from to --to in --step degrees; each
point runs --cycles cycles at full amplitude between the session's ramps, as its own
session and recording (PHASE_DIR/session.mcap under --out), with --rest seconds between
points. Each point's usable cycles (steady full-amplitude gait, valid mocap: the run
report's definition) give X per cycle (the 3-link) or the distance d = sqrt(dx^2 + dy^2)
(the 5-link travelling wave), mean and standard deviation. sweep.csv is rewritten after
every point, so an interrupted sweep keeps what it measured and --resume continues it.
At the end: delta fitted over every usable cycle of the sweep, the model curves at
delta = 1 and at the fitted delta, and the phase of maximal X (or d) with its
uncertainty, in sweep.json and sweep.png.

--return-to-centre (3-link) brings the swimmer back to the pool's centre, along the pool's
long axis the way it faces, between points: a steered session of its own (RETURN_DIR_NNN
under --out, the steering node's `return` goal with RETURN_GAIT), so a long real sweep
never needs a person to fish the robot out. A return that does not arrive within
--return-cycles (default RETURN_CYCLES) is said in one line and in sweep.json, and the
point runs where the swimmer is (the steering keeps it off the walls). In simulation every
session starts where the last one left the swimmer (its pool truth), as one pool would.

--over frequency sweeps the gait frequency [Hz] instead, at the session's amplitude and
phase (the paper's future work: the perfect fluid says X does not depend on it): the
perfect-fluid model is a flat line, and the model with the links' drag (delta and the scales
of its quadratic and linear parts fitted over the sweep, swimmer_model doc/dynamics.md) is
drawn against the measurement; sweep.json says which model explains the data. --fit drag
adds that fit to a phase sweep.

The paper's sweeps are one command each:
    python -m swimmer_bringup.experiments.sweep --preset paper-3link   # 0..180 deg, 5 deg steps
    python -m swimmer_bringup.experiments.sweep --preset paper-5link   # -180..0 deg, 10 deg steps
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory
from matplotlib.figure import Figure
from tqdm import tqdm

from swimmer_bringup.experiments.session_options import (
    UNDECIDED,
    SessionOption,
    decided,
    in_force,
)
from swimmer_bringup.session.description import EXIT_CONFIG, SessionError, load
from swimmer_bringup.session.run_folder import run_folder_name
from swimmer_bringup.session.runner import SessionFailure, SessionRunner
from swimmer_driver.mocap.mapping import load_mocap
from swimmer_model.analysis import palette
from swimmer_model.analysis.cycles import Cycle, MeasuredRun, cycles
from swimmer_model.analysis.drag_fit import drag_model, drag_template, model_against_frequency
from swimmer_model.analysis.fit import Fit, cycle_noise, fit, perfect_fluid
from swimmer_model.analysis.run import ReportError, read_recording
from swimmer_model.analysis.run_analysis import json_ready, stats
from swimmer_model.config.schema import ConfigError, Problem
from swimmer_model.gaits.families import (
    ThreeLinkHarmonic,
    TravellingWave,
    three_link_parameters,
    travelling_wave_parameters,
)
from swimmer_model.physics.dynamics import harmonic_motion
from swimmer_model.physics.simulate import net_motion
from swimmer_model.supervisor_lines import GOAL_REACHED, statuses

MODEL_CURVE_POINTS = 181
# The return between points: a gait whose stride stays within the arrival radius (0.6 x the
# tolerance) in the lab water too (eps 0.78, phi pi/2 at 0.25 Hz: 3-4 cm per cycle there,
# 3 mm in the perfect fluid), at most RETURN_CYCLES cycles (8 min). Within 10 cm and 10 deg
# of the centre is all a sweep needs: each point measures from where it starts.
RETURN_GAIT = ('gait.amplitude=0.78', f'gait.phase={math.pi / 2}', 'gait.frequency=0.25')
RETURN_CYCLES = 120
RETURN_TOLERANCE = 0.10  # [m]
RETURN_HEADING_TOLERANCE = math.radians(10.0)  # [rad]
RETURN_DIR = 'return'
FREQUENCY_CURVE_POINTS = 25
DRAG_STEP = (
    0.01  # [s] the drag fit's integration step along the runs (stable up to the scale bounds)
)
SWEPT = {'phase': ('deg', 'gait.phase'), 'frequency': ('Hz', 'gait.frequency')}
"""What a sweep can vary: its unit and its session key."""
PEAK_DRAWS = 4000  # Monte Carlo draws for the uncertainty of the phase of the maximum
DONE = 'point.json'  # written into a point's directory once it is measured
CSV_FIELDS = (
    'cycles [count]',
    'mean [m]',
    'std [m]',
    'sem [m]',
    'excluded [count]',
)
PRESETS = {
    'paper-3link': {
        'session': 'session_sim_3link.yaml',
        'start': 0.0,
        'stop': 180.0,
        'step': 5.0,
        'cycles': 3,
    },
    'paper-5link': {
        'session': 'session_sim_5link.yaml',
        'start': -180.0,
        'stop': 0.0,
        'step': 10.0,
        'cycles': 3,
    },
}
DEFAULTS = {'start': 0.0, 'stop': 180.0, 'step': 5.0, 'cycles': 3, 'rest': 0.0}


@dataclass(frozen=True)
class SweepPlan:
    """What to sweep: the session, its overrides, the phases [deg] and cycles per point."""

    session: Path
    overrides: list[str] = field(default_factory=list)
    start_deg: float = DEFAULTS['start']
    stop_deg: float = DEFAULTS['stop']
    step_deg: float = DEFAULTS['step']
    cycles: int = DEFAULTS['cycles']
    rest: float = DEFAULTS['rest']  # [s] between points (the real pool needs the water to settle)
    over: str = 'phase'  # or 'frequency': then start, stop and step are in Hz
    fit_drag: bool = False  # also fit the model with drag (always for a frequency sweep)
    return_to_centre: bool = False  # steer back to the pool's centre between points
    return_cycles: int = RETURN_CYCLES  # the most a return may take [gait cycles]

    def phases_deg(self) -> np.ndarray:
        """The swept values: phases [deg], or frequencies [Hz] for a frequency sweep."""
        count = int(math.floor((self.stop_deg - self.start_deg) / self.step_deg + 1e-9)) + 1
        return self.start_deg + self.step_deg * np.arange(count)

    @property
    def unit(self) -> str:
        return SWEPT[self.over][0]

    def override(self, value: float) -> str:
        """The session override that sets the swept value."""
        key = SWEPT[self.over][1]
        return f'{key}={math.radians(value) if self.over == "phase" else value}'

    def column(self) -> str:
        return f'{self.over} [{self.unit}]'


@dataclass(frozen=True)
class Point:
    """One measured point (a phase or a frequency): its run, recording and usable cycles."""

    phase_deg: float  # the swept value, in the plan's unit
    directory: Path
    usable: list[Cycle]
    excluded: int
    noise: float  # [m] per-cycle noise rms of its mocap
    run: MeasuredRun


def measure(net: np.ndarray, wave: bool) -> np.ndarray:
    """X (dx) for the 3-link gait; the distance d for the travelling wave."""
    net = np.asarray(net, dtype=float).reshape(-1, 3)
    return np.hypot(net[:, 0], net[:, 1]) if wave else net[:, 0]


def point_directory(out: Path, phase_deg: float, over: str = 'phase') -> Path:
    return out / (f'phase_{phase_deg:+07.2f}' if over == 'phase' else f'{over}_{phase_deg:07.3f}')


def centre_pose(session: Path, overrides: list[str], beta: float) -> tuple[float, float, float]:
    """The pool's centre, heading along the pool's long axis the way the swimmer (base-link
    yaw beta [rad]) faces: turning round would cost more than the sweep needs."""
    description = load(session, overrides)
    pool = load_mocap(description.mocap, description.robot_config.swimmer.n_links).pool
    return (pool.length / 2, pool.width / 2, 0.0 if math.cos(beta) >= 0.0 else math.pi)


def last_pose(directory: Path) -> list[float]:
    """The simulated pool's last base-link pose (x, y, beta) of a session [m, m, rad]."""
    with (directory / 'truth.csv').open() as file:
        rows = list(csv.DictReader(file))
    if not rows:
        raise SessionFailure(f'{directory / "truth.csv"}: no pool truth to continue from')
    return [float(rows[-1][key]) for key in ('x', 'y', 'beta')]


def last_heading(run: MeasuredRun) -> float:
    """The last heading the mocap measured validly [rad] (0 when it measured none)."""
    valid = np.flatnonzero(run.valid)
    return float(run.pose[valid[-1], 2]) if valid.size else 0.0


def start_override(pose: list[float] | None) -> list[str]:
    """A simulated session's start where the swimmer is (none: the session's own)."""
    return [] if pose is None else [f'hardware.sim.start_pose=[{", ".join(map(str, pose))}]']


def run_return(plan: SweepPlan, directory: Path, pose: list[float] | None, beta: float) -> bool:
    """Steer the swimmer back to the pool's centre (a session of its own); whether the
    steering reached it within plan.return_cycles."""
    x, y, heading = centre_pose(plan.session, plan.overrides, beta)
    goal = (
        f'{{mode: return, pose: [{x}, {y}, {heading}], tolerance: {RETURN_TOLERANCE}, '
        f'heading_tolerance: {RETURN_HEADING_TOLERANCE}}}'
    )
    session = load(
        plan.session,
        [
            *plan.overrides,
            *RETURN_GAIT,
            f'gait.cycles={plan.return_cycles}',
            'steering.enabled=true',
            f'steering.goal={goal}',
            *start_override(pose),
        ],
    )
    if SessionRunner(session, directory, duration=None, echo=False).run() != 0:
        raise SessionFailure(f'the return to the centre failed; logs in {directory / "logs"}')
    lines = (directory / 'logs' / 'steering.log').read_text().splitlines()
    return any(v.startswith('return') for v in statuses('steering', lines, GOAL_REACHED))


def run_point(
    plan: SweepPlan,
    phase_deg: float,
    directory: Path,
    resume: bool,
    pose: list[float] | None = None,
):
    """Run (or, resuming, reuse) the session at one phase (a simulated one from pose);
    return its recording."""
    done = directory / DONE
    if not (resume and done.is_file()):
        if directory.exists() and any(directory.iterdir()):
            # never mix two runs in one directory: the old one moves aside
            directory.rename(directory.with_name(f'{directory.name}.{time.strftime("%H%M%S")}'))
        session = load(
            plan.session,
            [
                *plan.overrides,
                plan.override(phase_deg),
                f'gait.cycles={plan.cycles}',
                *start_override(pose),
            ],
        )
        if SessionRunner(session, directory, duration=None, echo=False).run() != 0:
            raise SessionFailure(
                f'the session at {plan.over} {phase_deg} {plan.unit} failed; logs in '
                f'{directory / "logs"}'
            )
    rec = read_recording(directory / 'session.mcap')
    done.write_text(json.dumps({plan.over: phase_deg}))
    return rec


def write_rows(rows: list[dict], path: Path) -> None:
    """The CSV, replaced whole (a reader never sees half of it); the swept column first."""
    partial = path.with_suffix('.csv.partial')
    with open(partial, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=[*list(rows[0])[:1], *CSV_FIELDS])
        writer.writeheader()
        writer.writerows(rows)
    os.replace(partial, path)


def peak(phases: np.ndarray, means: np.ndarray, sems: np.ndarray, seed: int = 0) -> dict:
    """Phase of the maximum: the vertex of the parabola through the best point and its
    neighbours, and its standard deviation over draws of the means within their errors."""
    finite = np.isfinite(means)
    i = int(np.nanargmax(np.where(finite, means, -np.inf)))
    result = {'phase_deg': float(phases[i]), 'stderr_deg': math.nan, 'method': 'best point'}
    if i == 0 or i == phases.size - 1 or not np.all(finite[i - 1 : i + 2]):
        result['method'] = 'best point (at the edge of the sweep or beside a missing point)'
        return result
    x, y = phases[i - 1 : i + 2], means[i - 1 : i + 2]
    e = np.nan_to_num(sems[i - 1 : i + 2], nan=0.0)
    rng = np.random.default_rng(seed)
    draws = y + rng.standard_normal((PEAK_DRAWS, 3)) * e

    def vertex(values: np.ndarray) -> np.ndarray:
        a, b, _ = np.polyfit(x, values.T, 2)
        return np.where(a < 0, -b / (2 * a), np.nan)

    best = float(vertex(y[None, :])[0])
    spread = vertex(draws)
    spread = spread[np.isfinite(spread)]
    return {
        'phase_deg': best,
        'stderr_deg': float(spread.std()) if spread.size > 1 else math.nan,
        'method': 'parabola through the best point and its neighbours',
    }


def run_sweep(plan: SweepPlan, out: Path, resume: bool = False, progress: bool = True) -> dict:
    """Run every point, then analyse and write sweep.csv, sweep.json and sweep.png."""
    out.mkdir(parents=True, exist_ok=True)
    base = load(plan.session, plan.overrides)
    wave = base.gait['family'] == 'travelling_wave'
    if plan.return_to_centre and base.gait['family'] != 'harmonic_3link':
        raise ValueError(
            f"--return-to-centre steers the 3-link's harmonic gait, not {base.gait['family']}"
        )
    phases = plan.phases_deg()
    points: list[Point] = []
    rows: list[dict] = []
    swimmer = None
    bar = tqdm(phases, desc='sweep', unit='point', disable=not progress, file=sys.stderr)
    pose = None  # where a simulated swimmer is, when the sessions continue one pool
    returns: list[dict] = []  # each return to the centre: before which point, reached
    for k, phase_deg in enumerate(bar):
        bar.set_postfix_str(f'{plan.over} {phase_deg:.4g} {plan.unit}')
        directory = point_directory(out, phase_deg, plan.over)
        reused = resume and (directory / DONE).is_file()
        if k and plan.rest > 0 and not reused:
            time.sleep(plan.rest)
        if k and plan.return_to_centre and not reused:
            leg = out / f'{RETURN_DIR}_{k:03d}'
            reached = run_return(plan, leg, pose, last_heading(points[-1].run))
            before = f'before_{plan.over}_{plan.unit.lower()}'
            returns.append({before: float(phase_deg), 'reached': reached})
            if not reached:
                bar.write(
                    f'sweep: the return before {plan.over} {phase_deg:.4g} {plan.unit} did not '
                    f'reach the centre in {plan.return_cycles} gait cycle(s) ({leg / "logs"}); '
                    'the point runs where the swimmer is',
                    file=sys.stderr,
                )
            pose = last_pose(leg) if base.simulated else None
        rec = run_point(plan, float(phase_deg), directory, resume, pose)
        if plan.return_to_centre and base.simulated:
            pose = last_pose(directory)
        swimmer = swimmer or rec.swimmer
        found = cycles(rec.states, rec.boundaries)
        usable = [c for c in found if c.usable]
        point = Point(
            float(phase_deg),
            directory,
            usable,
            len(found) - len(usable),
            cycle_noise(rec.states),
            rec.states,
        )
        points.append(point)
        values = measure(np.array([c.measured for c in usable]), wave)
        point_stats = stats(values) if values.size else {'mean': math.nan, 'std': math.nan}
        rows.append(
            {
                plan.column(): float(phase_deg),
                'cycles [count]': int(values.size),
                'mean [m]': point_stats['mean'],
                'std [m]': point_stats['std'],
                'sem [m]': point_stats.get('sem', math.nan),
                'excluded [count]': point.excluded,
            }
        )
        write_rows(rows, out / 'sweep.csv')
        bar.write(
            f'sweep: {plan.over} {phase_deg:.4g} {plan.unit}: {values.size} usable cycles, '
            f'{rows[-1]["mean [m]"] * 1e3:.4g} mm' + (' (resumed)' if reused else '')
        )
    bar.close()
    usable = [c for p in points for c in p.usable]
    if not usable:
        raise ReportError('no usable cycle in the whole sweep')
    noise = float(np.nanmean([p.noise for p in points]))
    measured = np.array([c.measured for c in usable])
    result = fit(perfect_fluid(swimmer, [c.path for c in usable]), measured, noise)
    delta = result['delta']
    drag = None
    if plan.fit_drag or plan.over == 'frequency':
        runs = [(p.run, p.usable) for p in points]
        drag = fit(drag_model(swimmer, runs, step=DRAG_STEP), measured, noise)
    amplitude, n_joints = float(base.gait['amplitude']), swimmer.n_joints
    offset = float(base.gait.get('offset', 0.0))

    def harmonic(phase_rad):
        if wave:
            return travelling_wave_parameters(n_joints, amplitude, phase_rad)
        return three_link_parameters(amplitude, phase_rad, offset)

    if plan.over == 'phase':
        curve_x = np.linspace(phases.min(), phases.max(), MODEL_CURVE_POINTS)

        def model_curve(d: float) -> np.ndarray:
            model = swimmer.with_delta(d)
            gaits = [
                TravellingWave(n_joints, amplitude, math.radians(p))
                if wave
                else ThreeLinkHarmonic(amplitude, math.radians(p), offset)
                for p in curve_x
            ]
            nets = [net_motion(model, g) for g in gaits]
            return measure(np.array([[m.X, m.Y, m.dbeta] for m in nets]), wave)

        full, fitted = model_curve(1.0), model_curve(delta.value)
        drag_curve = None
        if drag is not None:
            immersed, template = drag_template(swimmer)
            values = {e.name: e.value for e in drag.estimates}
            nets = harmonic_motion(
                immersed.with_delta(values['delta']),
                template.scaled(values['linear'], values['quadratic']),
                *harmonic(np.radians(curve_x)),
                float(base.gait['frequency']),
            )
            drag_curve = measure(nets[:, -1], wave)
    else:
        curve_x = np.linspace(phases.min(), phases.max(), FREQUENCY_CURVE_POINTS)
        immersed, template = drag_template(swimmer)
        phase = float(base.gait['phase'])
        curves = model_against_frequency(
            immersed,
            *harmonic(phase),
            curve_x,
            delta.value,
            {e.name: e.value for e in drag.estimates},
            template,
        )
        one = model_against_frequency(
            immersed, *harmonic(phase), curve_x[:1], 1.0, {}, template.scaled(0.0, 0.0)
        )
        full = np.full(curve_x.size, measure(one.perfect, wave)[0])
        fitted, drag_curve = measure(curves.perfect, wave), measure(curves.drag, wave)
    means = np.array([r['mean [m]'] for r in rows])
    sems = np.array([r['sem [m]'] for r in rows])
    measured_peak = peak(phases, means, sems)
    summary = {
        'measure': 'd' if wave else 'X',
        'over': plan.over,
        'unit': plan.unit,
        'session': str(plan.session),
        'amplitude_rad': amplitude,
        'length_m': swimmer.length,
        'cycles_used': len(usable),
        'fitted_delta': {
            'value': delta.value,
            'stderr': delta.stderr,
            'at_bound': delta.at_bound,
            'bounds': list(delta.bounds),
        },
        'residual_rms_m': result.residual_rms,
        'noise_rms_m': result.noise_rms,
        'warnings': list(result.warnings),
        'models': {'perfect_fluid': verdict(result)}
        | ({} if drag is None else {'drag': verdict(drag)}),
        'returns_to_centre': returns,
        'points': [
            {
                f'{plan.over}_{plan.unit.lower()}': r[plan.column()],
                'cycles': r['cycles [count]'],
                'mean_m': r['mean [m]'],
                'std_m': r['std [m]'],
                'sem_m': r['sem [m]'],
                'excluded': r['excluded [count]'],
            }
            for r in rows
        ],
        f'{plan.over}_of_max_measured': measured_peak,
        f'{plan.over}_of_max_model_delta1_{plan.unit.lower()}': float(
            curve_x[int(np.argmax(full))]
        ),
        f'{plan.over}_of_max_model_fitted_{plan.unit.lower()}': float(
            curve_x[int(np.argmax(fitted))]
        ),
    }
    if drag_curve is not None:
        summary[f'{plan.over}_of_max_model_drag_{plan.unit.lower()}'] = float(
            curve_x[int(np.argmax(drag_curve))]
        )
    (out / 'sweep.json').write_text(json.dumps(json_ready(summary), indent=2, allow_nan=False))
    plot(out / 'sweep.png', phases, rows, curve_x, full, fitted, drag_curve, summary, plan)
    return summary


def verdict(result: Fit) -> dict:
    """A fit's values with errors, residual against noise, and whether it explains the data
    (no warning that it does not)."""
    return {
        'values': {e.name: {'value': e.value, 'stderr': e.stderr} for e in result.estimates},
        'residual_rms_m': result.residual_rms,
        'noise_rms_m': result.noise_rms,
        'explains_the_data': not any('does not explain' in w for w in result.warnings),
        'warnings': list(result.warnings),
    }


def plot(path, phases, rows, curve_x, full, fitted, drag_curve, summary, plan) -> None:
    fig = Figure(figsize=(8, 5), layout='constrained')
    ax = fig.subplots()
    ax.errorbar(
        phases,
        [r['mean [m]'] * 1e3 for r in rows],
        yerr=[r['std [m]'] * 1e3 for r in rows],
        capsize=3,
        label='experiment (mean, std over usable cycles)',
        **palette.points(palette.MEASURED),
    )
    ax.plot(curve_x, full * 1e3, label='model, delta = 1', **palette.line(palette.DELTA_ONE))
    d = summary['fitted_delta']
    ax.plot(
        curve_x,
        fitted * 1e3,
        label=f'model, fitted delta = {d["value"]:.3g} +- {d["stderr"]:.2g}',
        **palette.line(palette.FITTED),
    )
    if drag_curve is not None:
        values = summary['models']['drag']['values']
        text = ', '.join(f'{k} {v["value"]:.3g} +- {v["stderr"]:.2g}' for k, v in values.items())
        ax.plot(curve_x, drag_curve * 1e3, 'k-.', lw=1.2, label=f'model with drag: {text}')
    top = summary[f'{plan.over}_of_max_measured']
    ax.axvline(top['phase_deg'], color=palette.MEASURED['color'], lw=0.8)
    if math.isfinite(top['stderr_deg']):
        ax.axvspan(
            top['phase_deg'] - top['stderr_deg'],
            top['phase_deg'] + top['stderr_deg'],
            color=palette.MEASURED['color'],
            alpha=0.12,
            label=f'measured maximum {top["phase_deg"]:.3g} +- {top["stderr_deg"]:.2g} {plan.unit}',
        )
    ax.set_xlabel('phase phi [deg]' if plan.over == 'phase' else 'gait frequency [Hz]')
    ax.set_ylabel(f'{summary["measure"]} per cycle [mm]')
    ax.set_title(f'{plan.over} sweep at amplitude {summary["amplitude_rad"]:.3g} rad')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    for warning in summary['warnings']:
        fig.suptitle(f'WARNING: {warning}', fontsize=8, color=palette.FITTED['color'])
    fig.savefig(path, dpi=110)


def cycles_in_force(session: Path, args: argparse.Namespace, cycles: int) -> int:
    """The cycles per point: --cycles (or the preset's, or the default) unless a --set of
    gait.cycles decides them. Every --set is checked with the session first, whatever the
    sweep sets on top; ConfigError when --cycles and a --set disagree, when a --set sets
    the swept key (each point sets it) or gives under one cycle (a point would never end)."""
    load(session, args.set)
    option = SessionOption('--cycles', 'gait.cycles', cycles, args.cycles is not None)
    swept = SWEPT[args.over][1]
    value, item = decided(args.set, swept)
    if value is not UNDECIDED:
        problem = f'is what the sweep varies (--over {args.over})'
        raise ConfigError(
            [Problem(f'--set {item}', None, f'session.{swept}', problem, '--from, --to, --step')]
        )
    value = in_force(option, args.set)
    if value < 1:
        _, item = decided(args.set, option.key)
        raise ConfigError(
            [
                Problem(
                    f'--set {item}',
                    None,
                    'session.gait.cycles',
                    f'{value} cycles per point (0 would never end)',
                    'an integer >= 1',
                )
            ]
        )
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m swimmer_bringup.experiments.sweep',
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        'session',
        type=Path,
        nargs='?',
        help="session YAML (default: the preset's, from the installed swimmer_bringup config)",
    )
    parser.add_argument(
        '--preset',
        choices=sorted(PRESETS),
        help="one of the paper's sweeps: its session, phases and cycles (default none); "
        'explicit options override it',
    )
    parser.add_argument(
        '--from',
        dest='start',
        type=float,
        help=f'first phase [deg] (default {DEFAULTS["start"]:g})',
    )
    parser.add_argument(
        '--to', dest='stop', type=float, help=f'last phase [deg] (default {DEFAULTS["stop"]:g})'
    )
    parser.add_argument(
        '--step', type=float, help=f'phase step [deg] (default {DEFAULTS["step"]:g})'
    )
    parser.add_argument(
        '--cycles', type=int, help=f'full-amplitude cycles per point (default {DEFAULTS["cycles"]})'
    )
    parser.add_argument(
        '--rest', type=float, default=DEFAULTS['rest'], help='[s] between points (default 0)'
    )
    parser.add_argument(
        '--over',
        choices=sorted(SWEPT),
        default='phase',
        help='what to sweep (default phase [deg]; frequency: --from/--to/--step in Hz, at the '
        "session's phase)",
    )
    parser.add_argument(
        '--fit',
        choices=('delta', 'drag'),
        default='delta',
        help='delta: the perfect fluid only (default for a phase sweep); drag: also delta with '
        "the links' drag (always for a frequency sweep; slower)",
    )
    parser.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='KEY=VALUE',
        help='override a session key, e.g. gait.frequency=0.5 (repeatable; default none)',
    )
    parser.add_argument(
        '--out', type=Path, help='output directory (default runs/sweep-<date>-<time>)'
    )
    parser.add_argument(
        '--return-to-centre',
        action='store_true',
        help="steer the 3-link back to the pool's centre between points (default: off)",
    )
    parser.add_argument(
        '--return-cycles',
        type=int,
        help=f'the most gait cycles a return may take (default {RETURN_CYCLES}; needs '
        '--return-to-centre)',
    )
    parser.add_argument(
        '--resume',
        action='store_true',
        help='reuse the points already measured in --out (default: off; needs --out)',
    )
    parser.add_argument(
        '--no-progress',
        action='store_true',
        help='no progress bar (default: a bar with ETA on stderr)',
    )
    args = parser.parse_args(argv)
    preset = PRESETS.get(args.preset, {})
    values = {key: getattr(args, key) for key in ('start', 'stop', 'step', 'cycles')}
    values = {k: v if v is not None else preset.get(k, DEFAULTS[k]) for k, v in values.items()}
    session = args.session
    if session is None and preset:
        session = (
            Path(get_package_share_directory('swimmer_bringup')) / 'config' / preset['session']
        )
    if session is None:
        parser.error('give a session YAML or a --preset')
    if args.over == 'frequency' and (args.start is None or args.stop is None):
        parser.error('a frequency sweep needs --from and --to in Hz')
    if args.over == 'frequency' and args.step is None:
        values['step'] = values['stop'] - values['start'] or 1.0
    if args.over == 'frequency' and values['start'] <= 0:
        parser.error('gait frequencies must be > 0 Hz')
    if values['step'] <= 0 or values['cycles'] < 1 or values['stop'] < values['start']:
        parser.error('need --step > 0, --cycles >= 1 and --to >= --from')
    try:
        values['cycles'] = cycles_in_force(session, args, values['cycles'])
    except ConfigError as error:
        print(error, file=sys.stderr)
        return EXIT_CONFIG
    if args.return_cycles is not None and not args.return_to_centre:
        parser.error('--return-cycles needs --return-to-centre')
    if args.return_cycles is not None and args.return_cycles < 1:
        parser.error('need --return-cycles >= 1')
    if args.resume and args.out is None:
        parser.error('--resume needs the --out of the sweep to continue')
    out = args.out or Path('runs') / run_folder_name('sweep')
    plan = SweepPlan(
        session,
        args.set,
        values['start'],
        values['stop'],
        values['step'],
        values['cycles'],
        args.rest,
        args.over,
        args.fit == 'drag',
        args.return_to_centre,
        args.return_cycles or RETURN_CYCLES,
    )
    try:
        summary = run_sweep(plan, out.resolve(), resume=args.resume, progress=not args.no_progress)
    except SessionError as error:
        print(error, file=sys.stderr)
        return 2
    except (SessionFailure, ReportError, ValueError) as error:
        print(f'sweep: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'sweep: interrupted; continue with --resume --out {out}', file=sys.stderr)
        return 130
    print(json.dumps({k: v for k, v in json_ready(summary).items() if k != 'points'}, indent=2))
    print(f'sweep: written to {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
