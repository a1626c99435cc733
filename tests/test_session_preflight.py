"""The session runner's preflight option: checks against the session's own (simulated)
hardware before any node starts; a failed check stops the session, a passed one is in the
recording's metadata."""

import subprocess
from pathlib import Path

import yaml
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
CONFIG = INSTALL / 'swimmer_bringup' / 'share' / 'swimmer_bringup' / 'config'
SESSION = CONFIG / 'session_sim_3link.yaml'
EXE = INSTALL / 'swimmer_bringup' / 'lib' / 'swimmer_bringup' / 'session'


def session(run_dir: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(EXE), str(SESSION), '--run-dir', str(run_dir), '--quiet', *args],
        capture_output=True,
        text=True,
        timeout=150,
    )


def test_preflight_first_then_the_session_records_its_results(tmp_path):
    run_dir = tmp_path / 'run'
    result = session(run_dir, '--preflight', '--duration', '3')
    assert result.returncode == 0, result.stdout + result.stderr
    assert '[preflight] ok   joints' in result.stdout
    with open(run_dir / 'session.mcap', 'rb') as stream:
        metadata = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    checks = yaml.safe_load(metadata['preflight']['yaml'])['preflight']
    assert [c['check'] for c in checks] == [
        'serial',
        'natnet',
        'rigid bodies',
        'up axis',
        'outline',
        'joints',
    ]
    assert all(c['ok'] for c in checks)
    assert checks[1]['figures']['rate'] > 90.0


def test_a_failed_preflight_stops_the_session_before_any_node(tmp_path):
    run_dir = tmp_path / 'run'
    result = session(
        run_dir,
        '--set',
        'preflight.run_first=true',
        '--set',
        'hardware.sim.rig.servos.joint_2={channel: 1, neutral: 1024, counts_per_rad: 587, '
        'sign: -1}',
    )
    assert result.returncode == 1
    assert 'session: FAILED: preflight: joints: joint_2 moved -0.' in result.stderr
    assert 'Traceback' not in result.stdout + result.stderr
    assert sorted(p.stem for p in (run_dir / 'logs').glob('*.log')) == ['sim_hardware']
    assert not (run_dir / 'session.mcap').exists()
