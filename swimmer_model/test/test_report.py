"""The run report on a short synthetic recording (the 3-link's paper gait through the model,
written the way the recorder writes: real CDR, the robot and session metadata): its files,
its numbers against a recomputation from the recorded poses, and the page showing the header,
each number and each symbol once beside the plot-only figures."""

import base64
import csv
import html
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from swimmer_msgs.msg import JointSetpoints, SteeringStatus, SwimmerState

from swimmer_model.analysis import report
from swimmer_model.analysis.report_text import SYMBOLS, header_text, summary_rows, summary_text
from swimmer_model.analysis.run import ReportError, read_recording
from swimmer_model.analysis.run_analysis import json_ready
from swimmer_model.gaits.families import AmplitudeRamp, ThreeLinkHarmonic
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import predict_history
from swimmer_model.recording.message_schemas import MessageDefinitions
from swimmer_model.recording.writer import RecordingWriter, WriterOptions

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
FREQUENCY = 0.5  # [Hz]
RATE = 100.0  # [Hz] states
TICK = 0.02  # [s] setpoints
HOLD = 6  # full-amplitude cycles, between a ramp-in and a ramp-out cycle
DELTA = 0.05
EPOCH = 1_800_000_000.0  # [s]
FIGURES = ('cycle.png', 'joints.png', 'path.png', 'steering.png')  # plot-only, in the page
WAYPOINT = (2.5, 0.755)  # [m] the steering's goal, at every cycle start


def _stamp(t: float) -> Time:
    sec = int(EPOCH + t)
    return Time(sec=sec, nanosec=min(int(round((EPOCH + t - sec) * 1e9)), 999_999_999))


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """The recording and the true poses of its states (times, poses); the steering node's
    decision at every cycle start aims at WAYPOINT."""
    path = tmp_path_factory.mktemp('run') / 'session.mcap'
    swimmer = Swimmer.prototype_three_link(delta=DELTA)
    gait = AmplitudeRamp(
        ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY), 1, hold_cycles=HOLD
    )
    t = np.arange(0.0, (HOLD + 2) / FREQUENCY, 1 / RATE)
    theta, rate = gait.theta(t), gait.theta_dot(t)
    pose = predict_history(swimmer, t, theta, rate, pose0=(2.0, 0.755, 0.0)).pose
    files = {'robot': CONFIG / 'robot_3link.yaml', 'session': CONFIG / 'session_sim_3link.yaml'}
    metadata = {k: {'path': str(f), 'yaml': f.read_text()} for k, f in files.items()}
    writer = RecordingWriter(path, WriterOptions(), metadata)
    definitions = MessageDefinitions()
    states = writer.add_topic('/swimmer/state', definitions.get('swimmer_msgs/msg/SwimmerState'))
    setpoints = writer.add_topic(
        '/swimmer/joint_setpoints', definitions.get('swimmer_msgs/msg/JointSetpoints')
    )
    steering = writer.add_topic(
        '/swimmer/steering', definitions.get('swimmer_msgs/msg/SteeringStatus')
    )
    messages = []
    for k in range(HOLD + 2):
        x, y, beta = pose[int(round(k / FREQUENCY * RATE))]
        msg = SteeringStatus(
            cycle=k, goal='{waypoints: [[2.5, 0.755]]}', mode='waypoint 1', target=WAYPOINT
        )
        msg.pose.x, msg.pose.y, msg.pose.theta = float(x), float(y), float(beta)
        msg.header.stamp = _stamp(k / FREQUENCY)
        messages.append((k / FREQUENCY, steering, msg))
    for tick in np.arange(0.0, t[-1], TICK):
        s = 2 * math.pi * FREQUENCY * tick
        cycle = int(s // (2 * math.pi))
        msg = JointSetpoints(
            name=['joint_1', 'joint_2'],
            position=gait.theta(tick).tolist(),
            velocity=gait.theta_dot(tick).tolist(),
            phase=float(s % (2 * math.pi)),
            cycle=cycle,
            gait_id='harmonic_3link-1',
            state=1 if cycle < 1 else 3 if cycle > HOLD else 2,
        )
        msg.gait.amplitude, msg.gait.phase, msg.gait.frequency = 0.78, 0.25, FREQUENCY
        msg.header.stamp = _stamp(tick)
        messages.append((tick, setpoints, msg))
    for i in range(t.size):
        msg = SwimmerState(
            frame_number=i,
            valid=True,
            joint_names=['joint_1', 'joint_2'],
            joint_angles=theta[i].tolist(),
            joint_rates=rate[i].tolist(),
        )
        msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta = map(float, pose[i])
        msg.header.stamp = _stamp(t[i])
        messages.append((t[i], states, msg))
    for when, channel, msg in sorted(messages, key=lambda m: m[0]):
        ns = int((EPOCH + when) * 1e9)
        writer.write(channel, ns, ns, serialize_message(msg))
    writer.close()
    return path, t, pose


@pytest.fixture(scope='module')
def written(recorded, tmp_path_factory):
    out = tmp_path_factory.mktemp('report')
    return report.write_report(read_recording(recorded[0]), out), out


def test_the_report_writes_every_file_and_the_summary_it_returns(written):
    summary, out = written
    for name in ('cycles.csv', 'report.png', 'summary.json', 'index.html', *FIGURES):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / 'summary.json').read_text()) == json_ready(summary)


def test_the_numbers_against_the_recorded_poses(recorded, written):
    _, t, pose = recorded
    summary, out = written
    # The cycles start at phase 0: every 1 / FREQUENCY s, on a state.
    at = pose[np.rint(np.arange(HOLD + 2) / FREQUENCY * RATE).astype(int)]
    step = at[2 : HOLD + 2, :2] - at[1 : HOLD + 1, :2]
    yaw = at[1 : HOLD + 1, 2]
    dx = np.cos(yaw) * step[:, 0] + np.sin(yaw) * step[:, 1]
    assert summary['cycles_used'] == HOLD
    assert [c['reason'] for c in summary['cycles_excluded']] == ['ramp in']
    stats = summary['dx_per_cycle_m']
    assert stats['n'] == HOLD and stats['mean'] == pytest.approx(dx.mean(), rel=1e-6)
    assert stats['std'] == pytest.approx(dx.std(ddof=1), abs=1e-9)
    assert summary['fitted_delta']['value'] == pytest.approx(DELTA, rel=1e-4)
    assert summary['run']['gait']['frequency_hz'] == FREQUENCY
    assert summary['samples']['received'] == t.size and summary['samples']['invalid'] == 0
    assert summary['samples']['period_s'] == pytest.approx(1 / RATE, rel=1e-5)
    with open(out / 'cycles.csv') as f:
        rows = list(csv.DictReader(f))
    assert all(re.fullmatch(r'[a-z0-9_]+ \[[^\]]+\]', name) for name in rows[0]), list(rows[0])
    assert len(rows) == summary['cycles_total']
    usable = [r for r in rows if r['usable [bool]'] == '1']
    assert [float(r['measured_dx [m]']) for r in usable] == pytest.approx(dx, rel=1e-6)
    assert float(rows[0]['start [s]']) == pytest.approx(0.0, abs=1e-9)


def test_the_page_shows_the_header_each_number_and_each_symbol_once(written):
    summary, out = written
    page = (out / 'index.html').read_text()
    assert page.count(html.escape(header_text(summary))) == 1
    for quantity, value in summary_rows(summary):
        row = f'<tr><th>{html.escape(quantity)}</th><td>{html.escape(value)}</td></tr>'
        assert page.count(row) == 1, row
    assert html.escape(summary_text(summary)) not in page  # the numbers not twice
    for name, meaning in SYMBOLS:
        assert page.count(html.escape(meaning)) == 1, name
    # The figures are the plot-only files (report.png has the text drawn in: not shown).
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert [base64.b64decode(data) for data in images] == [
        (out / name).read_bytes() for name in FIGURES
    ]
    references = re.findall(r'(?:src|href)\s*=\s*["\']([^"\']*)', page)
    assert all(ref.startswith('data:image/png;base64,') for ref in references)


def test_the_command_prints_the_numbers_and_says_why_it_cannot(recorded, tmp_path, capsys):
    assert report.main([str(recorded[0]), '--out', str(tmp_path / 'out')]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert printed.startswith(summary_text(summary) + '\n')
    assert report.main([str(tmp_path / 'none.mcap'), '--out', str(tmp_path / 'x')]) == 1
    assert capsys.readouterr().err.startswith('report: cannot read the recording')
    with pytest.raises(ReportError, match='cannot read the recording'):
        read_recording(tmp_path / 'none.mcap')
