"""Playback timing: recorded log times to monotonic-clock deadlines, met to within a ms.

Message k is due at wall_origin + (log_time_k - log_origin) / rate. The player sleeps to
each absolute deadline (never a relative delay, so errors do not accumulate) and busy-waits
the last BUSY_WAIT_NS, where a sleep could overshoot. /clock ticks are scheduled the same way
between messages and carry the recording time of their instant. A Playback makes the passes
(one, or until stopped with loop) after the subscribers are there and a delay.

Pure: no rclpy; the monotonic clock and the stop event (its wait() is the sleep) are injected.
"""

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Protocol, TypeVar

from swimmer_model.units import NS_PER_S

BUSY_WAIT_NS = 1_000_000  # the end of each wait spent spinning instead of sleeping

Key = TypeVar('Key')


class Stop(Protocol):
    """A threading.Event, or a test's fake: wait(timeout) True once set."""

    def wait(self, timeout: float) -> bool: ...

    def is_set(self) -> bool: ...


@dataclass(frozen=True)
class PlaybackClock:
    """Recording time <-> monotonic time at a rate, from one anchor instant [ns]."""

    log_origin: int
    wall_origin: int
    rate: float

    def deadline(self, log_time: int) -> int:
        """When a message recorded at log_time is due."""
        return self.wall_origin + round((log_time - self.log_origin) / self.rate)

    def recording_time(self, wall: int) -> int:
        """The recording time that corresponds to monotonic time wall."""
        return self.log_origin + round((wall - self.wall_origin) * self.rate)


class Player:
    """Publishes messages at their recorded timing, with clock ticks in between."""

    def __init__(
        self,
        rate: float,
        clock_period_ns: int,
        stop: Stop,
        now: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        if rate <= 0:
            raise ValueError(f'rate must be positive, not {rate}')
        self._rate = rate
        self._clock_period = clock_period_ns
        self._stop = stop
        self._now = now
        self.max_lateness_ns = 0  # worst start of a publish after its deadline

    def play(
        self,
        messages: Iterable[tuple[Key, int, bytes]],
        publish: Callable[[Key, bytes], None],
        publish_clock: Callable[[int], None] | None = None,
    ) -> int:
        """Publish (key, log_time, data) items in their time order; return how many.

        The first item is due at once. publish_clock(recording_time) is called every
        clock period from then on, while messages remain. Returns early when stop is set.
        """
        count = 0
        clock = None
        tick = 0
        for key, log_time, data in messages:
            if clock is None:
                clock = PlaybackClock(log_time, self._now(), self._rate)
                tick = clock.wall_origin
            deadline = clock.deadline(log_time)
            while publish_clock is not None and self._clock_period and tick <= deadline:
                if not self.sleep_until(tick):
                    return count
                publish_clock(clock.recording_time(tick))
                tick += self._clock_period
            if not self.sleep_until(deadline):
                return count
            self.max_lateness_ns = max(self.max_lateness_ns, self._now() - deadline)
            publish(key, data)
            count += 1
        return count

    def sleep_until(self, deadline: int) -> bool:
        """Wait for monotonic time deadline [ns]; False if stop was set meanwhile."""
        remaining = deadline - self._now()
        if remaining > BUSY_WAIT_NS and self._stop.wait((remaining - BUSY_WAIT_NS) / NS_PER_S):
            return False
        while self._now() < deadline:
            pass
        return not self._stop.is_set()


class Playback:
    """A replay's passes over the recording, each timed by a Player, and what they took."""

    def __init__(
        self,
        rate: float,
        clock_frequency: float,
        loop: bool,
        stop: Stop,
        now: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self._rate = rate
        self._period = round(NS_PER_S / clock_frequency) if clock_frequency > 0 else 0
        self._loop = loop
        self._stop = stop
        self._now = now

    def start(self, ready: Callable[[], bool], delay: float, poll: float) -> bool:
        """Wait until ready() (checked every poll s), then delay s; False if stopped."""
        while not ready():
            if self._stop.wait(poll):
                return False
        return not self._stop.wait(delay)

    def play(
        self,
        messages: Callable[[], Iterable[tuple[Key, int, bytes]]],
        publish: Callable[[Key, bytes], None],
        publish_clock: Callable[[int], None] | None = None,
    ) -> str:
        """Play messages() once, or again and again with loop until stopped; the summary
        (messages, passes, time taken, the worst lateness)."""
        player = Player(self._rate, self._period if publish_clock else 0, self._stop, self._now)
        started, count, passes = self._now(), 0, 0
        while not self._stop.is_set() and (passes == 0 or self._loop):
            count += player.play(messages(), publish, publish_clock)
            passes += 1
        return (
            f'replayed {count} messages ({passes} passes) in '
            f'{(self._now() - started) / NS_PER_S:.3f} s at rate {self._rate}, the latest '
            f'{player.max_lateness_ns * 1e-6:.3f} ms after its time'
        )
