"""The paper's phase sweep as one command, on simulated or real hardware.

    python -m swimmer_bringup.experiments.sweep SESSION.yaml [--from DEG] [--to DEG] [--step DEG]
        [--cycles K] [--rest S] [--set key.sub=value ...] [--out DIR]

At the session's amplitude, the phase goes from --from to --to in --step degrees (default
5); each point runs K cycles at full amplitude (default 3) between one-cycle ramps, as its
own session and recording, with a rest between points. Then the report: X per cycle
(mean and standard deviation over the point's cycles) against the model with delta = 1
and with the delta fitted over the whole sweep, and the phase of maximal X. For the
5-link travelling wave the measure is the distance d = sqrt(dx^2 + dy^2) against phi.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from swimmer_bringup.session.description import SessionError, load
from swimmer_bringup.session.runner import SessionFailure, SessionRunner
from swimmer_model.analysis.cycles import cycle_windows, fit_delta, measured_net
from swimmer_model.analysis.report import ReportError, read_recording
from swimmer_model.gaits.families import ThreeLinkHarmonic, TravellingWave
from swimmer_model.physics.simulate import net_motion

MODEL_CURVE_POINTS = 181


@dataclass(frozen=True)
class SweepPlan:
    """What to sweep: the session, its overrides, the phases [deg] and cycles per point."""

    session: Path
    overrides: list[str] = field(default_factory=list)
    start_deg: float = 0.0
    stop_deg: float = 180.0
    step_deg: float = 5.0
    cycles: int = 3
    rest: float = 0.0  # [s] between points (the real pool needs the water to settle)

    def phases_deg(self) -> np.ndarray:
        count = int(math.floor((self.stop_deg - self.start_deg) / self.step_deg + 1e-9)) + 1
        return self.start_deg + self.step_deg * np.arange(count)


def measure(dx: np.ndarray, wave: bool) -> np.ndarray:
    """X for the 3-link gait; the distance d for the travelling wave."""
    return np.hypot(dx[..., 0], dx[..., 1]) if wave else dx[..., 0]


def run_sweep(plan: SweepPlan, out: Path) -> dict:
    """Run every point, then analyse and write sweep.csv, sweep.json and sweep.png."""
    out.mkdir(parents=True, exist_ok=True)
    base = load(plan.session, plan.overrides)
    wave = base.gait['family'] == 'travelling_wave'
    ramp = int(base.gait.get('ramp_cycles', 1))
    points = []
    for i, phase_deg in enumerate(plan.phases_deg()):
        if i and plan.rest > 0:
            time.sleep(plan.rest)
        point_dir = out / f'phase_{phase_deg:+07.2f}'
        session = load(
            plan.session,
            [
                *plan.overrides,
                f'gait.phase={math.radians(phase_deg)}',
                f'gait.cycles={plan.cycles}',
            ],
        )
        print(f'sweep: phase {phase_deg:.1f} deg -> {point_dir}', flush=True)
        if SessionRunner(session, point_dir, duration=None, echo=False).run() != 0:
            raise SessionFailure(
                f'the session at phase {phase_deg} deg failed; logs in {point_dir / "logs"}'
            )
        rec = read_recording(point_dir / 'session.mcap')
        # Only the cycles at full amplitude, between the ramps.
        windows = [w for w in cycle_windows(rec.run) if ramp <= w.cycle < ramp + plan.cycles]
        points.append((phase_deg, rec, windows))
    swimmer = points[0][1].swimmer
    fit = fit_delta(swimmer, [(rec.run, w) for _, rec, w in points])
    rows = []
    for phase_deg, rec, windows in points:
        values = measure(np.array([measured_net(rec.run, w) for w in windows]), wave)
        rows.append(
            {
                'phase_deg': phase_deg,
                'cycles': len(values),
                'mean_m': float(values.mean()) if values.size else float('nan'),
                'std_m': float(values.std()) if values.size else float('nan'),
            }
        )
    curve_deg = np.linspace(
        min(plan.start_deg, plan.stop_deg), max(plan.start_deg, plan.stop_deg), MODEL_CURVE_POINTS
    )
    amplitude, n_joints = float(base.gait['amplitude']), swimmer.n_joints

    def model_curve(delta: float) -> np.ndarray:
        model = swimmer.with_delta(delta)
        gaits = [
            TravellingWave(n_joints, amplitude, math.radians(p))
            if wave
            else ThreeLinkHarmonic(amplitude, math.radians(p), float(base.gait.get('offset', 0)))
            for p in curve_deg
        ]
        nets = [net_motion(model, g) for g in gaits]
        return measure(np.array([[n.X, n.Y] for n in nets]), wave)

    full, fitted = model_curve(1.0), model_curve(fit.delta)
    means = np.array([r['mean_m'] for r in rows])
    summary = {
        'measure': 'd' if wave else 'X',
        'amplitude_rad': amplitude,
        'length_m': swimmer.length,
        'delta_fit': fit.delta,
        'delta_stderr': fit.stderr,
        'points': rows,
        'phase_of_max_measured_deg': float(plan.phases_deg()[int(np.nanargmax(means))]),
        'phase_of_max_model_delta1_deg': float(curve_deg[int(np.argmax(full))]),
        'phase_of_max_model_fitted_deg': float(curve_deg[int(np.argmax(fitted))]),
    }
    with open(out / 'sweep.csv', 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / 'sweep.json').write_text(json.dumps(summary, indent=2))
    fig = Figure(figsize=(7, 4.5), layout='constrained')
    ax = fig.subplots()
    ax.errorbar(
        plan.phases_deg(),
        means * 1e3,
        yerr=[r['std_m'] * 1e3 for r in rows],
        fmt='o',
        color='#2a7',
        capsize=3,
        label='experiment (mean, std over cycles)',
    )
    ax.plot(curve_deg, full * 1e3, color='#c33', label='model, delta = 1')
    ax.plot(
        curve_deg,
        fitted * 1e3,
        '--',
        color='#f80',
        label=f'model, delta = {fit.delta:.3f} (fitted)',
    )
    ax.set_xlabel('phase [deg]')
    ax.set_ylabel(f'{summary["measure"]} per cycle [mm]')
    ax.set_title(f'phase sweep at amplitude {amplitude:.2f} rad')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(out / 'sweep.png', dpi=110)
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m swimmer_bringup.experiments.sweep',
        description=__doc__.split('\n\n')[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('session', type=Path)
    parser.add_argument('--from', dest='start', type=float, default=0.0, help='[deg]')
    parser.add_argument('--to', dest='stop', type=float, default=180.0, help='[deg]')
    parser.add_argument('--step', type=float, default=5.0, help='[deg]')
    parser.add_argument('--cycles', type=int, default=3, help='cycles per point')
    parser.add_argument('--rest', type=float, default=0.0, help='[s] between points')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument(
        '--out', type=Path, default=Path('runs') / time.strftime('sweep-%Y%m%d-%H%M%S')
    )
    args = parser.parse_args(argv)
    if args.step <= 0 or args.cycles < 1 or args.stop < args.start:
        print('sweep: need --step > 0, --cycles >= 1 and --to >= --from', file=sys.stderr)
        return 2
    plan = SweepPlan(
        args.session, args.set, args.start, args.stop, args.step, args.cycles, args.rest
    )
    try:
        summary = run_sweep(plan, args.out.resolve())
    except SessionError as error:
        print(error, file=sys.stderr)
        return 2
    except (SessionFailure, ReportError, ValueError) as error:
        print(f'sweep: {error}', file=sys.stderr)
        return 1
    print(json.dumps({k: v for k, v in summary.items() if k != 'points'}, indent=2))
    print(f'sweep: written to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
