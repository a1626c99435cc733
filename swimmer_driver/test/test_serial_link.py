"""Serial link through a real pty and a socket:// server on 127.0.0.1 that go away and return.

I/O is real; the link's clock is passed explicitly (`now=`) so backoff times are exact.
"""

import os
import socket
import time
import tty

import pytest

from swimmer_driver.servo.multi import MultiFrame, encode_frame
from swimmer_driver.servo.serial_link import FrameScheduler, SerialLink

FRAMES = [encode_frame(MultiFrame(tuple(200 + 50 * i + c for c in range(16)))) for i in range(6)]
IO_TIMEOUT = 2.0


def read_exactly(fd: int, size: int) -> bytes:
    deadline = time.monotonic() + IO_TIMEOUT
    data = b''
    while len(data) < size and time.monotonic() < deadline:
        try:
            data += os.read(fd, size - len(data))
        except BlockingIOError:
            time.sleep(0.001)
    return data


def recv_exactly(conn: socket.socket, size: int) -> bytes:
    conn.settimeout(IO_TIMEOUT)
    data = b''
    while len(data) < size:
        chunk = conn.recv(size - len(data))
        if not chunk:
            break
        data += chunk
    return data


def open_pty(link_path):
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    temporary = link_path.with_suffix('.new')
    temporary.symlink_to(os.ttyname(slave))
    temporary.replace(link_path)
    return master, slave


def test_pty_frames_arrive_intact(tmp_path):
    master, slave = open_pty(tmp_path / 'tx')
    try:
        with SerialLink(str(tmp_path / 'tx'), report=lambda _: None) as link:
            assert all(link.write(frame, now=0.0) for frame in FRAMES)
            assert read_exactly(master, 26 * len(FRAMES)) == b''.join(FRAMES)
            assert link.counters.as_dict() == {
                'frames_written': 6,
                'frames_dropped': 0,
                'write_errors': 0,
                'open_failures': 0,
                'reconnects': 0,
            }
    finally:
        os.close(master)
        os.close(slave)


def test_pty_peer_closes_and_a_new_one_appears(tmp_path):
    reports = []
    link = SerialLink(str(tmp_path / 'tx'), report=reports.append)
    master, slave = open_pty(tmp_path / 'tx')
    assert link.write(FRAMES[0], now=0.0)
    assert read_exactly(master, 26) == FRAMES[0]
    os.close(master)  # the simulated module went away
    os.close(slave)
    assert not link.write(FRAMES[1], now=1.0)
    assert (link.counters.write_errors, link.connected) == (1, False)
    assert 'Input/output error' in link.last_error
    assert link.next_attempt == pytest.approx(1.05)
    assert not link.write(FRAMES[2], now=1.05)  # the pty is gone: open fails
    assert link.counters.open_failures == 1
    master, slave = open_pty(tmp_path / 'tx')  # a new module behind the same name
    try:
        assert link.next_attempt == pytest.approx(1.15)  # backoff doubled
        assert not link.write(FRAMES[3], now=1.10)
        assert link.write(FRAMES[4], now=link.next_attempt)
        assert link.write(FRAMES[5], now=1.2)
        assert read_exactly(master, 52) == FRAMES[4] + FRAMES[5]
        counts = link.counters
        assert (counts.write_errors, counts.reconnects, counts.frames_written) == (1, 1, 3)
        assert counts.frames_dropped == 3
        assert any('lost' in r for r in reports) and any('reconnected' in r for r in reports)
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def test_socket_server_goes_away_and_comes_back():
    server = socket.create_server(('127.0.0.1', 0))
    port = server.getsockname()[1]
    link = SerialLink(f'socket://127.0.0.1:{port}', report=lambda _: None)
    assert link.write(FRAMES[0], now=0.0)
    conn, _ = server.accept()
    assert recv_exactly(conn, 26) == FRAMES[0]
    conn.close()
    server.close()
    time.sleep(0.02)  # let the FIN reach the link's socket
    assert not link.write(FRAMES[1], now=1.0)  # closed socket noticed before sending
    assert link.counters.write_errors == 1
    assert not link.write(FRAMES[2], now=1.01)  # waiting: no attempt before 1.05
    assert not link.write(FRAMES[2], now=1.05)  # refused
    assert link.counters.open_failures == 1
    assert link.next_attempt == pytest.approx(1.15)
    server = socket.create_server(('127.0.0.1', port))
    try:
        assert link.write(FRAMES[3], now=link.next_attempt)
        conn, _ = server.accept()
        assert link.write(FRAMES[4], now=1.2)
        assert recv_exactly(conn, 52) == FRAMES[3] + FRAMES[4]
        counts = link.counters
        assert (counts.write_errors, counts.reconnects, counts.open_failures) == (1, 1, 1)
        assert (counts.frames_written, counts.frames_dropped) == (3, 3)
        conn.close()
    finally:
        link.close()
        server.close()


def test_backoff_doubles_up_to_its_bound():
    unused = socket.create_server(('127.0.0.1', 0))
    port = unused.getsockname()[1]
    unused.close()  # nothing listens there now: every connect is refused
    reports = []
    link = SerialLink(
        f'socket://127.0.0.1:{port}',
        backoff_initial=0.05,
        backoff_max=0.3,
        report=reports.append,
    )
    now, delays = 0.0, []
    for _ in range(6):
        assert not link.write(FRAMES[0], now=now)
        delays.append(round(link.next_attempt - now, 9))
        now = link.next_attempt
    assert delays == [0.05, 0.1, 0.2, 0.3, 0.3, 0.3]
    assert link.counters.open_failures == 6
    assert len(reports) == 6 and 'next attempt in 0.3 s' in reports[-1]


class FakeTime:
    def __init__(self) -> None:
        self.t = 100.0
        self.sleeps = []

    def clock(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.t += seconds


def test_frame_scheduler_absolute_deadlines_and_skips():
    fake = FakeTime()
    scheduler = FrameScheduler(0.01, clock=fake.clock, sleep=fake.sleep)
    assert scheduler.wait() == 100.0
    fake.t += 0.003  # work takes 3 ms: sleep the remaining 7 ms
    assert scheduler.wait() == pytest.approx(100.01)
    assert fake.sleeps == [pytest.approx(0.007)]
    fake.t += 0.015  # 5 ms late for the next deadline: no sleep, no skip
    assert scheduler.wait() == pytest.approx(100.02)
    assert len(fake.sleeps) == 1 and scheduler.missed == 0
    fake.t = 100.0551  # stalled past three deadlines: skip to the latest one
    assert scheduler.wait() == pytest.approx(100.05)
    assert scheduler.missed == 2
    assert scheduler.wait() == pytest.approx(100.06)
