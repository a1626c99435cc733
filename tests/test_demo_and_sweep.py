"""The main job and the phase sweep, end to end on simulated hardware, checked for content."""

import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import net_motion

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'ros_ws' / 'install' / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config'
SESSION = yaml.safe_load((CONFIG / 'session_sim_3link.yaml').read_text())['session']
POOL_DELTA = SESSION['hardware']['sim']['pool_delta']  # the simulated water's
AMPLITUDE = SESSION['gait']['amplitude']  # eps of the paper's run
FAST = 'gait.frequency=0.5'


def test_demo_writes_a_recording_and_a_report(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'swimmer_bringup.experiments.demo',
            '--cycles',
            '3',
            '--set',
            FAST,
            '--runs',
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = Path(re.search(r'demo: report +(\S+)', result.stdout).group(1))
    run_dir = report.parent.parent
    assert run_dir.parent == tmp_path and (run_dir / 'session.mcap').stat().st_size > 100_000
    for name in ('cycles.csv', 'cycle.png', 'path.png', 'report.png', 'summary.json'):
        assert (report.parent / name).stat().st_size > 0, name
    summary = json.loads((report.parent / 'summary.json').read_text())
    # Ramp in, 3 cycles, ramp out: 5 complete cycles at most, the ramps' included.
    assert 3 <= summary['cycles'] <= 5
    assert summary['delta_fit'] == pytest.approx(POOL_DELTA, rel=0.1)
    with open(report.parent / 'cycles.csv') as f:
        rows = list(csv.DictReader(f))
    assert {'cycle', 'measured_dx', 'delta1_dx', 'fitted_dx', 'measured_dyaw'} <= set(rows[0])
    full = [r for r in rows if r['cycle'] in ('1', '2', '3')]
    for r in full:
        measured, fitted = float(r['measured_dx']), float(r['fitted_dx'])
        assert fitted == pytest.approx(measured, rel=0.02)
        assert float(r['delta1_dx']) > 5 * measured > 0


def test_short_phase_sweep_against_the_model(tmp_path):
    out = tmp_path / 'sweep'
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'swimmer_bringup.experiments.sweep',
            str(CONFIG / 'session_sim_3link.yaml'),
            '--from',
            '30',
            '--to',
            '150',
            '--step',
            '60',
            '--cycles',
            '2',
            '--set',
            FAST,
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / 'sweep.json').read_text())
    assert (out / 'sweep.png').stat().st_size > 0
    assert [p['phase_deg'] for p in summary['points']] == [30.0, 90.0, 150.0]
    assert all(p['cycles'] == 2 for p in summary['points'])
    assert summary['delta_fit'] == pytest.approx(POOL_DELTA, rel=0.1)
    # The experiment follows the model at the fitted delta (the servos lag the gait a
    # little, so the executed path is not exactly the nominal one) and peaks where it does.
    swimmer = Swimmer.prototype_three_link(delta=summary['delta_fit'])
    for point in summary['points']:
        gait = ThreeLinkHarmonic(AMPLITUDE, math.radians(point['phase_deg']))
        nominal = net_motion(swimmer, gait)
        assert point['mean_m'] == pytest.approx(nominal.X, rel=0.15), point
        assert point['std_m'] < 0.2 * point['mean_m']
    assert summary['phase_of_max_measured_deg'] == 90.0
    assert 60 < summary['phase_of_max_model_fitted_deg'] < 100
    with open(out / 'sweep.csv') as f:
        assert set(next(csv.DictReader(f))) == {'phase_deg', 'cycles', 'mean_m', 'std_m'}
