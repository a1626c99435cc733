"""The whole stack on simulated hardware: a session run by the session runner, recorded.

One 20 s simulated 3-link session is run once for the module (the expensive part); the
tests then check its recording: every topic of the session, the stack's data topics at
their rates with no message lost between publisher and file, every message decodable from
the schemas in the file alone, and the report made from it.
"""

import re
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
SESSION = INSTALL / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config' / (
    'session_sim_3link.yaml')
DURATION = 20.0          # s, as the issue asks
FREQUENCY = 0.5          # Hz: a faster gait than the paper's, so 20 s hold several cycles
PUBLISHED = re.compile(r'(\w+): published (\d+) messages on (\S+)')
RATES = {'/swimmer/joint_setpoints': 50.0, '/swimmer/servo_frames': 1 / 0.011,
         '/swimmer/state': 100.0}


@pytest.fixture(scope='module')
def session_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('session') / 'run'
    exe = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'
    result = subprocess.run(
        [str(exe), str(SESSION), '--duration', str(DURATION), '--run-dir', str(run_dir),
         '--set', f'gait.frequency={FREQUENCY}', '--set', 'gait.cycles=0', '--quiet'],
        capture_output=True, text=True, timeout=DURATION + 90)
    logs = {p.stem: p.read_text() for p in (run_dir / 'logs').glob('*.log')}
    assert result.returncode == 0, result.stdout + result.stderr + str(logs)
    return run_dir, logs


def read_all(path: Path):
    counts, decoded, schemas = Counter(), Counter(), {}
    times: dict[str, list[int]] = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            decoded[channel.topic] += ros_msg is not None
            schemas[channel.topic] = schema
            times.setdefault(channel.topic, []).append(message.publish_time)
    return summary, counts, decoded, schemas, times


def test_session_records_every_topic_with_no_loss(session_run):
    run_dir, logs = session_run
    summary, counts, decoded, schemas, times = read_all(run_dir / 'session.mcap')
    assert summary is not None and summary.statistics.message_count == sum(counts.values())
    expected_topics = {'/swimmer/joint_setpoints', '/swimmer/servo_frames', '/swimmer/state',
                       '/swimmer/prediction', '/swimmer/joint_states', '/diagnostics'}
    assert expected_topics <= set(counts), sorted(counts)
    assert counts == decoded   # every message decodes from the file's own schemas
    assert schemas['/swimmer/state'].encoding == 'ros2msg'
    assert 'MSG: swimmer_msgs/LinkPose' in schemas['/swimmer/state'].data.decode()
    published = {topic: int(n) for _, n, topic in PUBLISHED.findall('\n'.join(logs.values()))}
    for topic in RATES:
        assert topic in published, f'no publisher count for {topic} in the logs'
        assert counts[topic] == published[topic], topic
    for topic, rate in RATES.items():
        stamps = times[topic]
        span = (stamps[-1] - stamps[0]) * 1e-9
        assert (len(stamps) - 1) / span == pytest.approx(rate, rel=0.05), topic
        assert span > DURATION * 0.6


def test_report_from_the_session_recording(session_run, tmp_path):
    from swimmer_model.report import read_recording, write_report

    run_dir, _ = session_run
    summary = write_report(read_recording(run_dir / 'session.mcap'), tmp_path)
    for name in ('cycles.csv', 'cycle.png', 'path.png', 'report.png', 'summary.json',
                 'index.html'):
        assert (tmp_path / name).stat().st_size > 0, name
    assert summary['cycles'] >= 5
    # The simulated water's delta is 0.05: the fit recovers it, and delta = 1 overestimates.
    assert summary['delta_fit'] == pytest.approx(0.05, rel=0.1)
    assert summary['delta1_dx_mean_m'] > 1.2 * summary['measured_dx_mean_m'] > 0
