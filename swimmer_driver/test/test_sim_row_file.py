"""The simulated hardware's CSV writer on a disk that refuses: one report, no more rows,
nothing raised from the frame threads; and the rows it writes before that, flushed. Its
writers (the truth, the wire, the servos' history) on /dev/full: the same."""

import errno
import io
from pathlib import Path

import numpy as np
import pytest

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.sim.hardware import WireLog
from swimmer_driver.sim.pool import PoolState, TruthRecorder
from swimmer_driver.sim.row_file import RowFile
from swimmer_driver.sim.servos import ServoBank

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'


class FullDisk(io.StringIO):
    """A file whose disk fills after `room` characters: ENOSPC on the flush past it."""

    def __init__(self, room: int) -> None:
        super().__init__()
        self.room = room

    def flush(self) -> None:
        if self.tell() > self.room:
            raise OSError(errno.ENOSPC, 'No space left on device')

    def close(self) -> None:
        try:
            self.flush()  # what a buffered file does at close, and fails like it
        finally:
            super().close()  # closed all the same, as io's buffered files are


def test_rows_are_written_and_flushed_one_at_a_time(tmp_path):
    path = tmp_path / 'rows.csv'
    rows = RowFile(path, ['t', 'x'], lineterminator='\n')
    assert rows.write([0.5, 'a']) is True
    assert path.read_text() == 't,x\n0.5,a\n'  # flushed: a killed process keeps it
    rows.close()
    rows.close()  # idempotent


def test_a_full_disk_is_reported_once_and_the_later_rows_dropped():
    reports: list[tuple[Path, OSError]] = []
    disk = FullDisk(room=20)  # the header (5) and two rows (7 each)
    rows = RowFile(
        'truth.csv', ['t', 'x'], lambda p, e: reports.append((p, e)), opener=lambda p: disk
    )
    written = [rows.write([k, 'abc']) for k in range(10)]
    rows.close()
    assert written == [True, True] + [False] * 8
    assert len(reports) == 1
    path, error = reports[0]
    assert path == Path('truth.csv') and error.errno == errno.ENOSPC
    assert rows.error is error and rows.dropped == written.count(False) - 1
    assert disk.closed


def test_a_refusal_at_close_is_reported_too():
    reports = []
    disk = FullDisk(room=1000)
    rows = RowFile('wire.csv', ['t'], lambda p, e: reports.append(e), opener=lambda p: disk)
    rows.write(['x' * 2000])  # flushed past the room: refused there
    assert len(reports) == 1
    rows.close()
    assert len(reports) == 1


def test_without_a_handler_the_refusal_is_raised_to_the_writer():
    rows = RowFile('truth.csv', ['t'], opener=lambda p: FullDisk(room=3))  # the header only
    with pytest.raises(OSError) as refused:
        rows.write([1])
    assert refused.value.errno == errno.ENOSPC
    assert rows.write([2]) is False  # the file is over; later rows are dropped, not raised


FULL = Path('/dev/full')  # every flush: ENOSPC


@pytest.mark.skipif(not FULL.exists(), reason='no /dev/full on this system')
def test_the_simulated_hardwares_writers_on_a_full_disk_report_once_and_go_on():
    reports = []

    def refused(path, error):
        reports.append((path, error.errno))

    truth = TruthRecorder(FULL, ['joint_1', 'joint_2'], ['a', 'b', 'c'], on_error=refused)
    state = PoolState(1.0, np.zeros(3), np.zeros(2), np.zeros((3, 3)), ())
    for frame in range(5):
        truth.record(state, frame, frame / 100.0)
    truth.close()
    calibration = load_calibration(CONFIG / 'servos_3link.yaml')
    wire = WireLog(FULL, calibration, on_error=refused)
    frame = calibration.angles_to_channels([0.1, -0.1])
    for k in range(5):
        wire.record(frame, k / 100.0)
    wire.close()
    bank = ServoBank(('a', 'b'), history_csv=FULL, on_history_error=refused, clock=lambda: 0.0)
    for k in range(5):
        bank.command([0.1 * k, 0.0], t=k / 100.0)
    bank.close()
    assert reports == [(FULL, errno.ENOSPC)] * 3  # once each, nothing raised
    assert truth.file.dropped == 5 and wire.file.dropped == 5
