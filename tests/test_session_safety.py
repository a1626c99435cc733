"""Sessions as sealed units: isolated graphs, one setpoint source, the robot at neutral
whatever happens to the runner or the demo, and a loud, lossless end on resource faults.

"The wire" is what the simulated receiver decoded from the MULTI bytes it got (the session's
wire.csv, written by sim_hardware), never the driver's own echo.
"""

import csv
import json
import os
import re
import resource
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader

from swimmer_bringup.session.description import load
from swimmer_model.analysis.run import read_recording
from swimmer_model.analysis.run_analysis import analyse
from swimmer_model.recording.reader import recover as recover_entries
from swimmer_model.recording.recover import recover
from swimmer_model.supervisor_lines import GAIT_STARTED
from swimmer_model.supervisor_lines import statuses as said_by

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
CONFIG = INSTALL / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config'
SESSION_EXE = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'
SIM3, SIM5 = CONFIG / 'session_sim_3link.yaml', CONFIG / 'session_sim_5link.yaml'
INTRUDER = Path(__file__).with_name('session_intruder_peer.py')
FAST = 'gait.frequency=0.5'
POOL_DELTA = yaml.safe_load(SIM3.read_text())['session']['hardware']['sim']['pool_delta']
AMPLITUDE = yaml.safe_load(SIM3.read_text())['session']['gait']['amplitude']
NEUTRAL_TOLERANCE = 0.01  # [rad] a neutral frame decodes to 0 within the channel quantum
GONE_WITHIN = 1.0  # [s] after a stop signal, as the issue asks
START_TIMEOUT = 120.0  # s for a session's gait to start on a loaded machine
DOMAIN = re.compile(r'ROS_DOMAIN_ID=(\d+)')


def session(run_dir: Path, file: Path, *args: str, **popen) -> subprocess.Popen:
    return subprocess.Popen(
        [str(SESSION_EXE), str(file), '--run-dir', str(run_dir), '--quiet', *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def wait_for_gait(run_dir: Path, proc: subprocess.Popen) -> None:
    log = run_dir / 'logs' / 'gait_generator.log'
    deadline = time.monotonic() + START_TIMEOUT
    while not (log.exists() and 'gait_generator: status gait_started ' in log.read_text()):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, 'the gait never started'
        time.sleep(0.1)


def wire(run_dir: Path) -> np.ndarray:
    """The receiver's frames: rows of (t [s], joint angles [rad])."""
    with open(run_dir / 'wire.csv') as f:
        rows = list(csv.reader(f))[1:]
    return np.array([[float(v) for v in row] for row in rows if row])


def signal_and_time(proc: subprocess.Popen, sig: signal.Signals) -> float:
    """Send `sig` to the runner (or demo); seconds until every process it started ended."""
    children = psutil.Process(proc.pid).children(recursive=True)
    assert len(children) >= 6  # the simulated hardware and five nodes
    signalled = time.monotonic()
    proc.send_signal(sig)
    wait_gone(children, 30.0)
    return time.monotonic() - signalled


def wait_gone(processes: list[psutil.Process], timeout: float) -> None:
    """Until every process ended (a zombie has ended); at most timeout."""
    deadline = time.monotonic() + timeout
    while alive := [p for p in processes if _running(p)]:
        assert time.monotonic() < deadline, f'still running: {[p.name() for p in alive]}'
        time.sleep(0.01)


def _running(process: psutil.Process) -> bool:
    try:
        return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def topics_and_messages(path: Path) -> dict[str, list]:
    messages: dict[str, list] = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append(msg)
    return messages


def run_metadata(path: Path) -> dict[str, str]:
    with open(path, 'rb') as stream:
        return {m.name: m.metadata for m in make_reader(stream).iter_metadata()}['run']


# --- two sessions at once, and an outsider in one of them ------------------------------------


@pytest.fixture(scope='module')
def two_sessions(tmp_path_factory):
    base = tmp_path_factory.mktemp('two')
    dirs = {'3': base / 's3', '5': base / 's5'}
    procs = {
        k: session(dirs[k], f, '--cycles', '3', '--set', FAST)
        for k, f in (('3', SIM3), ('5', SIM5))
    }
    results = {k: p.communicate(timeout=240) for k, p in procs.items()}
    for k, p in procs.items():
        assert p.returncode == 0, results[k]
    return dirs, results


@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
def test_two_sessions_have_their_own_domain_and_record_only_their_robot(two_sessions):
    dirs, results = two_sessions
    domains = {k: int(DOMAIN.search(out).group(1)) for k, (out, _) in results.items()}
    assert domains['3'] != domains['5']
    for key, file, joints, other in (('3', SIM3, 2, SIM5), ('5', SIM5, 4, SIM3)):
        own, foreign = load(file).namespace, load(other).namespace
        recording = dirs[key] / 'session.mcap'
        messages = topics_and_messages(recording)
        assert not [t for t in messages if t.startswith(foreign + '/')], sorted(messages)
        states = messages[f'{own}/state']
        assert {len(s.joint_angles) for s in states} == {joints}
        run = run_metadata(recording)
        assert run['namespace'] == own and int(run['domain_id']) == domains[key]
        gait_ids = {s.gait_id for s in messages[f'{own}/joint_setpoints']} - {''}
        assert gait_ids == {
            f'{run["run_id"]}/{yaml.safe_load(file.read_text())["session"]["gait"]["family"]}-1'
        }
        assert run['robot'] == yaml.safe_load(load(file).robot.read_text())['robot']['name']
        # Per-cycle results as a lone run gives them: the fit finds the pool's delta.
        summary = analyse(read_recording(recording)).summary
        assert summary['fitted_delta']['value'] == pytest.approx(POOL_DELTA, rel=0.1), key
        assert summary['cycles_used'] >= 1


def intrude(proc: subprocess.Popen, first: str, domain: str, *args: str) -> dict:
    """Run the intruder peer in the session's domain while the session runs on to its end;
    what the intruder says it did (the session must still end well)."""
    intruder = subprocess.run(
        [sys.executable, str(INTRUDER), load(SIM3).namespace, *args],
        env={**os.environ, 'ROS_DOMAIN_ID': domain},
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert intruder.returncode == 0, intruder.stdout + intruder.stderr
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, first + out + err
    return json.loads(intruder.stdout.splitlines()[-1])


def refused_and_off_the_wire(answers: dict, run_dir: Path) -> None:
    """The intruder's disarm, stop and arm calls were refused, its 1.1 rad pose never reached
    the wire (the gait's amplitude bounds it) and the driver named it."""
    for call in ('disarm', 'stop', 'arm'):
        assert answers[call]['ok'] is False and 'refused' in answers[call]['message'], answers
    assert np.abs(wire(run_dir)[:, 1:]).max() <= AMPLITUDE + 0.02
    log = (run_dir / 'logs' / 'servo_driver.log').read_text()
    assert '/intruder publishes on ' in log


def test_an_outsider_in_the_same_domain_moves_nothing(tmp_path):
    run_dir = tmp_path / 'run'
    proc = session(run_dir, SIM3, '--cycles', '3', '--set', FAST)
    first = proc.stdout.readline()
    domain = DOMAIN.search(first)
    assert domain, first
    wait_for_gait(run_dir, proc)
    answers = intrude(proc, first, domain.group(1), '3.0')
    assert answers['sent'] > 100
    refused_and_off_the_wire(answers, run_dir)
    # The gait ran to its end (the outsider's stop was refused): ramp in, 3 cycles, ramp out.
    recording = run_dir / 'session.mcap'
    cycles = topics_and_messages(recording)[f'{load(SIM3).namespace}/cycles']
    assert len(cycles) >= 4
    # The report of that recording leaves the outsider's setpoints out.
    fitted = analyse(read_recording(recording)).summary['fitted_delta']['value']
    assert fitted == pytest.approx(POOL_DELTA, rel=0.1)


def test_an_outsider_with_the_sessions_gait_id_and_its_modulations_moves_nothing(tmp_path):
    """An intruder that copies the session's gait id and stamps its setpoints 0.4 s ahead
    (the session's own would then look out of order), and sends modulations (an offset of
    0.3 rad, a stop), in a session with allow_external_commands false: no frame follows it,
    the session's gait runs unchanged to its end."""
    run_dir = tmp_path / 'run'
    proc = session(run_dir, SIM3, '--cycles', '3', '--set', FAST)
    first = proc.stdout.readline()
    domain = DOMAIN.search(first)
    assert domain, first
    wait_for_gait(run_dir, proc)
    log = (run_dir / 'logs' / 'gait_generator.log').read_text()
    [gait_id] = said_by('gait_generator', log.splitlines(), GAIT_STARTED)
    assert stat.S_IMODE((run_dir / 'command.key').stat().st_mode) == 0o600
    answers = intrude(proc, first, domain.group(1), '4.0', gait_id)
    assert answers['sent'] > 100 and answers['modulations'] > 10, answers
    refused_and_off_the_wire(answers, run_dir)  # nor its 0.3 rad offset
    driver_log = (run_dir / 'logs' / 'servo_driver.log').read_text()
    assert driver_log.count('setpoint refused: not signed by the session') == 1
    gait_log = (run_dir / 'logs' / 'gait_generator.log').read_text()
    assert gait_log.count('modulation refused: not signed by the session') == 1
    assert 'stop from cycle' not in gait_log
    recording = run_dir / 'session.mcap'
    messages = topics_and_messages(recording)
    ns = load(SIM3).namespace
    # Every setpoint of the session's (the intruder's hold its pose) kept the gait's offset.
    own = [m for m in messages[f'{ns}/joint_setpoints'] if list(m.position) != [1.1, -1.1]]
    assert own and {m.gait.offset for m in own if m.gait_id} == {0.0}
    assert all(len(m.tag) == 32 for m in own)
    # The driver took every one of the session's setpoints: none out of order.
    statuses = [
        s for d in messages['/diagnostics'] for s in d.status if f'{ns}/servo_driver' in s.name
    ]
    counts = {v.key: v.value for v in statuses[-1].values}
    assert counts['drops_out_of_order'] == '0' and int(counts['drops_unsigned']) > 50, counts
    # The gait ran to its end (the outsider's stops were refused): ramp in, 3 cycles, ramp out.
    assert len(messages[f'{ns}/cycles']) >= 4
    # (The report cannot tell these copies from the session's setpoints: it reads the gait
    # ids, not the tags; the outsider of the test above uses a gait id of its own.)


# --- signals to the runner and to the demo ----------------------------------------------------


def check_stopped_cleanly(run_dir: Path, recorded_neutral: bool = True) -> None:
    """Neutral on the wire at the end; the recording complete (or repaired) and, after an
    orderly stop, holding the driver's neutral frames (after SIGKILL every process stops at
    once, and the recorder may close before them)."""
    frames = wire(run_dir)
    assert np.abs(frames[-5:, 1:]).max() < NEUTRAL_TOLERANCE, frames[-5:]
    assert np.abs(frames[:, 1:]).max() > 0.3  # it was moving when stopped
    path = run_dir / 'session.mcap'
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    if summary is None:  # left by a recorder that died: repaired
        recover(path)
    with RosbagsReader(path) as bag:
        assert bag.message_count > 500
    ns = load(SIM3).namespace
    recorded = topics_and_messages(path)[f'{ns}/servo_frames']
    if recorded_neutral:
        assert max(abs(a) for a in recorded[-1].commanded) < NEUTRAL_TOLERANCE


@pytest.mark.parametrize(
    'sig', [signal.SIGKILL, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name
)
def test_runner_signals_end_every_process_at_neutral(tmp_path, sig):
    run_dir = tmp_path / 'run'
    proc = session(run_dir, SIM3, '--set', FAST, '--set', 'gait.cycles=0')
    wait_for_gait(run_dir, proc)
    time.sleep(1.5)  # mid-gait
    took = signal_and_time(proc, sig)
    out, err = proc.communicate(timeout=60)
    print(f'{sig.name}: every process of the session gone {took:.2f} s after the signal')
    assert took <= GONE_WITHIN
    assert 'Traceback' not in out + err
    if sig != signal.SIGKILL:
        assert proc.returncode == 0 and f'done (stopped by {sig.name})' in out, out + err
    check_stopped_cleanly(run_dir, recorded_neutral=sig != signal.SIGKILL)


@pytest.mark.parametrize(
    'sig', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name
)
def test_demo_signals_write_the_report_and_exit_128_plus_the_signal(tmp_path, sig):
    proc = subprocess.Popen(
        [sys.executable, '-m', 'swimmer_bringup.experiments.demo', '--cycles', '50']
        + ['--set', FAST, '--runs', str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + START_TIMEOUT
    while not list(tmp_path.glob('*/logs/gait_generator.log')):
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.1)
    run_dir = next(tmp_path.glob('*'))
    wait_for_gait(run_dir, proc)
    wait_for_recorded_cycles(run_dir / 'session.mcap', 2)
    took = signal_and_time(proc, sig)
    out, err = proc.communicate(timeout=120)
    print(f'demo {sig.name}: session gone in {took:.2f} s; exit {proc.returncode}')
    assert took <= GONE_WITHIN
    assert proc.returncode == 128 + sig, out + err
    assert 'Traceback' not in out + err
    assert f'stopped by {sig.name}' in out and 'demo: report' in out, out + err
    summary = json.loads((run_dir / 'report' / 'summary.json').read_text())
    assert summary['cycles_used'] >= 1
    check_stopped_cleanly(run_dir)


def wait_for_recorded_cycles(path: Path, count: int) -> None:
    """Until the growing recording holds `count` cycle summaries (the chunks closed so far)."""
    deadline = time.monotonic() + START_TIMEOUT
    while sum(c.topic.endswith('/cycles') for _, c, _ in recover_entries(path)) < count:
        assert time.monotonic() < deadline, f'fewer than {count} cycles recorded'
        time.sleep(0.5)


# --- resource faults ---------------------------------------------------------------------------


def test_an_unwritable_run_folder_is_refused_before_anything_starts(tmp_path):
    blocker = tmp_path / 'not_a_folder'
    blocker.write_text('a file where the run folder should go')
    run_dir = blocker / 'run'
    proc = session(run_dir, SIM3)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2  # checked with the session's arguments, before anything runs
    assert err.strip().splitlines() == [err.strip()]  # one line
    assert str(blocker) in err and 'Traceback' not in out + err
    assert 'ROS_DOMAIN_ID' not in out  # nothing was started
    demo = subprocess.run(
        [sys.executable, '-m', 'swimmer_bringup.experiments.demo', '--runs', str(blocker)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert demo.returncode == 2 and str(blocker) in demo.stderr
    assert 'Traceback' not in demo.stdout + demo.stderr


def small_tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    mounted = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)], capture_output=True
    )
    return mounted.returncode == 0


def test_a_nearly_full_run_folder_is_refused_before_the_robot_moves(tmp_path):
    disk = tmp_path / 'disk'
    if not small_tmpfs(disk, '4m'):
        pytest.skip('mounting a tmpfs needs privileges this machine does not give')
    try:
        proc = session(disk / 'run', SIM3)
        out, err = proc.communicate(timeout=60)
    finally:
        subprocess.run(['umount', str(disk)], check=True)
    assert proc.returncode == 1 and 'MB free' in err and str(disk) in err, out + err
    assert 'ROS_DOMAIN_ID' not in out


FILE_LIMIT = 400_000  # bytes: the recording outgrows it a few seconds into the gait


def limit_file_size() -> None:
    """In the runner (and so every child): writes past FILE_LIMIT fail as on a full disk
    (EFBIG; Python ignores SIGXFSZ)."""
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT, FILE_LIMIT))


def test_a_disk_that_fills_mid_session_stops_it_at_once_at_neutral(tmp_path):
    run_dir = tmp_path / 'run'
    proc = session(
        run_dir, SIM3, '--set', FAST, '--set', 'gait.cycles=0', preexec_fn=limit_file_size
    )
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 1, out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'FAILED' in lines[0], err
    assert f'{run_dir / "session.mcap"}: File too large' in lines[0]
    assert 'Traceback' not in out + err
    assert 'Traceback' not in (run_dir / 'logs' / 'recorder.log').read_text()
    frames = wire(run_dir)
    assert np.abs(frames[-5:, 1:]).max() < NEUTRAL_TOLERANCE
    assert np.abs(frames[:, 1:]).max() > 0.3  # the gait had started
    # What the recorder had written is recovered into a file rosbags opens.
    repaired = recover(run_dir / 'session.mcap', tmp_path / 'repaired.mcap')
    with RosbagsReader(repaired.path) as bag:
        assert bag.message_count == repaired.messages > 1000
