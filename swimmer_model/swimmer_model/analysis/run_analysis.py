"""The analysis of a Run: its cycles, the delta fitted on the usable ones, the summary.

analyse cuts the cycles (analysis.cycles), fits the added-mass factor delta on the usable
ones (analysis.fit), predicts every predictable cycle at delta = 1 and at the fit, and makes
the numbers of summary.json (fields in the README). Only usable cycles (steady full-amplitude
gait, mocap and prediction valid) enter the means and the fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from swimmer_model.analysis.cycles import Cycle, cycles, predicted_poses
from swimmer_model.analysis.fit import Fit, cycle_noise, fit, perfect_fluid
from swimmer_model.analysis.run import ReportError, Run
from swimmer_model.physics import se2


@dataclass(frozen=True)
class Analysis:
    """Everything the report shows."""

    cycles: list[Cycle]
    fit: Fit
    delta1: dict[int, np.ndarray]  # cycle position -> predicted net at delta = 1
    fitted: dict[int, np.ndarray]  # ... at the fitted delta
    summary: dict

    @property
    def usable(self) -> list[Cycle]:
        return [c for c in self.cycles if c.usable]

    @property
    def delta(self) -> float:
        """The fitted delta."""
        return self.summary['fitted_delta']['value']

    def representative(self) -> Cycle:
        """A usable cycle from the middle of the run."""
        usable = self.usable
        return usable[len(usable) // 2]


def analyse(run: Run) -> Analysis:
    """Cut the cycles, fit delta on the usable ones, and the numbers of summary.json."""
    found = cycles(run.states, run.boundaries)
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
        perfect_fluid(run.swimmer, [c.path for c in usable]), measured, cycle_noise(run.states)
    )
    delta = result['delta'].value

    def nets(d: float) -> dict[int, np.ndarray]:
        poses = predicted_poses(run.swimmer.with_delta(d), paths)
        return {c.position: p[-1] for c, (_, p) in zip(predictable, poses, strict=True)}

    delta1, fitted = nets(1.0), nets(delta)
    summary = _summary(run, found, usable, result, delta1, fitted)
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


def json_ready(value):
    """value for JSON without NaN: unknown (non-finite) numbers become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_ready(v) for v in value]
    return value


def _summary(run: Run, found, usable, result: Fit, delta1, fitted) -> dict:
    m = np.array([c.measured for c in usable])
    p1 = np.array([delta1[c.position] for c in usable])
    pf = np.array([fitted[c.position] for c in usable])
    estimate = result['delta']
    states = run.states
    node = [c for c in run.node_cycles if c['delta'] > 0]
    return {
        'run': run_info(run, usable),
        'length_m': run.swimmer.length,
        'duration_s': float(states.t[-1] - states.t[0]),
        'samples': {
            'received': int(states.t.size),
            'invalid': int((~states.valid).sum()),
            'period_s': states.period(),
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
        'joints': joint_tracking(run, usable),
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


def run_info(run: Run, usable: list[Cycle]) -> dict:
    """Which run this is: session, robot, gait, date, recording, deltas."""
    session = (run.document('session') or {}).get('session', {})
    robot = (run.document('robot') or {}).get('robot', {})
    info = run.boundaries.cycles[usable[len(usable) // 2].position]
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
    node_delta = next((c['delta'] for c in run.node_cycles if c['delta'] > 0), None)
    return {
        'session': session.get('name'),
        'robot': robot.get('name') or run.swimmer.name,
        'gait': gait,
        'date_utc': datetime.fromtimestamp(run.origin, UTC).strftime('%Y-%m-%d %H:%M:%S'),
        'run_id': run.path.resolve().parent.name,
        'recording': str(run.path),
        'model_node_delta': node_delta,
        'pool_delta': session.get('hardware', {}).get('sim', {}).get('pool_delta')
        if session.get('hardware', {}).get('kind') == 'sim'
        else None,
    }


def joint_tracking(run: Run, usable: list[Cycle]) -> list[dict]:
    """Per joint over the usable cycles: measured against commanded fundamental (amplitude
    ratio, lag [s]) from least-squares sinusoids at the gait frequency."""
    frequency = run.boundaries.cycles[usable[0].position].frequencies
    if not frequency or run.commands.t.size == 0:
        return []
    omega = 2 * math.pi * frequency[0]
    lo, hi = usable[0].start, usable[-1].end
    states, cmd = run.states, run.commands
    measured = (states.t >= lo) & (states.t < hi) & states.valid
    commanded = (cmd.t >= lo) & (cmd.t < hi)
    out = []
    for j in range(run.swimmer.n_joints):
        a_m = _fundamental(states.t[measured], states.theta[measured, j], omega)
        a_c = _fundamental(cmd.t[commanded], cmd.position[commanded, j], omega)
        if a_m is None or a_c is None or abs(a_c) == 0:
            continue
        lag = -se2.wrap(np.angle(a_m) - np.angle(a_c)) / omega
        out.append(
            {
                'joint': run.joint_name(j),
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
