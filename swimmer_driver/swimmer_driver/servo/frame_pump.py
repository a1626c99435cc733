"""The frame pump: one MULTI frame per absolute deadline, computed at its own transmit time.

Used by the servo driver node and by the bring-up tools, so both send frames the same way:

- deadlines every `period` on an injected clock and sleep (`FrameScheduler`): a pump that
  falls behind skips whole periods (counted in `missed`) instead of sending a burst;
- each frame comes from a `FrameSource` asked at the time the frame goes out (the servo
  driver's `CoreFrames`: the core's commanded trajectory at that time), and learns whether
  it went out;
- while a bind runs (`BindRequests`), the bind sequence's frames go out instead;
- every frame written is handed to `on_written` (the servo driver hands it to the thread
  that publishes it, a tool logs it), with its number among the frames written;
- `return_to_neutral` stops the thread and sends frames until NEUTRAL_STREAK consecutive
  neutral frames went out, or the timeout, then closes the link.

`step()` is one deadline and one frame: a test steps the pump with a fake clock whose sleep
advances it; `start()` runs the steps on a thread of its own, which first raises its own
scheduling priority as far as permitted (`thread_priority.raise_thread_priority`, said in
one `announce` line) and then does nothing but frames. Times are seconds on `clock`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol

from swimmer_driver.servo.bind_sequence import BindRequests, BindSequence
from swimmer_driver.servo.core import FrameCommand, ServoDriverCore
from swimmer_driver.servo.multi import FRAME_PERIOD, MultiFrame, MultiFrameError, encode_frame
from swimmer_driver.servo.serial_link import FrameScheduler
from swimmer_model.thread_priority import Granted, raise_thread_priority

NEUTRAL_STREAK = 5
"""Consecutive neutral frames written before the port is closed at the end."""
NEUTRAL_TIMEOUT = 1.0
"""[s] longest time spent returning to neutral at the end."""
BIND_MARGIN = 2.0
"""[s] waited for a bind beyond its window and listen time before it counts as unfinished."""


class FrameLink(Protocol):
    """Where frames go: a `SerialLink` (or a test's fake)."""

    def write(self, frame: bytes, now: float | None = None) -> bool: ...

    def close(self) -> None: ...


class WrittenFrame(NamedTuple):
    """A frame that went out: its transmit time [s on the pump's clock], the frame, the
    core's command it carries (None: a bind frame, or a frame not made by a core), and its
    number among the frames the pump wrote (from 1)."""

    time: float
    frame: MultiFrame
    command: FrameCommand | None
    sequence: int


class FrameSource(Protocol):
    """The frame to send at a time, and whether it went out."""

    def frame_at(self, now: float) -> tuple[MultiFrame, FrameCommand | None]: ...

    def written(self, ok: bool, now: float) -> None: ...


class CoreFrames:
    """The servo driver's frames: the core's next frame at the transmit time, in the
    template's header; each write reported back to the core."""

    def __init__(self, core: ServoDriverCore, template: MultiFrame) -> None:
        self.core = core
        self.template = template

    def frame_at(self, now: float) -> tuple[MultiFrame, FrameCommand]:
        command = self.core.next_frame(now)
        return self.template.with_channels(command.channels), command

    def written(self, ok: bool, now: float) -> None:
        self.core.record_write(ok, now)


class FramePump:
    """Frames from `source` to `link` on deadlines; step() or start() / return_to_neutral().

    `limits` are the channel limits every frame is checked against before it is encoded (a
    frame outside them is never sent: counted in `refused` and reported); `link` input (the
    module's telemetry) goes to the binds. `announce` gets the one line saying the priority
    the thread was granted (`priority`, None before the thread started).
    """

    def __init__(
        self,
        link: FrameLink,
        source: FrameSource,
        *,
        limits: Sequence[tuple[int, int]] | None = None,
        period: float = FRAME_PERIOD,
        binds: BindRequests | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        on_written: Callable[[WrittenFrame], None] = lambda _: None,
        report: Callable[[str], None] = lambda _: None,
        announce: Callable[[str], None] = lambda _: None,
    ) -> None:
        self.link = link
        self.source = source
        self.limits = limits
        self.binds = binds or BindRequests()
        self.deadlines = FrameScheduler(period, clock=clock, sleep=sleep)
        self.clock = clock
        self.on_written = on_written
        self.report = report
        self.announce = announce
        self.priority: Granted | None = None
        self.refused = 0
        self.frames_written = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='servo-frames', daemon=True)

    @property
    def period(self) -> float:
        return self.deadlines.period

    @property
    def missed(self) -> int:
        """Deadlines skipped because the pump fell behind."""
        return self.deadlines.missed

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float | None = None) -> None:
        """Stop the thread after its current frame (waiting at most `timeout` [s])."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def step(self) -> WrittenFrame | None:
        """Wait for the next deadline and send its frame; what went out (None: nothing)."""
        self.deadlines.wait()
        return self.send()

    def send(self) -> WrittenFrame | None:
        """Send the frame for now: the bind's while one runs, else the source's."""
        now = self.clock()
        frame, command = self.source.frame_at(now)
        bind_frame = self.binds.frame(now)
        if bind_frame is not None:
            frame, command = bind_frame, None
        try:
            data = encode_frame(frame, self.limits)
        except MultiFrameError as error:  # the last guard: never a value outside the limits
            self.refused += 1
            self.report(f'frame refused: {error}')
            return None
        ok = self.link.write(data, now)
        self.source.written(ok, self.clock())
        if not ok:
            return None
        self.frames_written += 1
        written = WrittenFrame(now, frame, command, self.frames_written)
        self.on_written(written)
        return written

    def _run(self) -> None:
        self.priority = raise_thread_priority()
        self.announce(f'frame thread: {self.priority}')
        while True:
            self.deadlines.wait()
            if self._stop.is_set():
                return
            self.send()

    def bind(self, template: MultiFrame) -> BindSequence | None:
        """Bind the receiver with `template`'s header (blocking for the bind window and the
        listen time, while the pump runs); the finished bind, or None if it did not finish."""
        self.binds.begin(template, self.clock())
        plan = self.binds.plan
        return self.binds.wait(plan.window + plan.listen + BIND_MARGIN)

    def return_to_neutral(
        self,
        neutral: Sequence[int],
        *,
        streak: int = NEUTRAL_STREAK,
        timeout: float = NEUTRAL_TIMEOUT,
        abandon: Callable[[], bool] = lambda: False,
    ) -> bool:
        """Stop the thread, then frames until `streak` consecutive frames with the `neutral`
        channels went out (the source must be heading there: a disarmed core) or `timeout`
        [s] of frames; close the link. False when `abandon()` turned true first (someone
        else took over the link: it is left open) or the streak was not reached."""
        self.stop(timeout)
        neutral = tuple(neutral)
        run = 0
        for _ in range(math.ceil(timeout / self.period)):
            self.deadlines.wait()
            if abandon():
                return False
            written = self.send()
            run = run + 1 if written is not None and written.frame.channels == neutral else 0
            if run == streak:
                break
        self.link.close()
        return run == streak
