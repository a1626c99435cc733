"""Run report from a session's MCAP: measured against predicted motion, and the fitted delta.

    python -m swimmer_model.analysis.report SESSION.mcap --out DIR [--robot ROBOT.yaml]

Writes cycles.csv (per-cycle measured and predicted motion), cycle.png (x, y, yaw over a
cycle, measured against the model at delta = 1 and at the fitted delta, as in the paper's
experimental figures), path.png (the swimmer's path in the pool with outlines),
summary.json, and report.png + index.html that show it all at a glance. Needs no ROS.
"""

from __future__ import annotations

import argparse
import csv
import html
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, Rectangle
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from swimmer_model.analysis.cycles import (
    CycleWindow,
    DeltaFit,
    MeasuredRun,
    assign_cycles,
    cycle_windows,
    fit_delta,
    measured_net,
    predicted_net,
    predicted_trajectory,
)
from swimmer_model.config.robot import load_robot, robot_from_text
from swimmer_model.config.schema import ConfigError
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses

POOL_SIZE = (4.01, 1.51)  # [m] the pool of swimmer_model/doc/model.md, origin at a corner
OUTLINE_PERIOD = 2.0  # [s] between drawn outlines on the path plot
STATE_TOPIC = '/swimmer/state'
SETPOINT_TOPIC = '/swimmer/joint_setpoints'
CYCLES_TOPIC = '/swimmer/cycles'
MEASURED, FULL, FITTED = '#2a7', '#c33', '#f80'


class ReportError(RuntimeError):
    """The recording cannot be analysed; the message says why."""


@dataclass(frozen=True)
class Recording:
    """What the report needs from one MCAP."""

    run: MeasuredRun
    swimmer: Swimmer
    node_cycles: list[dict]  # the model node's own CycleSummary messages, if recorded
    metadata: dict[str, dict[str, str]]


def stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def read_recording(path: Path, robot: Path | None = None) -> Recording:
    """Decode the states, setpoints and cycle summaries from the file's own schemas."""
    try:
        with open(path, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            states, setpoints, cycles = [], [], []
            for _, channel, _, msg in reader.iter_decoded_messages(
                topics=[STATE_TOPIC, SETPOINT_TOPIC, CYCLES_TOPIC]
            ):
                {STATE_TOPIC: states, SETPOINT_TOPIC: setpoints, CYCLES_TOPIC: cycles}[
                    channel.topic
                ].append(msg)
    except (OSError, McapError, ValueError) as error:
        raise ReportError(f'{path}: cannot read the recording: {error}') from None
    if not states:
        raise ReportError(f'{path}: no {STATE_TOPIC} messages')
    swimmer = _swimmer(metadata, robot, path)
    n = swimmer.n_joints
    states = [s for s in states if len(s.joint_angles) == n and len(s.joint_rates) == n]
    t = np.array([stamp(s.header) for s in states])
    order = np.argsort(t, kind='stable')
    # The model integrates between samples: a repeated stamp carries no new interval.
    keep = order[np.r_[True, np.diff(t[order]) > 0]]
    states = [states[i] for i in keep]
    t = t[keep]
    set_t = np.array([stamp(s.header) for s in setpoints])
    set_phase = np.array([s.phase for s in setpoints])
    set_cycle = np.array([s.cycle for s in setpoints], dtype=int)
    set_gait = np.array([s.gait_id for s in setpoints], dtype=object)
    if setpoints:
        cycle, gait = assign_cycles(t, set_t, set_phase, set_cycle, set_gait)
    else:
        cycle, gait = np.full(t.size, -1), np.full(t.size, '', dtype=object)
    run = MeasuredRun(
        t=t,
        pose=np.array([[s.body_pose.x, s.body_pose.y, s.body_pose.theta] for s in states]),
        theta=np.array([list(s.joint_angles) for s in states]),
        theta_dot=np.array([list(s.joint_rates) for s in states]),
        valid=np.array([bool(s.valid) for s in states]),
        cycle=cycle,
        gait_id=np.asarray(gait, dtype=str),
    )
    node_cycles = [
        {
            'cycle': c.cycle,
            'gait_id': c.gait_id,
            'delta': c.delta,
            'dx': c.predicted_dx,
            'dy': c.predicted_dy,
            'dyaw': c.predicted_dyaw,
        }
        for c in cycles
    ]
    return Recording(run, swimmer, node_cycles, metadata)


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


def analyse(rec: Recording) -> dict:
    """Per-cycle table, delta fit and the numbers of summary.json."""
    windows = cycle_windows(rec.run)
    if not windows:
        raise ReportError('no complete gait cycle with valid mocap at both ends')
    full = rec.swimmer.with_delta(1.0)
    fit = fit_delta(rec.swimmer, [(rec.run, windows)])
    fitted = rec.swimmer.with_delta(fit.delta)
    rows = []
    for w in windows:
        m, p1, pf = (
            measured_net(rec.run, w),
            predicted_net(full, rec.run, w),
            predicted_net(fitted, rec.run, w),
        )
        rows.append(
            {
                'cycle': w.cycle,
                'gait_id': w.gait_id,
                'start': rec.run.t[w.first],
                'end': rec.run.t[w.last],
                'samples': w.last - w.first + 1,
                'invalid': int((~rec.run.valid[w.first : w.last + 1]).sum()),
                'measured_dx': m[0],
                'measured_dy': m[1],
                'measured_dyaw': m[2],
                'delta1_dx': p1[0],
                'delta1_dy': p1[1],
                'delta1_dyaw': p1[2],
                'fitted_dx': pf[0],
                'fitted_dy': pf[1],
                'fitted_dyaw': pf[2],
            }
        )
    dx = np.array([r['measured_dx'] for r in rows])
    d = np.hypot(dx, [r['measured_dy'] for r in rows])
    return {
        'rows': rows,
        'windows': windows,
        'fit': fit,
        'summary': {
            'cycles': len(rows),
            'length_m': rec.swimmer.length,
            'measured_dx_mean_m': float(dx.mean()),
            'measured_dx_std_m': float(dx.std(ddof=0)),
            'measured_d_mean_m': float(d.mean()),
            'delta1_dx_mean_m': float(np.mean([r['delta1_dx'] for r in rows])),
            'fitted_dx_mean_m': float(np.mean([r['fitted_dx'] for r in rows])),
            'delta_fit': fit.delta,
            'delta_stderr': fit.stderr,
            'fit_rms_residual_m': fit.rms_residual,
            'node_delta': rec.node_cycles[0]['delta'] if rec.node_cycles else None,
            'samples': int(rec.run.t.size),
            'invalid_samples': int((~rec.run.valid).sum()),
            'duration_s': float(rec.run.t[-1] - rec.run.t[0]),
        },
    }


def _representative(windows: list[CycleWindow]) -> CycleWindow:
    """A cycle from the middle of the run (away from the ramps)."""
    return windows[len(windows) // 2]


def plot_cycle(ax_row, rec: Recording, window: CycleWindow, fit: DeltaFit) -> None:
    """x, y, yaw over one cycle in its starting body frame: measured, delta = 1, fitted."""
    idx = window.indices(rec.run)
    start = rec.run.pose[window.first]
    inverse = se2.inverse(start)
    t0 = rec.run.t[window.first]
    measured = se2.compose(inverse, rec.run.pose[idx])
    curves = [('measured', rec.run.t[idx], measured, MEASURED, '-')]
    for label, delta, color in (
        ('model, delta = 1', 1.0, FULL),
        (f'model, delta = {fit.delta:.3f}', fit.delta, FITTED),
    ):
        t, pose = predicted_trajectory(rec.swimmer.with_delta(delta), rec.run, window)
        curves.append((label, t, se2.compose(inverse, pose), color, '--'))
    for k, (ax, name) in enumerate(zip(ax_row, ('x [mm]', 'y [mm]', 'yaw [deg]'), strict=True)):
        scale = 180 / np.pi if k == 2 else 1e3
        for label, t, pose, color, style in curves:
            ax.plot(t - t0, pose[:, k] * scale, style, color=color, label=label)
        ax.set_xlabel('time in cycle [s]')
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    ax_row[0].legend(fontsize=7)
    ax_row[1].set_title(f'cycle {window.cycle}, body frame at its start', fontsize=9)


def plot_path(ax, rec: Recording, windows: list[CycleWindow]) -> None:
    """The measured body path in the pool with link outlines every OUTLINE_PERIOD s, and
    zoomed in: the path from its start and the pose at each cycle start (the net motion)."""
    ax.add_patch(Rectangle((0, 0), *POOL_SIZE, fill=False, color='k', lw=1))
    valid = rec.run.valid
    ax.plot(
        rec.run.pose[valid, 0],
        rec.run.pose[valid, 1],
        color=MEASURED,
        lw=1,
        label='measured base link',
    )
    next_outline = rec.run.t[0]
    for i in np.flatnonzero(valid):
        if rec.run.t[i] < next_outline:
            continue
        next_outline = rec.run.t[i] + OUTLINE_PERIOD
        for k, pose in enumerate(
            se2.compose(rec.run.pose[i], link_poses(rec.swimmer, rec.run.theta[i]))
        ):
            link = rec.swimmer.links[k]
            ax.add_patch(
                Ellipse(
                    (pose[0], pose[1]),
                    2 * link.a,
                    2 * link.b,
                    angle=np.degrees(pose[2]),
                    fill=False,
                    color='#357',
                    lw=0.5,
                )
            )
    ax.set_aspect('equal')
    ax.set_xlim(-0.05, POOL_SIZE[0] + 0.05)
    ax.set_ylim(-0.05, POOL_SIZE[1] + 0.05)
    ax.set_xlabel('pool x [m]')
    ax.set_ylabel('pool y [m]')
    ax.set_title('path in the pool', fontsize=9)
    # The net motion is millimetres against a metre-long swimmer: the path again, zoomed.
    inset = ax.inset_axes((0.70, 0.08, 0.28, 0.84))
    start = rec.run.pose[np.flatnonzero(valid)[0], :2]
    inset.plot(
        (rec.run.pose[valid, 0] - start[0]) * 1e3,
        (rec.run.pose[valid, 1] - start[1]) * 1e3,
        color=MEASURED,
        lw=0.5,
        alpha=0.5,
    )
    strobe = rec.run.pose[[w.first for w in windows] + [windows[-1].last], :2] - start
    inset.plot(
        strobe[:, 0] * 1e3,
        strobe[:, 1] * 1e3,
        'o-',
        color='k',
        ms=2,
        lw=0.8,
        label='at each cycle start',
    )
    inset.set_aspect('equal', adjustable='datalim')
    inset.set_title('base link from its start [mm]', fontsize=7)
    inset.legend(fontsize=6, loc='upper right')
    inset.tick_params(labelsize=6)


def plot_cycles(ax, rows: list[dict], fit: DeltaFit) -> None:
    """Per-cycle dx: measured against the model at delta = 1 and the fitted delta."""
    c = np.array([r['cycle'] for r in rows])
    for key, label, color, marker in (
        ('measured_dx', 'measured', MEASURED, 'o'),
        ('delta1_dx', 'delta = 1', FULL, 's'),
        ('fitted_dx', f'delta = {fit.delta:.3f}', FITTED, '^'),
    ):
        ax.plot(c, [r[key] * 1e3 for r in rows], marker, color=color, label=label)
    ax.set_xlabel('cycle')
    ax.set_ylabel('dx per cycle [mm]')
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)


def write_report(rec: Recording, out: Path) -> dict:
    """All the report's files into out; return the summary."""
    out.mkdir(parents=True, exist_ok=True)
    result = analyse(rec)
    rows, fit, summary = result['rows'], result['fit'], result['summary']
    with open(out / 'cycles.csv', 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    window = _representative(result['windows'])
    # Figure objects, not pyplot: no display backend, nothing global.
    fig = Figure(figsize=(12, 3.5), layout='constrained')
    plot_cycle(fig.subplots(1, 3), rec, window, fit)
    fig.savefig(out / 'cycle.png', dpi=110)
    fig = Figure(figsize=(10, 4.2), layout='constrained')
    plot_path(fig.subplots(), rec, result['windows'])
    fig.savefig(out / 'path.png', dpi=110)
    fig = Figure(figsize=(13, 9), layout='constrained')
    grid = fig.add_gridspec(3, 3)
    plot_cycle([fig.add_subplot(grid[0, k]) for k in range(3)], rec, window, fit)
    plot_path(fig.add_subplot(grid[1, :2]), rec, result['windows'])
    plot_cycles(fig.add_subplot(grid[1, 2]), rows, fit)
    text = fig.add_subplot(grid[2, :])
    text.axis('off')
    text.text(0, 1, summary_text(summary), va='top', family='monospace', fontsize=9)
    fig.savefig(out / 'report.png', dpi=100)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2))
    (out / 'index.html').write_text(
        '<!doctype html><meta charset="utf-8"><title>swimmer run report</title>'
        f'<h1>Run report</h1><pre>{html.escape(summary_text(summary))}</pre>'
        '<img src="report.png" style="max-width:100%"><p><a href="cycles.csv">cycles.csv</a> '
        '<a href="summary.json">summary.json</a></p>'
    )
    return summary


def summary_text(s: dict) -> str:
    return (
        f'{s["cycles"]} cycles, {s["duration_s"]:.1f} s, {s["samples"]} mocap samples '
        f'({s["invalid_samples"]} invalid)\n'
        f'measured dx per cycle: {s["measured_dx_mean_m"] * 1e3:.2f} '
        f'+- {s["measured_dx_std_m"] * 1e3:.2f} mm '
        f'({s["measured_dx_mean_m"] / s["length_m"]:.4f} L), distance d '
        f'{s["measured_d_mean_m"] * 1e3:.2f} mm\n'
        f'model, delta = 1:      {s["delta1_dx_mean_m"] * 1e3:.2f} mm\n'
        f'model, fitted delta = {s["delta_fit"]:.4f} +- {s["delta_stderr"]:.4f}: '
        f'{s["fitted_dx_mean_m"] * 1e3:.2f} mm (rms residual '
        f'{s["fit_rms_residual_m"] * 1e3:.3f} mm)'
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m swimmer_model.analysis.report', description=__doc__.split('\n\n')[0]
    )
    parser.add_argument('mcap', type=Path, help='the session recording')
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
