"""Replay timing with a fake monotonic clock: deadlines at a rate, /clock ticks, stopping,
and the passes of a playback (loop, the subscribers' wait, the delay). No DDS, no sleeps."""

import threading

import pytest

from swimmer_bringup.recording.replay_timing import Playback, PlaybackClock, Player

MS = 1_000_000
T0 = 1_700_000_000_000_000_000


class FakeTime:
    """A monotonic clock that moves 1 us per reading and by the timeout of each wait."""

    def __init__(self) -> None:
        self.now_ns = 5_000_000_000
        self.stop_after: int | None = None

    def now(self) -> int:
        self.now_ns += 1_000
        return self.now_ns

    def wait(self, timeout: float) -> bool:
        self.now_ns += round(timeout * 1e9)
        return False

    def is_set(self) -> bool:
        return False


def test_player_meets_absolute_deadlines_at_a_rate_with_clock_ticks_between():
    fake = FakeTime()
    player = Player(rate=2.0, clock_period_ns=10 * MS, stop=fake, now=fake.now)
    events = []
    log = [T0, T0 + 30 * MS, T0 + 31 * MS, T0 + 100 * MS]
    count = player.play(
        ((i, t, b'') for i, t in enumerate(log)),
        lambda key, _: events.append(('message', key, fake.now_ns)),
        lambda stamp: events.append(('clock', stamp, fake.now_ns)),
    )
    assert count == 4
    messages = [(key, at) for kind, key, at in events if kind == 'message']
    start = messages[0][1]  # the first message is due at once
    for (key, at), log_time in zip(messages, log, strict=True):
        assert abs(at - start - (log_time - T0) / 2) < 20_000, key  # on time, to 20 us
    ticks = [(stamp, at - start) for kind, stamp, at in events if kind == 'clock']
    assert [stamp - T0 for stamp, _ in ticks] == [i * 20 * MS for i in range(6)]
    assert all(abs(at - i * 10 * MS) < 20_000 for i, (_, at) in enumerate(ticks))
    kinds = [(kind, key) for kind, key, _ in events]
    assert kinds.index(('clock', T0 + 20 * MS)) < kinds.index(('message', 1))  # 10 ms < 15 ms
    assert player.max_lateness_ns < 20_000


def test_player_stops_when_asked():
    stop = threading.Event()
    published = []

    def publish(key, data):
        published.append(key)
        if len(published) == 2:
            stop.set()

    count = Player(rate=1000.0, clock_period_ns=0, stop=stop).play(
        ((i, T0 + i * MS, b'') for i in range(10)), publish
    )
    assert count == 2 and published == [0, 1]
    clock = PlaybackClock(T0, 7 * MS, 4.0)
    assert clock.recording_time(clock.deadline(T0 + 400 * MS)) == T0 + 400 * MS
    assert clock.deadline(T0 + 400 * MS) == 107 * MS


class FakeStop(FakeTime):
    """FakeTime whose stop is set once `after` messages were published."""

    def __init__(self, after: int | None = None) -> None:
        super().__init__()
        self.after = after
        self.published: list[int] = []

    def publish(self, key, _data) -> None:
        self.published.append(key)

    def is_set(self) -> bool:
        return self.after is not None and len(self.published) >= self.after

    def wait(self, timeout: float) -> bool:
        super().wait(timeout)
        return self.is_set()


def items(count: int):
    return lambda: ((i, T0 + i * 10 * MS, b'') for i in range(count))


def test_one_pass_without_loop_and_its_summary():
    fake = FakeStop()
    playback = Playback(rate=2.0, clock_frequency=0.0, loop=False, stop=fake, now=fake.now)
    ticks = []
    summary = playback.play(items(4), fake.publish, ticks.append)
    assert fake.published == [0, 1, 2, 3]
    assert ticks == []  # clock_frequency 0: no /clock
    seconds = float(summary.split(' in ')[1].split(' s ')[0])
    assert seconds == pytest.approx(0.015, abs=1e-4)  # 30 ms of recording at rate 2
    assert summary.startswith('replayed 4 messages (1 passes) in ')
    assert ' s at rate 2.0, the latest ' in summary and summary.endswith(' ms after its time')


def test_loop_repeats_the_recording_until_stopped():
    fake = FakeStop(after=3 * 5 + 2)
    playback = Playback(rate=20.0, clock_frequency=100.0, loop=True, stop=fake, now=fake.now)
    ticks = []
    summary = playback.play(items(5), fake.publish, ticks.append)
    assert fake.published == [i % 5 for i in range(17)]  # 3 passes and 2 messages of a 4th
    assert summary.startswith('replayed 17 messages (4 passes)')
    assert ticks and ticks[0] == T0  # /clock from the first message's time, every pass


def test_start_waits_for_the_subscribers_then_the_delay_and_gives_up_when_stopped():
    fake = FakeStop()
    playback = Playback(rate=1.0, clock_frequency=0.0, loop=False, stop=fake, now=fake.now)
    checks = iter([False, False, True])
    started = fake.now_ns
    assert playback.start(lambda: next(checks), delay=0.5, poll=0.05)
    assert fake.now_ns - started == pytest.approx(0.6e9, abs=1e4)  # two polls, then the delay
    fake.after = 0  # stopped
    assert not playback.start(lambda: False, delay=0.5, poll=0.05)
    assert not playback.start(lambda: True, delay=0.5, poll=0.05)
