"""The main job and the phase sweep, end to end on simulated hardware, checked for content."""

import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.se2 import wrap
from swimmer_model.physics.simulate import net_motion

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'ros_ws' / 'install' / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config'
SESSION = yaml.safe_load((CONFIG / 'session_sim_3link.yaml').read_text())['session']
POOL_DELTA = SESSION['hardware']['sim']['pool_delta']  # the simulated water's
AMPLITUDE = SESSION['gait']['amplitude']  # eps of the paper's run
FAST = 'gait.frequency=0.5'
POOL = yaml.safe_load((CONFIG / 'mocap_3link.yaml').read_text())['mocap']['pool']
CENTRE = (POOL['length'] / 2, POOL['width'] / 2)  # [m] in the pool frame


def sweep(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """`python -m swimmer_bringup.experiments.sweep ARGS`, its output captured."""
    command = [sys.executable, '-m', 'swimmer_bringup.experiments.sweep', *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def gait_start(mcap: Path) -> float:
    """Seconds from the first recorded state or setpoint to the first setpoint of a gait."""
    first, gait = math.inf, math.inf
    with open(mcap, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
            topics=['/swimmer/state', '/swimmer/joint_setpoints']
        ):
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            first = min(first, t)
            if channel.topic == '/swimmer/joint_setpoints' and msg.gait_id:
                gait = min(gait, t)
    return gait - first


def recomputed_full_amplitude_dx(mcap: Path) -> np.ndarray:
    """dx per full-amplitude cycle from the recorded states, independently of the project:
    the mcap library's decoder, cycle starts where the unwrapped setpoint phase crosses
    2 pi k, poses interpolated linearly between the valid states there."""
    states, setpoints = [], []
    with open(mcap, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
            topics=['/swimmer/state', '/swimmer/joint_setpoints']
        ):
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if channel.topic == '/swimmer/state':
                if msg.valid:
                    states.append((t, msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta))
            elif msg.gait_id:
                setpoints.append((t, msg.phase, msg.cycle, msg.state))
    states, setpoints = np.array(sorted(states)), np.array(sorted(setpoints))
    phase = np.unwrap(setpoints[:, 1])
    full = sorted(
        {int(c) for c in setpoints[:, 2]}
        - {int(c) for c, state in setpoints[:, 2:4] if state != 2}  # RUNNING only
    )
    dx = []
    for k in full:
        t0, t1 = np.interp([2 * np.pi * k, 2 * np.pi * (k + 1)], phase, setpoints[:, 0])
        x0, x1 = np.interp([t0, t1], states[:, 0], states[:, 1])
        y0, y1 = np.interp([t0, t1], states[:, 0], states[:, 2])
        beta = np.interp(t0, states[:, 0], np.unwrap(states[:, 3]))
        dx.append(np.cos(beta) * (x1 - x0) + np.sin(beta) * (y1 - y0))
    return np.array(dx)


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
    # Ramp in, 3 cycles, ramp out: the 3 at full amplitude are used, the ramps shown (the
    # ramp out's end, 2 s before the session stops, may be missed on a loaded machine).
    assert summary['cycles_used'] == 3
    assert [c['reason'] for c in summary['cycles_excluded']] in (
        ['ramp in', 'ramp out'],
        ['ramp in'],
    )
    assert summary['run']['session'] == 'sim_3link'
    assert summary['run']['gait']['family'] == 'harmonic_3link'
    assert summary['run']['gait']['frequency_hz'] == pytest.approx(0.5)
    fitted = summary['fitted_delta']
    assert fitted['value'] == pytest.approx(POOL_DELTA, rel=0.1) and not fitted['at_bound']
    assert 0 < fitted['stderr'] < 0.01 and summary['warnings'] == []
    # The headline against an independent recomputation from the recorded states.
    dx = recomputed_full_amplitude_dx(run_dir / 'session.mcap')
    stats = summary['dx_per_cycle_m']
    assert stats['n'] == dx.size == 3
    assert stats['mean'] == pytest.approx(dx.mean(), rel=2e-3)
    assert stats['std'] == pytest.approx(dx.std(ddof=1), abs=3e-6)
    # The model node's own summaries agree with the report's cycles.
    assert summary['model_node']['usable'] == 3
    assert summary['model_node']['max_dx_difference_m'] < 1e-9
    with open(report.parent / 'cycles.csv') as f:
        rows = list(csv.DictReader(f))
    assert all(re.fullmatch(r'[a-z0-9_]+ \[[^\]]+\]', name) for name in rows[0]), list(rows[0])
    # Seconds from the session start (its first state or setpoint) to the ramp in's first
    # setpoint, however long the gait waited for its subscribers.
    start = gait_start(run_dir / 'session.mcap')
    assert float(rows[0]['start [s]']) == pytest.approx(start, abs=0.03)
    for r in (r for r in rows if r['usable [bool]'] == '1'):
        measured, fitted_dx = float(r['measured_dx [m]']), float(r['fitted_dx [m]'])
        assert fitted_dx == pytest.approx(measured, rel=0.02)
        assert float(r['delta1_dx [m]']) > 5 * measured > 0
    page = (report.parent / 'index.html').read_text()
    references = re.findall(r'(?:src|href)\s*=\s*["\']([^"\']*)', page)
    assert references and all(ref.startswith('data:image/png;base64,') for ref in references)
    assert 'url(' not in page and '@import' not in page


@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
def test_short_phase_sweep_against_the_model(tmp_path):
    out = tmp_path / 'sweep'
    result = sweep(
        str(CONFIG / 'session_sim_3link.yaml'),
        *('--from', '30', '--to', '150', '--step', '60', '--cycles', '2'),
        *('--set', FAST, '--out', str(out)),
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / 'sweep.json').read_text())
    assert (out / 'sweep.png').stat().st_size > 0
    assert [p['phase_deg'] for p in summary['points']] == [30.0, 90.0, 150.0]
    assert all(p['cycles'] == 2 for p in summary['points'])
    assert summary['fitted_delta']['value'] == pytest.approx(POOL_DELTA, rel=0.1)
    # The experiment follows the model at the fitted delta (the servos lag the gait a
    # little, so the executed path is not exactly the nominal one) and peaks where it does.
    swimmer = Swimmer.prototype_three_link(delta=summary['fitted_delta']['value'])
    for point in summary['points']:
        gait = ThreeLinkHarmonic(AMPLITUDE, math.radians(point['phase_deg']))
        nominal = net_motion(swimmer, gait)
        assert point['mean_m'] == pytest.approx(nominal.X, rel=0.15), point
        assert point['std_m'] < 0.2 * point['mean_m']
    top = summary['phase_of_max_measured']
    assert 60 < top['phase_deg'] < 120 and 0 < top['stderr_deg'] < 30
    assert 60 < summary['phase_of_max_model_fitted_deg'] < 100
    with open(out / 'sweep.csv') as f:
        rows = list(csv.DictReader(f))
    assert [float(r['phase [deg]']) for r in rows] == [30.0, 90.0, 150.0]
    assert all(re.fullmatch(r'[a-z_]+ \[[^\]]+\]', name) for name in rows[0])


def test_sweep_help_shows_what_it_does_and_the_defaults():
    result = sweep('--help', timeout=60)
    assert result.returncode == 0
    text = result.stdout
    assert text.count('usage:') == 1 and 'sweep.csv is rewritten after' in text
    for option, default in (('--from', '0'), ('--to', '180'), ('--step', '5'), ('--cycles', '3')):
        assert re.search(rf'{option} \S+\s+.*\(default {default}\)', text), option
    assert 'paper-3link' in text and 'paper-5link' in text and '--resume' in text


def test_a_sweep_returns_the_swimmer_to_the_pools_centre_between_points(tmp_path):
    # In the lab water (drag, servo and mocap errors), set down 45 cm from the centre facing
    # the far end (-x): the second point must start at the centre, along the pool the way the
    # swimmer faces (the simulated pool continues from session to session).
    out = tmp_path / 'sweep'
    start = [2.45, 0.70, math.pi + 0.1]
    result = sweep(
        str(CONFIG / 'session_sim_3link.yaml'),
        *('--from', '60', '--to', '120', '--step', '60', '--cycles', '1'),
        *('--set', 'hardware.sim.preset=lab', '--set', FAST),
        *('--set', f'hardware.sim.start_pose={start}'),
        '--return-to-centre',
        *('--out', str(out), '--no-progress'),
    )
    assert result.returncode == 0, result.stdout + result.stderr

    def poses(directory: Path) -> list[list[float]]:
        with (directory / 'truth.csv').open() as file:
            return [[float(r[k]) for k in ('x', 'y', 'beta')] for r in csv.DictReader(file)]

    first, leg = poses(out / 'phase_+060.00'), poses(out / 'return_001')
    second = poses(out / 'phase_+120.00')
    assert first[0] == pytest.approx(start, abs=1e-6)
    assert leg[0] == pytest.approx(first[-1], abs=1e-6) and second[0] == pytest.approx(leg[-1])
    assert math.dist(first[-1][:2], CENTRE) > 0.25  # the return has a way to go
    # Within the goal's 10 cm and 10 deg at the last boundary, plus what the ramp out moves
    # the base link.
    assert math.dist(second[0][:2], CENTRE) < 0.15
    assert abs(math.degrees(wrap(second[0][2] - math.pi))) < 15.0
    summary = json.loads((out / 'sweep.json').read_text())
    assert summary['returns_to_centre'] == [{'before_phase_deg': 120.0, 'reached': True}]
    # The lab's Motive flips links by half a turn for 0.2 s (longer than the 0.16 s after
    # which any yaw is plausible by rate): none is taken, by the joint limits (1.2 + 0.3 rad).
    flips = re.search(
        r'flipped_link_frames=(\d+)', (out / 'return_001/logs/sim_hardware.log').read_text()
    )
    assert int(flips.group(1)) > 20
    with open(out / 'return_001' / 'session.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        joints = np.array(
            [m.joint_angles for *_, m in reader.iter_decoded_messages(topics=['/swimmer/state'])]
        )
    assert np.nanmax(np.abs(joints)) < 1.5 and np.isfinite(joints).mean() > 0.9  # flipped: >2


def test_a_return_that_does_not_arrive_is_said_and_the_sweep_goes_on(tmp_path):
    # The perfect fluid moves the return gait 3 mm per cycle: one cycle cannot bring a
    # swimmer set down 40 cm from the centre back to it.
    out = tmp_path / 'sweep'
    start = [CENTRE[0] + 0.4, CENTRE[1], 0.0]
    result = sweep(
        str(CONFIG / 'session_sim_3link.yaml'),
        *('--from', '60', '--to', '120', '--step', '60', '--cycles', '1'),
        *('--set', FAST, '--set', f'hardware.sim.start_pose={start}'),
        *('--return-to-centre', '--return-cycles', '1'),
        *('--out', str(out), '--no-progress'),
    )
    assert result.returncode == 0, result.stdout + result.stderr
    said = [line for line in result.stderr.splitlines() if 'did not reach the centre' in line]
    assert said == [
        'sweep: the return before phase 120 deg did not reach the centre in 1 gait cycle(s) '
        f'({out / "return_001" / "logs"}); the point runs where the swimmer is'
    ]
    summary = json.loads((out / 'sweep.json').read_text())
    assert summary['returns_to_centre'] == [{'before_phase_deg': 120.0, 'reached': False}]
    # The second point is measured from where the return left the swimmer, still far out.
    with (out / 'phase_+120.00' / 'truth.csv').open() as file:
        second = next(csv.DictReader(file))
    assert math.dist((float(second['x']), float(second['y'])), CENTRE) > 0.3
    assert [p['phase_deg'] for p in summary['points']] == [60.0, 120.0]
    assert all(p['cycles'] == 1 for p in summary['points'])


def test_return_cycles_needs_the_return_and_a_positive_count():
    for options, error in (
        (('--return-cycles', '5'), '--return-cycles needs --return-to-centre'),
        (('--return-to-centre', '--return-cycles', '0'), 'need --return-cycles >= 1'),
    ):
        result = sweep(str(CONFIG / 'session_sim_3link.yaml'), *options, timeout=60)
        assert result.returncode == 2 and error in result.stderr, result.stderr
        assert 'Traceback' not in result.stderr
