"""The whole stack on simulated hardware: a session run by the session runner, recorded.

One 20 s simulated 3-link session is run once for the module (the expensive part); the
tests then check its recording: every topic of the session, the stack's data topics at
their rates with no message lost between publisher and file, every message decodable from
the schemas in the file alone, and the report made from it.
"""

import math
import re
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from swimmer_msgs.msg import JointSetpoints

from swimmer_bringup.session.description import load

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
CONFIG = INSTALL / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config'
SESSION = CONFIG / 'session_sim_3link.yaml'
DURATION = 20.0  # s, as the issue asks
FREQUENCY = 0.5  # Hz: a faster gait than the paper's, so 20 s hold several cycles
SIM = yaml.safe_load(SESSION.read_text())['session']
POOL_DELTA = SIM['hardware']['sim']['pool_delta']  # the simulated water's
MODEL_DELTA = SIM['nodes']['model']['delta']  # the model node's in this session
NS = load(SESSION).namespace  # every topic of the session lives under the robot's namespace
PUBLISHED = re.compile(r'(\w+): published (\d+) messages on (\S+)')
JOINED = re.compile(r'\[(\d+\.\d+)\] \[[\w.]*recorder\]: recording (\S+) ')  # ROS time
MAX_STAMP_LAG = 0.1  # [s] a state's stamp (the exposure) before its send, with margin
GAIT_START = re.compile(r'\[(\d+\.\d+)\] \[[\w.]*gait_generator\]: started ')  # its ROS time
RATES = {
    f'{NS}/joint_setpoints': 50.0,
    f'{NS}/servo_frames': 1 / 0.011,
    f'{NS}/state': 100.0,
}


@pytest.fixture(scope='module')
def session_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('session') / 'run'
    exe = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'
    result = subprocess.run(
        [
            str(exe),
            str(SESSION),
            '--duration',
            str(DURATION),
            '--run-dir',
            str(run_dir),
            '--set',
            f'gait.frequency={FREQUENCY}',
            '--set',
            'gait.cycles=0',
            '--quiet',
        ],
        capture_output=True,
        text=True,
        timeout=DURATION + 90,
    )
    logs = {p.stem: p.read_text() for p in (run_dir / 'logs').glob('*.log')}
    assert result.returncode == 0, result.stdout + result.stderr + str(logs)
    return run_dir, logs


def read_all(path: Path):
    counts, decoded, schemas = Counter(), Counter(), {}
    times: dict[str, list[int]] = {}
    log_times: dict[str, list[int]] = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            decoded[channel.topic] += ros_msg is not None
            schemas[channel.topic] = schema
            times.setdefault(channel.topic, []).append(message.publish_time)
            log_times.setdefault(channel.topic, []).append(message.log_time)
    return summary, counts, decoded, schemas, times, log_times


@pytest.mark.flaky(reruns=2)  # counts and rates at shutdown: fail only under load
def test_session_records_every_topic_with_no_loss(session_run):
    run_dir, logs = session_run
    summary, counts, decoded, schemas, times, log_times = read_all(run_dir / 'session.mcap')
    assert summary is not None and summary.statistics.message_count == sum(counts.values())
    expected_topics = {
        f'{NS}/joint_setpoints',
        f'{NS}/servo_frames',
        f'{NS}/state',
        f'{NS}/prediction',
        f'{NS}/joint_states',
        '/diagnostics',
    }
    assert expected_topics <= set(counts), sorted(counts)
    assert counts == decoded  # every message decodes from the file's own schemas
    assert schemas[f'{NS}/state'].encoding == 'ros2msg'
    assert 'MSG: swimmer_msgs/LinkPose' in schemas[f'{NS}/state'].data.decode()
    published = {topic: int(n) for _, n, topic in PUBLISHED.findall('\n'.join(logs.values()))}
    for topic in RATES:
        assert topic in published, f'no publisher count for {topic} in the logs'
        # Volatile data: what was published before the recorder matched is not in the file;
        # nothing after it is lost.
        assert published[topic] - counts[topic] >= 0, topic
    # The gait waits for the recorder: only idle setpoints can precede its match, so the file
    # holds the gait whole, from its first setpoint (ramp-in, within one tick of phase 0).
    setpoints = recorded(run_dir / 'session.mcap', f'{NS}/joint_setpoints')
    first = next(s for s in setpoints if s.state != JointSetpoints.STATE_IDLE)
    assert first.state == JointSetpoints.STATE_RAMP_IN and first.cycle == 0
    assert first.phase <= 1.5 * 2 * math.pi * FREQUENCY / RATES[f'{NS}/joint_setpoints']
    joined = {t: float(at) for at, t in JOINED.findall(logs['recorder'])}
    frames = recorded(run_dir / 'session.mcap', f'{NS}/servo_frames')
    sequences = [f.sequence for f in frames]
    assert sequences == list(range(sequences[0], published[f'{NS}/servo_frames'] + 1))
    for topic, rate in RATES.items():
        stamps = times[topic]
        span = (stamps[-1] - stamps[0]) * 1e-9
        assert (len(stamps) - 1) / span == pytest.approx(rate, rel=0.05), topic
        assert span > DURATION * 0.6
        # No history replayed at the join (volatile): the first message recorded was sent
        # after the recorder subscribed (a stamp is at most a mocap latency before its send).
        assert stamps[0] * 1e-9 > joined[topic] - MAX_STAMP_LAG, topic
        # Received as sent: once the first match has settled (DDS may repair the first few
        # hundred ms in one burst), the rate from log (receipt) times is the rate from stamps.
        settled = [i for i, t in enumerate(log_times[topic]) if t > log_times[topic][0] + 1e9]
        logged = [log_times[topic][i] for i in settled]
        sent = [stamps[i] for i in settled]
        log_rate = (len(logged) - 1) / ((logged[-1] - logged[0]) * 1e-9)
        assert log_rate == pytest.approx((len(sent) - 1) / ((sent[-1] - sent[0]) * 1e-9), rel=0.01)


def test_recording_carries_the_session_as_run_and_the_robot(session_run):
    run_dir, _ = session_run
    with open(run_dir / 'session.mcap', 'rb') as stream:
        metadata = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    session = yaml.safe_load(metadata['session']['yaml'])['session']
    assert session['gait']['frequency'] == FREQUENCY  # the override, as run
    assert session['hardware']['sim']['pool_delta'] == POOL_DELTA
    robot = yaml.safe_load(metadata['robot']['yaml'])['robot']
    assert [link['a'] for link in robot['links']] == [0.15] * 3


def test_report_from_the_session_recording(session_run, tmp_path):
    from swimmer_model.analysis.report import write_report
    from swimmer_model.analysis.run import read_recording

    run_dir, _ = session_run
    summary = write_report(read_recording(run_dir / 'session.mcap'), tmp_path)
    for name in ('cycles.csv', 'cycle.png', 'path.png', 'report.png', 'summary.json', 'index.html'):
        assert (tmp_path / name).stat().st_size > 0, name
    assert summary['cycles_used'] >= 3
    # The fit recovers the simulated water's delta, and delta = 1 overestimates.
    assert summary['fitted_delta']['value'] == pytest.approx(POOL_DELTA, rel=0.1)
    delta1 = summary['model_delta1']['dx_per_cycle_m']['mean']
    assert delta1 > 1.2 * summary['dx_per_cycle_m']['mean'] > 0


def recorded(path: Path, topic: str) -> list:
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [msg for _, _, _, msg in reader.iter_decoded_messages(topics=[topic])]


def test_replay_into_a_fresh_model_node_reproduces_the_predictions(
    session_run, spawn, tmp_path, ros_probe
):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from swimmer_msgs.msg import ModelPrediction

    run_dir, _ = session_run
    mcap = run_dir / 'session.mcap'
    params = tmp_path / 'params.yaml'
    params.write_text(
        yaml.safe_dump(
            {
                f'{NS}/model': {
                    'ros__parameters': {
                        'robot_config': str(CONFIG / 'robot_3link.yaml'),
                        'delta': MODEL_DELTA,
                    }
                },
                'replay': {
                    'ros__parameters': {
                        'file': str(mcap),
                        'rate': 4.0,
                        'wait_for_subscribers': 1,
                        'topics': [f'{NS}/state', f'{NS}/joint_setpoints'],
                    }
                },
            }
        )
    )
    received = ros_probe.collect(
        ModelPrediction,
        '/replayed/prediction',
        QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE),
    )
    spawn(
        str(INSTALL / 'swimmer_model' / 'lib' / 'swimmer_model' / 'model'),
        '--ros-args',
        '--params-file',
        str(params),
        '-r',
        f'__ns:={NS}',
        '-r',
        f'{NS}/prediction:=/replayed/prediction',
        '-r',
        f'{NS}/cycles:=/replayed/cycles',
        '-r',
        f'{NS}/outlines:=/replayed/o',
    )
    ros_probe.wait_until(  # matched before anything is predicted
        lambda: ros_probe.matched_publishers('/replayed/prediction'),
        'the model node to match the collector',
        30,
    )
    replay = spawn(
        str(INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'replay'),
        '--ros-args',
        '--params-file',
        str(params),
    )
    ros_probe.wait_until(lambda: replay.poll() is not None, 'the replay to end', DURATION + 60)
    assert replay.returncode == 0, replay.stdout.read()
    quiet_until = time.monotonic() + 2.0
    while time.monotonic() < quiet_until:
        before = len(received)
        time.sleep(0.1)
        if len(received) != before:
            quiet_until = time.monotonic() + 2.0

    def by_stamp(messages):
        return {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in messages}

    # The live model also had the idle setpoints published before the recorder matched, so
    # it predicted the resting swimmer before the first recorded setpoint: a replay cannot.
    # From that setpoint on, all match but the live model's last states, which waited for a
    # setpoint that never came.
    first = recorded(mcap, f'{NS}/joint_setpoints')[0].header.stamp
    live = {
        stamp: m
        for stamp, m in by_stamp(recorded(mcap, f'{NS}/prediction')).items()
        if stamp >= (first.sec, first.nanosec)
    }
    again = by_stamp(received)
    common = sorted(set(live) & set(again))
    # (the gait waits seconds for the recorder, and the duration counts from the nodes up)
    assert len(common) >= len(live) - 25 and len(common) > 0.75 * DURATION * 100

    def poses(m):
        return (m.predicted.x, m.predicted.y, m.predicted_open_loop.x, m.predicted_open_loop.y)

    # Where the live model had no prediction (NaN: before the first valid state, after a gap
    # too long to bridge) the replayed one has none either; elsewhere they agree.
    assert all(
        [math.isnan(v) for v in poses(live[k])] == [math.isnan(v) for v in poses(again[k])]
        for k in common
    )
    assert all(live[k].predicted_valid == again[k].predicted_valid for k in common)
    worst = max(
        abs(a - b)
        for k in common
        for a, b in zip(poses(live[k]), poses(again[k]), strict=True)
        if not math.isnan(a)
    )
    assert worst < 1e-6
    assert [live[k].cycle for k in common] == [again[k].cycle for k in common]


def test_model_node_cycles_match_the_pool_when_delta_is_the_pools(session_run):
    run_dir, _ = session_run
    cycles = recorded(run_dir / 'session.mcap', f'{NS}/cycles')
    full = [c for c in cycles if c.usable]  # after the one-cycle ramp in, with mocap at both ends
    assert len(full) >= 5 and all(c.excluded == '' and c.prediction_valid for c in full)
    assert {c.excluded for c in cycles if not c.usable} >= {'ramp in'}
    for c in full:
        assert MODEL_DELTA == POOL_DELTA and c.delta == pytest.approx(MODEL_DELTA)
        assert c.invalid_samples <= 2
        assert c.predicted_dx == pytest.approx(c.measured_dx, rel=0.02), c.cycle
        assert abs(c.predicted_dyaw - c.measured_dyaw) < 1e-3


@pytest.mark.flaky(reruns=2)  # counts and rates at shutdown: fail only under load
def test_ctrl_c_mid_session_stops_everything_and_leaves_a_complete_file(tmp_path):
    import signal

    run_dir = tmp_path / 'run'
    exe = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'
    proc = subprocess.Popen(
        [str(exe), str(SESSION), '--run-dir', str(run_dir), '--quiet'],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 60
    while (
        not (run_dir / 'logs' / 'gait_generator.log').exists()
        or 'ready' not in (run_dir / 'logs' / 'gait_generator.log').read_text()
    ):
        assert time.monotonic() < deadline and proc.poll() is None, proc.stdout.read()
        time.sleep(0.2)
    time.sleep(3.0)  # mid-session: the gait is running
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    logs = {p.stem: p.read_text() for p in (run_dir / 'logs').glob('*.log')}
    # Stopped in order, the driver sending neutral frames before it closed the port.
    assert 'servo_driver: published' in logs['servo_driver']
    assert 'recorder: recorded' in logs['recorder']
    summary, counts, decoded, _, _, _ = read_all(run_dir / 'session.mcap')
    assert summary is not None and summary.chunk_indexes
    assert summary.statistics.message_count == sum(counts.values()) == sum(decoded.values())
    published = {topic: int(n) for _, n, topic in PUBLISHED.findall('\n'.join(logs.values()))}
    assert published[f'{NS}/state'] - counts[f'{NS}/state'] >= 0 and counts[f'{NS}/state'] > 200
    # The states missing are those before the recorder matched, which the gait waited for.
    states = recorded(run_dir / 'session.mcap', f'{NS}/state')
    first = states[0].header.stamp.sec + states[0].header.stamp.nanosec * 1e-9
    assert first < float(GAIT_START.search(logs['gait_generator']).group(1))
