"""Run folders are never shared: unique names, an exclusive claim, and a session that finds
its folder taken touches nothing in it (two runs with one --run-dir once ended with the
first run's recording renamed to .damaged and an empty file in its place)."""

import subprocess
import sys
from datetime import datetime
from pathlib import Path

import pytest

from swimmer_bringup.session.run_folder import (
    CLAIM_FILE,
    RunFolderTaken,
    claim_run_folder,
    run_folder_name,
)

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SAME_INSTANT = datetime(2026, 12, 25, 8, 30, 0, 123456)


def test_two_runs_started_in_the_same_millisecond_get_two_names():
    names = {run_folder_name('session_sim_3link', lambda: SAME_INSTANT) for _ in range(200)}
    assert len(names) == 200
    assert all(n.startswith('session_sim_3link-20261225-083000-123-') for n in names)
    earlier = run_folder_name('a', lambda: SAME_INSTANT, lambda: 'ffffff')
    later = run_folder_name('a', lambda: datetime(2026, 12, 25, 8, 30, 1), lambda: '000000')
    assert sorted([later, earlier]) == [earlier, later]  # sorted by their start


def test_a_folder_is_claimed_once_and_the_second_claim_is_refused(tmp_path):
    folder = tmp_path / 'runs' / 'same'
    claim_run_folder(folder, 'run-a')
    (folder / 'session.mcap').write_bytes(b"the first run's recording")
    with pytest.raises(RunFolderTaken, match='run folder of run run-a') as refused:
        claim_run_folder(folder, 'run-b')
    assert '\n' not in str(refused.value)
    assert (folder / CLAIM_FILE).read_text() == 'run-a\n'
    assert (folder / 'session.mcap').read_bytes() == b"the first run's recording"


def test_a_folder_with_files_of_no_run_is_refused_and_left_as_it_was(tmp_path):
    (tmp_path / 'notes.txt').write_text('mine')
    with pytest.raises(RunFolderTaken, match='not empty'):
        claim_run_folder(tmp_path, 'run-a')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['notes.txt']


def test_a_session_whose_run_folder_is_taken_starts_nothing_and_touches_nothing(tmp_path):
    folder = tmp_path / 'run'
    claim_run_folder(folder, 'session_sim_3link-1a2b3c')
    recording = folder / 'session.mcap'
    recording.write_bytes(b'\x89MCAP0\r\n' + b'x' * 1000)  # the other run's, half written
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    result = subprocess.run(
        [sys.executable, '-m', 'swimmer_bringup.session', str(CONFIG / 'session_sim_3link.yaml'),
         '--cycles', '1', '--run-dir', str(folder)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert result.returncode == 1, result.stdout + result.stderr
    failed = [line for line in result.stderr.splitlines() if 'FAILED' in line]
    assert len(failed) == 1 and 'run folder of run session_sim_3link-1a2b3c' in failed[0]
    assert 'Traceback' not in result.stderr
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # nothing renamed
