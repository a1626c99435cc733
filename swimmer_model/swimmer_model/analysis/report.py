"""Run report from a session's recording: measured against predicted motion, and the fitted delta.

    python -m swimmer_model.analysis.report SESSION.mcap --out DIR [--robot ROBOT.yaml]

Writes into DIR: cycles.csv (every cycle, usable or not, with its quality; a unit in every
column name, times in seconds from the session start), summary.json (the run, the usable
cycles' statistics, the fit and its warnings; fields in the README), cycle.png, path.png,
report.png and index.html (self-contained: the images are embedded). Needs no ROS.

Only usable cycles (analysis.cycle_boundaries: steady full-amplitude gait; analysis.cycles:
mocap and prediction valid) enter the means and the fit; the others are listed with why.
"""

from __future__ import annotations

import argparse
import base64
import csv
import html
import io
import json
import math
import sys
import textwrap
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import yaml
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, Rectangle

from swimmer_model.analysis import palette
from swimmer_model.analysis.cycle_boundaries import CycleBoundaries
from swimmer_model.analysis.cycles import Cycle, MeasuredRun, cycles, predicted_poses
from swimmer_model.analysis.fit import Fit, cycle_noise, fit, perfect_fluid
from swimmer_model.config.pool import LAB_POOL, PoolGeometry
from swimmer_model.config.robot import load_robot, robot_from_text
from swimmer_model.config.schema import ConfigError
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses
from swimmer_model.recording.reader import Recording as RecordingFile
from swimmer_model.recording.reader import RecordingError, decoded_messages
from swimmer_model.recording.swimmer_cdr import fast_decoder
from swimmer_model.ros import names

OUTLINE_PERIOD = 2.0  # [s] between drawn outlines on the path plot, for short runs
MAX_OUTLINES = 40  # outlines on the path plot at most (a long run: further apart)
MAX_PLOT_POINTS = 20_000  # points of a long path drawn (every k-th sample)
STATE_TOPIC = names.STATE  # relative: found under the robot's namespace in the file
SETPOINT_TOPIC = names.JOINT_SETPOINTS
CYCLES_TOPIC = names.CYCLES
STEERING_TOPIC = names.STEERING  # the steering node's decisions, when it ran
FAMILY_NAMES = ('harmonic_3link', 'travelling_wave', 'harmonic')  # swimmer_msgs/Gait FAMILY_
SYMBOLS = (
    (
        'dx, dy',
        'net displacement of the base link over one cycle, in its body frame at the '
        'cycle start (x forward along the base link) [m]',
    ),
    ('dyaw', 'net rotation of the base link over one cycle [rad]'),
    ('d', 'distance per cycle, sqrt(dx^2 + dy^2) [m]'),
    ('L', 'swimmer length, tip to tip when straight [m]'),
    ('delta', "added-mass factor: the links carry delta times the perfect fluid's added mass"),
    ('mean +- std (n)', 'mean and sample standard deviation over n usable cycles'),
    ('stderr', 'standard error of a fitted value (Jacobian and residual variance)'),
    ('residual rms', 'rms over usable cycles of model minus measured dx and dy at the fit [m]'),
    ('noise rms', 'rms of a per-cycle dx or dy expected from the mocap noise alone [m]'),
    ('lag', 'time by which a measured joint angle follows its command (fundamental) [s]'),
    ('amplitude ratio', 'measured over commanded joint amplitude (fundamental)'),
    ('usable cycle', 'full amplitude, steady gait and frequency around it, mocap gaps <= 0.25 s'),
)


class ReportError(RuntimeError):
    """The recording cannot be analysed; the message says why."""


@dataclass(frozen=True)
class Commands:
    """The gait generator's setpoints: times [s] and joint angles [rad]."""

    t: np.ndarray
    position: np.ndarray


@dataclass(frozen=True)
class Recording:
    """What the report needs from one recording."""

    run: MeasuredRun
    boundaries: CycleBoundaries
    swimmer: Swimmer
    commands: Commands
    node_cycles: list[dict]  # the model node's own CycleSummary messages, if recorded
    metadata: dict[str, dict[str, str]]
    path: Path
    joint_names: list[str] = field(default_factory=list)
    steering: list[dict] = field(default_factory=list)  # one per cycle boundary, if steered

    @property
    def origin(self) -> float:
        """The session start [s]: the first state or setpoint stamp."""
        first = [self.run.t[0]] + ([self.commands.t[0]] if self.commands.t.size else [])
        return float(min(first))


def stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def robot_namespace(topics: set[str], metadata: dict[str, dict[str, str]]) -> str:
    """The namespace of the recorded robot: the run's, else the one namespace whose state
    topic is in the file ('/' for a robot recorded without one)."""
    namespace = metadata.get('run', {}).get('namespace')
    if namespace:
        return namespace
    found = sorted(t[: -len(STATE_TOPIC)] or '/' for t in topics if t.endswith('/' + STATE_TOPIC))
    if len(found) > 1:
        raise ReportError(f'several robots recorded ({", ".join(found)}); no run metadata')
    return found[0] if found else '/'


def session_setpoints(setpoints: list[dict], run_id: str) -> list[dict]:
    """The setpoints of the recorded session only: its gait ids ('<run_id>/...') and its idle
    (neutral, no gait id) ones; an outsider's, which its driver refused, are left out."""
    if not run_id:
        return setpoints
    return [
        s
        for s in setpoints
        if s['gait_id'].startswith(f'{run_id}/') or (not s['gait_id'] and not any(s['position']))
    ]


def read_recording(path: Path, robot: Path | None = None) -> Recording:
    """States, setpoints and cycle summaries of a recording (single file, split or recovered),
    decoded from the file's own schemas."""
    columns = {STATE_TOPIC: [], SETPOINT_TOPIC: [], CYCLES_TOPIC: [], STEERING_TOPIC: []}
    try:
        recording = RecordingFile(path)
        metadata = recording.metadata
        swimmer = _swimmer(metadata, robot, path)
        n = swimmer.n_joints
        namespace = robot_namespace(set(recording.topics), metadata)
        full = {names.resolve(topic, namespace): topic for topic in columns}
        topics = set(recording.topics) & set(full)
        # Any order: states and setpoints are sorted by their stamps below.
        messages = decoded_messages(recording, topics, fast=fast_decoder, in_order=False)
        for _, channel, _, msg in messages:
            topic = full[channel.topic]
            columns[topic].append(_row(topic, msg, n))
    except RecordingError as error:
        raise ReportError(f'cannot read the recording: {error}') from None
    states = [s for s in columns[STATE_TOPIC] if s is not None]
    if not states:
        raise ReportError(f'{path}: no {STATE_TOPIC} messages with {n} joint angles')
    states.sort(key=lambda s: s[0])
    t = np.array([s[0] for s in states])
    # The model integrates between samples: a repeated stamp carries no new interval.
    keep = np.flatnonzero(np.r_[True, np.diff(t) > 0])
    states = [states[i] for i in keep]
    run = MeasuredRun(
        t=t[keep],
        pose=np.array([s[1] for s in states]),
        theta=np.array([s[2] for s in states]),
        theta_dot=np.array([s[3] for s in states]),
        valid=np.array([s[4] for s in states], dtype=bool),
    )
    run_id = metadata.get('run', {}).get('run_id', '')
    setpoints = sorted(session_setpoints(columns[SETPOINT_TOPIC], run_id), key=lambda s: s['t'])
    boundaries = CycleBoundaries()
    for s in setpoints:
        frequency = s['gait']['frequency_hz'] if s['gait'] else None
        boundaries.add(
            s['t'], s['phase'], s['cycle'], s['gait_id'], s['state'], s['gait'], frequency
        )
    commands = [s for s in setpoints if len(s['position']) == n]
    return Recording(
        run,
        boundaries,
        swimmer,
        Commands(
            np.array([s['t'] for s in commands]),
            np.array([s['position'] for s in commands]).reshape(-1, n),
        ),
        columns[CYCLES_TOPIC],
        metadata,
        Path(path),
        states[0][5],
        sorted(columns[STEERING_TOPIC], key=lambda d: d['t']),
    )


def _row(topic: str, msg, n: int):
    """The fields the report uses of one decoded message."""
    if topic == STATE_TOPIC:
        if len(msg.joint_angles) != n or len(msg.joint_rates) != n:
            return None
        pose = msg.body_pose
        finite = all(map(math.isfinite, (pose.x, pose.y, pose.theta, *msg.joint_angles)))
        return (
            stamp(msg.header),
            (pose.x, pose.y, pose.theta),
            tuple(msg.joint_angles),
            tuple(msg.joint_rates),
            bool(msg.valid) and finite and all(map(math.isfinite, msg.joint_rates)),
            list(msg.joint_names),
        )
    if topic == STEERING_TOPIC:
        return {
            't': stamp(msg.header),
            'cycle': msg.cycle,
            'mode': msg.mode,
            'goal': msg.goal,
            'target': tuple(msg.target),
            'pose': (msg.pose.x, msg.pose.y, msg.pose.theta),
            'held': bool(msg.held),
            'offset': msg.offset,
            'stop': bool(msg.stop),
        }
    if topic == SETPOINT_TOPIC:
        gait = getattr(msg, 'gait', None)  # recordings from before the field have none
        return {
            't': stamp(msg.header),
            'phase': msg.phase,
            'cycle': msg.cycle,
            'gait_id': msg.gait_id,
            'state': msg.state,
            'gait': _gait_dict(gait) if gait is not None and msg.gait_id else None,
            'position': tuple(msg.position),
        }
    return {
        'cycle': msg.cycle,
        'gait_id': msg.gait_id,
        'delta': msg.delta,
        'measured': (msg.measured_dx, msg.measured_dy, msg.measured_dyaw),
        'predicted': (msg.predicted_dx, msg.predicted_dy, msg.predicted_dyaw),
        'usable': getattr(msg, 'usable', None),
        'excluded': getattr(msg, 'excluded', None),
    }


def _gait_dict(gait) -> dict:
    family = FAMILY_NAMES[gait.family] if gait.family < len(FAMILY_NAMES) else str(gait.family)
    out = {
        'family': family,
        'amplitude_rad': gait.amplitude,
        'phase_rad': gait.phase,
        'offset_rad': gait.offset,
        'frequency_hz': gait.frequency,
        'ramp_cycles': gait.ramp_cycles,
        'cycles': gait.cycles,
    }
    if family == 'harmonic':
        out |= {
            'amplitudes_rad': list(gait.amplitudes),
            'phases_rad': list(gait.phases),
            'offsets_rad': list(gait.offsets),
        }
    return out


def _swimmer(metadata: dict[str, dict[str, str]], robot: Path | None, path: Path) -> Swimmer:
    """The robot geometry: from --robot, else from the recording's 'robot' metadata."""
    try:
        if robot is not None:
            return load_robot(robot).swimmer
        text = metadata.get('robot', {}).get('yaml')
        if text is not None:
            return robot_from_text(text, f"{path}: metadata 'robot'").swimmer
    except ConfigError as error:
        raise ReportError(f'robot configuration: {error}') from None
    raise ReportError(f'{path}: no robot configuration in the metadata; pass --robot')


def pool_of(rec: Recording) -> PoolGeometry:
    """The pool the run's mocap frame describes (the recorded mocap configuration's
    mocap.pool), else the paper's pool."""
    document = _yaml(rec.metadata, 'mocap')
    section = document.get('mocap') if isinstance(document, dict) else None
    pool = section.get('pool') if isinstance(section, dict) else None
    try:
        return PoolGeometry.model_validate(pool) if isinstance(pool, dict) else LAB_POOL
    except ValueError:
        return LAB_POOL


def _yaml(metadata: dict[str, dict[str, str]], name: str):
    text = metadata.get(name, {}).get('yaml')
    return yaml.safe_load(text) if text else None


# ---- analysis ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Analysis:
    """Everything the report shows."""

    cycles: list[Cycle]
    fit: Fit | None
    delta1: dict[int, np.ndarray]  # cycle position -> predicted net at delta = 1
    fitted: dict[int, np.ndarray]  # ... at the fitted delta
    summary: dict


def analyse(rec: Recording) -> Analysis:
    """Cut the cycles, fit delta on the usable ones, and the numbers of summary.json."""
    found = cycles(rec.run, rec.boundaries)
    usable = [c for c in found if c.usable]
    if not usable:
        reasons = sorted({c.quality.excluded for c in found})
        raise ReportError(
            f'no usable gait cycle among {len(found)} ({", ".join(reasons) or "no cycle"})'
        )
    predictable = [c for c in found if c.path is not None]
    paths = [c.path for c in predictable]
    measured = np.array([c.measured for c in usable])
    result = fit(
        perfect_fluid(rec.swimmer, [c.path for c in usable]), measured, cycle_noise(rec.run)
    )
    delta = result['delta'].value

    def nets(d: float) -> dict[int, np.ndarray]:
        poses = predicted_poses(rec.swimmer.with_delta(d), paths)
        return {c.position: p[-1] for c, (_, p) in zip(predictable, poses, strict=True)}

    delta1, fitted = nets(1.0), nets(delta)
    summary = _summary(rec, found, usable, result, delta1, fitted)
    return Analysis(found, result, delta1, fitted, summary)


def stats(values: np.ndarray) -> dict:
    """mean, sample std, standard error of the mean and n."""
    values = np.asarray(values, dtype=float)
    n = int(values.size)
    std = float(values.std(ddof=1)) if n > 1 else math.nan
    return {
        'mean': float(values.mean()),
        'std': std,
        'sem': std / math.sqrt(n) if n > 1 else math.nan,
        'n': n,
    }


def _summary(rec, found, usable, result: Fit, delta1, fitted) -> dict:
    m = np.array([c.measured for c in usable])
    p1 = np.array([delta1[c.position] for c in usable])
    pf = np.array([fitted[c.position] for c in usable])
    estimate = result['delta']
    run = rec.run
    node = [c for c in rec.node_cycles if c['delta'] > 0]
    return {
        'run': run_info(rec, usable),
        'length_m': rec.swimmer.length,
        'duration_s': float(run.t[-1] - run.t[0]),
        'samples': {
            'received': int(run.t.size),
            'invalid': int((~run.valid).sum()),
            'period_s': run.period(),
        },
        'cycles_total': len(found),
        'cycles_used': len(usable),
        'cycles_excluded': [
            {'cycle': c.index, 'gait_id': c.gait_id, 'reason': c.quality.excluded}
            for c in found
            if not c.usable
        ],
        'dx_per_cycle_m': stats(m[:, 0]),
        'dy_per_cycle_m': stats(m[:, 1]),
        'd_per_cycle_m': stats(np.hypot(m[:, 0], m[:, 1])),
        'dyaw_per_cycle_rad': stats(m[:, 2]),
        'model_delta1': {
            'dx_per_cycle_m': stats(p1[:, 0]),
            'd_per_cycle_m': stats(np.hypot(p1[:, 0], p1[:, 1])),
        },
        'model_fitted': {
            'dx_per_cycle_m': stats(pf[:, 0]),
            'd_per_cycle_m': stats(np.hypot(pf[:, 0], pf[:, 1])),
        },
        'fitted_delta': {
            'value': estimate.value,
            'stderr': estimate.stderr,
            'at_bound': estimate.at_bound,
            'bounds': list(estimate.bounds),
        },
        'residual_rms_m': result.residual_rms,
        'noise_rms_m': result.noise_rms,
        'warnings': list(result.warnings),
        'joints': joint_tracking(rec, usable),
        'model_node': {
            'delta': node[0]['delta'] if node else None,
            'cycles': len(node),
            'usable': sum(1 for c in node if c['usable']),
            'max_dx_difference_m': _node_difference(node, usable),
        },
    }


def _node_difference(node: list[dict], usable: list[Cycle]) -> float | None:
    """Largest |node measured dx - report measured dx| over the usable cycles both have."""
    mine = {(c.index, c.gait_id): c.measured[0] for c in usable}
    diffs = [
        abs(c['measured'][0] - mine[k]) for c in node if (k := (c['cycle'], c['gait_id'])) in mine
    ]
    return float(max(diffs)) if diffs else None


def run_info(rec: Recording, usable: list[Cycle]) -> dict:
    """Which run this is: session, robot, gait, date, recording, deltas."""
    session = (_yaml(rec.metadata, 'session') or {}).get('session', {})
    robot = (_yaml(rec.metadata, 'robot') or {}).get('robot', {})
    info = rec.boundaries.cycles[usable[len(usable) // 2].position]
    gait = info.gait
    if gait is None:  # a recording without the gait in its setpoints: the session's
        g = session.get('gait', {})
        gait = {
            'family': g.get('family'),
            'amplitude_rad': g.get('amplitude'),
            'phase_rad': g.get('phase'),
            'offset_rad': g.get('offset'),
            'frequency_hz': g.get('frequency'),
            'ramp_cycles': g.get('ramp_cycles'),
            'cycles': g.get('cycles'),
        }
    gait = dict(gait)
    if info.frequencies:
        gait['frequency_hz'] = info.frequencies[0]  # as run (a live change applies)
    node_delta = next((c['delta'] for c in rec.node_cycles if c['delta'] > 0), None)
    return {
        'session': session.get('name'),
        'robot': robot.get('name') or rec.swimmer.name,
        'gait': gait,
        'date_utc': datetime.fromtimestamp(rec.origin, UTC).strftime('%Y-%m-%d %H:%M:%S'),
        'run_id': rec.path.resolve().parent.name,
        'recording': str(rec.path),
        'model_node_delta': node_delta,
        'pool_delta': session.get('hardware', {}).get('sim', {}).get('pool_delta')
        if session.get('hardware', {}).get('kind') == 'sim'
        else None,
    }


def joint_tracking(rec: Recording, usable: list[Cycle]) -> list[dict]:
    """Per joint over the usable cycles: measured against commanded fundamental (amplitude
    ratio, lag [s]) from least-squares sinusoids at the gait frequency."""
    frequency = rec.boundaries.cycles[usable[0].position].frequencies
    if not frequency or rec.commands.t.size == 0:
        return []
    omega = 2 * math.pi * frequency[0]
    lo, hi = usable[0].start, usable[-1].end
    run, cmd = rec.run, rec.commands
    measured = (run.t >= lo) & (run.t < hi) & run.valid
    commanded = (cmd.t >= lo) & (cmd.t < hi)
    out = []
    for j in range(rec.swimmer.n_joints):
        a_m = _fundamental(run.t[measured], run.theta[measured, j], omega)
        a_c = _fundamental(cmd.t[commanded], cmd.position[commanded, j], omega)
        if a_m is None or a_c is None or abs(a_c) == 0:
            continue
        lag = -se2.wrap(np.angle(a_m) - np.angle(a_c)) / omega
        name = rec.joint_names[j] if j < len(rec.joint_names) else f'joint_{j + 1}'
        out.append(
            {
                'joint': name,
                'commanded_amplitude_rad': float(abs(a_c)),
                'measured_amplitude_rad': float(abs(a_m)),
                'amplitude_ratio': float(abs(a_m) / abs(a_c)),
                'lag_s': float(lag),
            }
        )
    return out


def _fundamental(t: np.ndarray, y: np.ndarray, omega: float) -> complex | None:
    """Complex amplitude c of y ~ offset + Re(c e^{i omega t}) by least squares."""
    if t.size < 4:
        return None
    basis = np.column_stack([np.ones_like(t), np.cos(omega * t), -np.sin(omega * t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(coef[1], coef[2])


# ---- numbers as text ---------------------------------------------------------------------
def uncertain(value: float, error: float, scale: float = 1.0, unit: str = '') -> str:
    """value +- error with the error at two significant figures and the value to match."""
    unit = f' {unit}' if unit else ''
    if not math.isfinite(value):
        return f'n/a{unit}'
    v, e = value * scale, abs(error * scale) if math.isfinite(error) else math.nan
    if not math.isfinite(e):
        return f'{v:.4g}{unit} (no error estimate)'
    if e == 0 or e < 1e-9 * abs(v):
        return f'{v:.6g}{unit} (+- {e:.1g})'
    decimals = 1 - math.floor(math.log10(e))
    if decimals > 12 or decimals < -6:
        return f'{v:.4g} +- {e:.2g}{unit}'
    decimals = max(decimals, 0)
    return f'{v:.{decimals}f} +- {e:.{decimals}f}{unit}'


def measure_text(s: dict, scale: float = 1e3, unit: str = 'mm') -> str:
    return f'{uncertain(s["mean"], s["std"], scale, unit)} (n = {s["n"]})'


def header_text(s: dict) -> str:
    r = s['run']
    g = r['gait']
    parts = [f'{g.get("family")}']
    for key, label in (
        ('amplitude_rad', 'amplitude'),
        ('phase_rad', 'phase'),
        ('offset_rad', 'offset'),
    ):
        if g.get(key) is not None:
            parts.append(f'{label} {g[key]:.4g} rad')
    if g.get('frequency_hz') is not None:
        parts.append(f'{g["frequency_hz"]:.4g} Hz')
    deltas = [f'model node delta {r["model_node_delta"]:.4g}'] if r['model_node_delta'] else []
    if r['pool_delta'] is not None:
        deltas.append(f'simulated pool delta {r["pool_delta"]:.4g}')
    return (
        f'Run {r["run_id"]} ({r["date_utc"]} UTC): session {r["session"]}, robot {r["robot"]}\n'
        f'gait {", ".join(parts)}\n'
        + (', '.join(deltas) + '\n' if deltas else '')
        + f'recording {r["recording"]}'
    )


def summary_text(s: dict) -> str:
    """The headline numbers, each with its uncertainty."""
    f = s['fitted_delta']
    excluded = ', '.join(f'{c["cycle"]} ({c["reason"]})' for c in s['cycles_excluded'])
    lines = [
        f'{s["cycles_used"]} of {s["cycles_total"]} cycles usable; excluded: {excluded or "none"}',
        f'{s["duration_s"]:.1f} s, {s["samples"]["received"]} mocap states '
        f'({s["samples"]["invalid"]} invalid)',
        f'measured dx per cycle:  {measure_text(s["dx_per_cycle_m"])} '
        f'= {s["dx_per_cycle_m"]["mean"] / s["length_m"]:.4g} L',
        f'measured d per cycle:   {measure_text(s["d_per_cycle_m"])}',
        f'measured dyaw per cycle: {measure_text(s["dyaw_per_cycle_rad"], 180 / math.pi, "deg")}',
        f'model, delta = 1:       dx {measure_text(s["model_delta1"]["dx_per_cycle_m"])}',
        f'model, fitted delta:    dx {measure_text(s["model_fitted"]["dx_per_cycle_m"])}',
        f'fitted delta = {uncertain(f["value"], f["stderr"])} (stderr)'
        + (' AT ITS BOUND' if f['at_bound'] else ''),
        f'residual rms {s["residual_rms_m"] * 1e3:.2g} mm, noise rms '
        f'{s["noise_rms_m"] * 1e3:.2g} mm',
    ]
    for j in s['joints']:
        lines.append(
            f'{j["joint"]}: amplitude ratio {j["amplitude_ratio"]:.3f}, '
            f'lag {j["lag_s"] * 1e3:.0f} ms'
        )
    lines += [f'WARNING: {w}' for w in s['warnings']]
    return '\n'.join(lines)


def symbols_text() -> str:
    return '\n'.join(f'{name}: {meaning}' for name, meaning in SYMBOLS)


# ---- plots -------------------------------------------------------------------------------
def _representative(analysis: Analysis) -> Cycle:
    """A usable cycle from the middle of the run."""
    usable = [c for c in analysis.cycles if c.usable]
    return usable[len(usable) // 2]


def plot_cycle(axes, rec: Recording, cycle: Cycle, delta: float) -> None:
    """x, y, yaw over one cycle in its starting body frame: measured, delta = 1, fitted."""
    run = rec.run
    inside = (run.t >= cycle.start) & (run.t <= cycle.end) & run.valid
    measured = se2.compose(se2.inverse(cycle.start_pose), run.pose[inside])
    measured[:, 2] = np.unwrap(measured[:, 2])
    curves = [('measured', run.t[inside], measured, palette.MEASURED, 2.0)]
    for label, d, style in (
        ('model, delta = 1', 1.0, palette.DELTA_ONE),
        (f'model, fitted delta = {delta:.3g}', delta, palette.FITTED),
    ):
        [(t, pose)] = predicted_poses(rec.swimmer.with_delta(d), [cycle.path])
        curves.append((label, t, pose, style, 1.5))
    names = ('x [mm]', 'y [mm]', 'yaw [deg]')
    for k, (ax, name) in enumerate(zip(axes, names, strict=True)):
        scale = 180 / math.pi if k == 2 else 1e3
        for label, t, pose, style, width in curves:
            ax.plot(
                t - cycle.start, pose[:, k] * scale, lw=width, label=label, **palette.line(style)
            )
        ax.set_xlabel('time in cycle [s]')
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_title(
        f'cycle {cycle.index}: base link in its body frame at the cycle start', fontsize=10
    )


def plot_joints(ax, rec: Recording, cycle: Cycle, joints: list[dict]) -> None:
    """Commanded against measured joint angles over one cycle."""
    run, cmd = rec.run, rec.commands
    inside = (run.t >= cycle.start) & (run.t <= cycle.end) & run.valid
    commanded = (cmd.t >= cycle.start) & (cmd.t <= cycle.end)
    shades = ('#000000', '#0072B2', '#D55E00', '#CC79A7', '#009E73', '#E69F00')
    for j in range(rec.swimmer.n_joints):
        colour = shades[j % len(shades)]
        name = rec.joint_names[j] if j < len(rec.joint_names) else f'joint_{j + 1}'
        ax.plot(
            run.t[inside] - cycle.start,
            np.degrees(run.theta[inside, j]),
            color=colour,
            lw=1.8,
            label=f'{name} measured',
        )
        if commanded.any():
            ax.plot(
                cmd.t[commanded] - cycle.start,
                np.degrees(cmd.position[commanded, j]),
                color=colour,
                lw=1.2,
                linestyle=':',
                label=f'{name} commanded',
            )
    text = '\n'.join(
        f'{j["joint"]}: ratio {j["amplitude_ratio"]:.3f}, lag {j["lag_s"] * 1e3:.0f} ms'
        for j in joints
    )
    if text:
        ax.text(
            0.02,
            0.03,
            text,
            transform=ax.transAxes,
            fontsize=8,
            va='bottom',
            bbox={'facecolor': 'white', 'alpha': 0.8, 'edgecolor': 'none'},
        )
    ax.set_xlabel('time in cycle [s]')
    ax.set_ylabel('joint angle [deg]')
    ax.set_title(
        f'joints, cycle {cycle.index}: measured (solid) and commanded (dotted)', fontsize=10
    )
    ax.legend(fontsize=7, ncol=2, loc='upper right')
    ax.grid(alpha=0.3)


def plot_path(ax, rec: Recording) -> None:
    """The measured body path in the pool with link outlines every OUTLINE_PERIOD s (fewer
    on a long run)."""
    pool = pool_of(rec)
    ax.add_patch(Rectangle((0, 0), pool.length, pool.width, fill=False, color='k', lw=1))
    run = rec.run
    valid = np.flatnonzero(run.valid)
    shown = valid[:: max(valid.size // MAX_PLOT_POINTS, 1)]
    ax.plot(
        run.pose[shown, 0],
        run.pose[shown, 1],
        lw=1,
        label='base link',
        **palette.line(palette.MEASURED),
    )
    period = max(OUTLINE_PERIOD, (run.t[-1] - run.t[0]) / MAX_OUTLINES)
    next_outline = run.t[0]
    for i in valid:
        if run.t[i] < next_outline:
            continue
        next_outline = run.t[i] + period
        for k, pose in enumerate(se2.compose(run.pose[i], link_poses(rec.swimmer, run.theta[i]))):
            link = rec.swimmer.links[k]
            ax.add_patch(
                Ellipse(
                    (pose[0], pose[1]),
                    2 * link.a,
                    2 * link.b,
                    angle=np.degrees(pose[2]),
                    fill=False,
                    color=palette.OUTLINE,
                    lw=0.6,
                )
            )
    ax.set_aspect('equal')
    ax.set_xlim(-0.05, pool.length + 0.05)
    ax.set_ylim(-0.05, pool.width + 0.05)
    ax.set_xlabel('pool x [m]')
    ax.set_ylabel('pool y [m]')
    ax.set_title(f'path in the pool, outlines every {period:.3g} s', fontsize=10)
    plot_steering(ax, rec)


def plot_steering(ax, rec: Recording, zoom: bool = False) -> None:
    """The steering's goal at each cycle over the path: from the pose at each boundary, a
    line to the waypoint or pose aimed at (a short arrow for a heading), the waypoints as
    numbered crosses, the start as a circle; `zoom` frames the path and the targets."""
    decisions = [d for d in rec.steering if not d['held']]
    if not decisions:
        return
    poses = np.array([d['pose'] for d in decisions])
    points: list[tuple[float, float]] = []
    for d in decisions:
        x, y, beta = d['pose']
        target = d['target']
        if len(target) >= 2:
            ax.plot([x, target[0]], [y, target[1]], color=palette.GOAL, lw=0.4, alpha=0.5)
            if tuple(target[:2]) not in points:
                points.append(tuple(target[:2]))
        elif len(target) == 1:
            ax.annotate(
                '',
                (x + 0.03 * math.cos(target[0]), y + 0.03 * math.sin(target[0])),
                (x, y),
                arrowprops={'arrowstyle': '->', 'color': palette.GOAL, 'lw': 0.5},
            )
    ax.plot(
        poses[:, 0], poses[:, 1], '.-', color='k', ms=2, lw=0.5, label='pose at each cycle start'
    )
    for k, (px, py) in enumerate(points):
        ax.plot(px, py, 'x', color=palette.GOAL, ms=8, mew=2)
        ax.annotate(str(k + 1), (px, py), textcoords='offset points', xytext=(5, 5), fontsize=8)
    ax.plot(*poses[0, :2], 'o', mfc='none', color=palette.GOAL, ms=8, label='start')
    if zoom:
        xy = np.vstack([poses[:, :2], np.array(points).reshape(-1, 2)])
        low, high = xy.min(axis=0), xy.max(axis=0)
        half = max(float(np.max(high - low)) / 2 + 0.1, 0.15)
        centre = (low + high) / 2
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect('equal')
        ax.set_xlabel('pool x [m]')
        ax.set_ylabel('pool y [m]')
        ax.legend(fontsize=7, loc='best')
        goals = list(dict.fromkeys(d['goal'] for d in rec.steering))
        ax.set_title(
            f'steering: {len(decisions)} cycles, goal {"; ".join(goals)}'[:120], fontsize=8
        )


def plot_zoom(ax, rec: Recording, analysis: Analysis) -> None:
    """The base link at each cycle start, in mm from the first: the net motion that the
    sway of the path hides (the path itself faint behind)."""
    run = rec.run
    found = [c for c in analysis.cycles if np.all(np.isfinite(c.start_pose))]
    if not found:
        ax.axis('off')
        return
    usable = [c for c in found if c.usable] or found
    origin = usable[0].start_pose[:2]
    valid = np.flatnonzero(run.valid & (run.t >= found[0].start) & (run.t <= found[-1].end))
    valid = valid[:: max(valid.size // MAX_PLOT_POINTS, 1)]
    ax.plot(
        (run.pose[valid, 0] - origin[0]) * 1e3,
        (run.pose[valid, 1] - origin[1]) * 1e3,
        color=palette.OUTLINE,
        lw=0.6,
        alpha=0.6,
        label='base link path',
    )
    at = np.array([c.start_pose[:2] for c in found]) - origin
    ax.plot(at[:, 0] * 1e3, at[:, 1] * 1e3, lw=0.8, **palette.line(palette.MEASURED))
    for wanted, style, label in (
        (True, palette.MEASURED, 'at a usable cycle start'),
        (False, palette.EXCLUDED, 'at an excluded cycle start'),
    ):
        chosen = np.array([c.usable == wanted for c in found])
        if chosen.any():
            ax.plot(
                at[chosen, 0] * 1e3, at[chosen, 1] * 1e3, ms=5, label=label, **palette.points(style)
            )
    shown = (np.array([c.start_pose[:2] for c in usable]) - origin) * 1e3
    margin = np.maximum(0.15 * np.ptp(shown, axis=0), 0.5)
    ax.set_xlim(shown[:, 0].min() - margin[0], shown[:, 0].max() + margin[0])
    ax.set_ylim(shown[:, 1].min() - margin[1], shown[:, 1].max() + margin[1])
    ax.set_xlabel('x from the first usable cycle start [mm]')
    ax.set_ylabel('y from the first usable cycle start [mm]')
    ax.set_title('base link at each cycle start (net motion)', fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def plot_cycles(ax, analysis: Analysis, delta: float) -> None:
    """Per-cycle dx: measured and the model at the fitted delta (left axis), the model at
    delta = 1 (right axis, ten times larger); excluded cycles grey crosses with the reason."""
    usable = [c for c in analysis.cycles if c.usable]
    index = np.array([c.index for c in usable])
    ax.plot(
        index,
        [c.measured[0] * 1e3 for c in usable],
        ms=6,
        label='measured',
        **palette.points(palette.MEASURED),
    )
    ax.plot(
        index + 0.2,
        [analysis.fitted[c.position][0] * 1e3 for c in usable],
        ms=6,
        label=f'model, fitted delta = {delta:.3g}',
        **palette.points(palette.FITTED),
    )
    excluded = [c for c in analysis.cycles if not c.usable and math.isfinite(c.measured[0])]
    if excluded:
        ax.plot(
            [c.index for c in excluded],
            [c.measured[0] * 1e3 for c in excluded],
            ms=7,
            label='measured, excluded',
            **palette.points(palette.EXCLUDED),
        )
        for c in excluded:
            ax.annotate(
                c.quality.excluded,
                (c.index, c.measured[0] * 1e3),
                fontsize=7,
                rotation=90,
                color=palette.EXCLUDED['color'],
                textcoords='offset points',
                xytext=(0, 7),
                ha='center',
                va='bottom',
            ).set_in_layout(False)
    ax.set_xlabel('cycle')
    ax.set_ylabel('dx per cycle [mm]: measured, fitted')
    ax.grid(alpha=0.3)
    right = ax.twinx()
    right.plot(
        index - 0.2,
        [analysis.delta1[c.position][0] * 1e3 for c in usable],
        ms=5,
        label='model, delta = 1 (right axis)',
        **palette.points(palette.DELTA_ONE, False),
    )
    right.set_ylabel('dx per cycle [mm]: delta = 1', color=palette.DELTA_ONE['color'])
    top = max(analysis.delta1[c.position][0] for c in usable) * 1e3
    right.set_ylim(0, 1.25 * max(top, 0))
    ax.set_ylim(min(0.0, ax.get_ylim()[0]), 1.25 * max(ax.get_ylim()[1], 0))
    lines = ax.get_legend_handles_labels()
    more = right.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc='lower center')
    ax.set_title('per cycle', fontsize=10)


def _png(fig: Figure, path: Path, dpi: int) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=dpi)
    data = buffer.getvalue()
    path.write_bytes(data)
    return data


# ---- files -------------------------------------------------------------------------------
CSV_COLUMNS = (
    ('cycle [index]', lambda c, a, o: c.index),
    ('gait_id [text]', lambda c, a, o: c.gait_id),
    ('usable [bool]', lambda c, a, o: int(c.usable)),
    ('excluded [text]', lambda c, a, o: c.quality.excluded),
    ('start [s]', lambda c, a, o: c.start - o),
    ('end [s]', lambda c, a, o: c.end - o),
    ('samples_expected [count]', lambda c, a, o: c.quality.expected),
    ('samples_received [count]', lambda c, a, o: c.quality.received),
    ('samples_invalid [count]', lambda c, a, o: c.quality.invalid),
    ('samples_lost [count]', lambda c, a, o: c.quality.lost),
    ('longest_gap [s]', lambda c, a, o: c.quality.longest_gap),
    ('measured_dx [m]', lambda c, a, o: c.measured[0]),
    ('measured_dy [m]', lambda c, a, o: c.measured[1]),
    ('measured_dyaw [rad]', lambda c, a, o: c.measured[2]),
    ('delta1_dx [m]', lambda c, a, o: a.delta1.get(c.position, (math.nan,) * 3)[0]),
    ('delta1_dy [m]', lambda c, a, o: a.delta1.get(c.position, (math.nan,) * 3)[1]),
    ('delta1_dyaw [rad]', lambda c, a, o: a.delta1.get(c.position, (math.nan,) * 3)[2]),
    ('fitted_dx [m]', lambda c, a, o: a.fitted.get(c.position, (math.nan,) * 3)[0]),
    ('fitted_dy [m]', lambda c, a, o: a.fitted.get(c.position, (math.nan,) * 3)[1]),
    ('fitted_dyaw [rad]', lambda c, a, o: a.fitted.get(c.position, (math.nan,) * 3)[2]),
)


def write_csv(analysis: Analysis, origin: float, path: Path) -> None:
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(name for name, _ in CSV_COLUMNS)
        for c in analysis.cycles:
            writer.writerow(_cell(get(c, analysis, origin)) for _, get in CSV_COLUMNS)


def _cell(value):
    if isinstance(value, float):
        return '' if math.isnan(value) else repr(float(value))
    return value


def write_report(rec: Recording, out: Path) -> dict:
    """All the report's files into out; return the summary."""
    out.mkdir(parents=True, exist_ok=True)
    analysis = analyse(rec)
    s = analysis.summary
    delta = s['fitted_delta']['value']
    write_csv(analysis, rec.origin, out / 'cycles.csv')
    cycle = _representative(analysis)
    # Figure objects, not pyplot: no display backend, nothing global.
    fig = Figure(figsize=(12, 3.6), layout='constrained')
    plot_cycle(fig.subplots(1, 3), rec, cycle, delta)
    _png(fig, out / 'cycle.png', 110)
    fig = Figure(figsize=(12, 4.5), layout='constrained')
    left, right = fig.subplots(1, 2, gridspec_kw={'width_ratios': (2.2, 1)})
    plot_path(left, rec)
    plot_zoom(right, rec, analysis)
    _png(fig, out / 'path.png', 110)
    if rec.steering:  # the steered course, framed on the path and its waypoints
        fig = Figure(figsize=(7, 7), layout='constrained')
        ax = fig.subplots()
        run = rec.run
        ax.plot(run.pose[run.valid, 0], run.pose[run.valid, 1], lw=0.3, color='0.7')
        plot_steering(ax, rec, zoom=True)
        _png(fig, out / 'steering.png', 110)
    fig = Figure(figsize=(14, 17), layout='constrained')
    grid = fig.add_gridspec(5, 3, height_ratios=(0.45, 1, 1.1, 1.1, 1.35))
    head = fig.add_subplot(grid[0, :])
    head.axis('off')
    head.text(0, 1, _wrap(header_text(s), 110), va='top', fontsize=11, family='monospace')
    head.texts[-1].set_in_layout(False)
    plot_cycle([fig.add_subplot(grid[1, k]) for k in range(3)], rec, cycle, delta)
    plot_joints(fig.add_subplot(grid[2, :2]), rec, cycle, s['joints'])
    plot_cycles(fig.add_subplot(grid[2, 2]), analysis, delta)
    plot_path(fig.add_subplot(grid[3, :2]), rec)
    plot_zoom(fig.add_subplot(grid[3, 2]), rec, analysis)
    text = fig.add_subplot(grid[4, :2])
    text.axis('off')
    text.text(0, 1, _wrap(summary_text(s), 100), va='top', family='monospace', fontsize=9)
    text.texts[-1].set_in_layout(False)
    symbols = fig.add_subplot(grid[4, 2])
    symbols.axis('off')
    symbols.text(0, 1, 'Symbols\n' + _wrap(symbols_text(), 58), va='top', fontsize=7.5)
    symbols.texts[-1].set_in_layout(False)
    image = _png(fig, out / 'report.png', 90)
    (out / 'summary.json').write_text(json.dumps(json_ready(s), indent=2, allow_nan=False))
    (out / 'index.html').write_text(_html(s, image))
    return s


def _wrap(text: str, width: int) -> str:
    return '\n'.join(
        textwrap.fill(line, width, subsequent_indent='    ') for line in text.splitlines()
    )


def _html(s: dict, image: bytes) -> str:
    """One file: the numbers, the symbols and the figure embedded as a data URI."""
    data = base64.b64encode(image).decode('ascii')
    rows = ''.join(
        f'<tr><td>{html.escape(name)}</td><td>{html.escape(meaning)}</td></tr>'
        for name, meaning in SYMBOLS
    )
    return (
        '<!doctype html><meta charset="utf-8"><title>swimmer run report</title>'
        '<style>body{font-family:sans-serif;max-width:1100px;margin:auto}'
        'pre{background:#f4f4f4;padding:8px}td{padding:2px 8px;vertical-align:top}</style>'
        f'<h1>Run report</h1><pre>{html.escape(header_text(s))}</pre>'
        f'<pre>{html.escape(summary_text(s))}</pre>'
        f'<img alt="run report figure" style="max-width:100%" src="data:image/png;base64,{data}">'
        f'<h2>Symbols</h2><table>{rows}</table>'
        '<p>Beside this page: cycles.csv (every cycle) and summary.json (these numbers).</p>'
    )


def json_ready(value):
    """value for JSON without NaN: unknown (non-finite) numbers become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_ready(v) for v in value]
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m swimmer_model.analysis.report',
        description=__doc__.split('\n\n')[0],
    )
    parser.add_argument('mcap', type=Path, help='the session recording (file or split name)')
    parser.add_argument('--out', type=Path, required=True, help='output directory')
    parser.add_argument('--robot', type=Path, help='robot YAML if the recording has none')
    args = parser.parse_args(argv)
    try:
        summary = write_report(read_recording(args.mcap, args.robot), args.out)
    except ReportError as error:
        print(f'report: {error}', file=sys.stderr)
        return 1
    print(summary_text(summary))
    print(f'report: written to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
