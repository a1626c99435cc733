"""Serial link to the MULTI module: a frame writer that outlives its port, and frame pacing.

`SerialLink` opens any pyserial URL (a device such as /dev/ttyUSB0, a pty path,
socket://127.0.0.1:PORT) at 100000 baud 8E2 and writes frames. When the port goes away (an
unplugged USB adapter, a closed socket, a pty whose other side closed) the write fails; the
link reports it, closes the port and reopens it with exponential backoff, bounded by
`backoff_max`, from inside later `write` calls, so the caller keeps its frame loop running
and frames resume by themselves. It never blocks longer than one write timeout or open.

`FrameScheduler` paces a frame loop to absolute deadlines every `period` seconds.
"""

from __future__ import annotations

import contextlib
import logging
import math
import termios
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from swimmer_driver.servo.multi import BAUDRATE, FRAME_PERIOD

OPEN_BAUDRATE = 38400
"""A standard rate to open at, before switching to the module's 100000 baud."""
DEFAULT_BACKOFF_INITIAL = 0.05
"""First reconnect delay after a loss [s]; doubled after each failed attempt."""
DEFAULT_BACKOFF_MAX = 2.0
"""Longest reconnect delay [s]: a replugged adapter is picked up within this time."""
DEFAULT_WRITE_TIMEOUT = 0.1
"""A frame not written within this time means the port is stuck [s]. pyserial times the whole
call, scheduling delays included, so this is several frame periods: a loaded machine must not
look like a stuck port."""
_DRAIN_CHUNK = 4096

_log = logging.getLogger(__name__)


@dataclass
class LinkCounters:
    """Diagnostics counters of a `SerialLink`."""

    frames_written: int = 0
    frames_dropped: int = 0  # handed to write() but not sent: port down or write failed
    write_errors: int = 0
    open_failures: int = 0
    reconnects: int = 0  # successful opens after a loss

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


class SerialLink:
    """Writes frames to a pyserial URL and reconnects with bounded exponential backoff.

    `report` receives one human-readable line per state change or failed attempt
    (default: this module's logger at warning level); `on_input`, when given, receives the
    bytes the module sent back (its telemetry), read before each write. Times are seconds
    on `clock`.
    """

    def __init__(
        self,
        url: str,
        *,
        baudrate: int = BAUDRATE,
        write_timeout: float = DEFAULT_WRITE_TIMEOUT,
        backoff_initial: float = DEFAULT_BACKOFF_INITIAL,
        backoff_max: float = DEFAULT_BACKOFF_MAX,
        clock: Callable[[], float] = time.monotonic,
        report: Callable[[str], None] | None = None,
        on_input: Callable[[bytes], None] | None = None,
    ) -> None:
        if not 0 < backoff_initial <= backoff_max:
            raise ValueError(
                f'need 0 < backoff_initial <= backoff_max, got {backoff_initial}, {backoff_max}'
            )
        if not write_timeout > 0:
            raise ValueError(f'write timeout must be positive, got {write_timeout}')
        self.url = url
        self.baudrate = baudrate
        self.write_timeout = write_timeout
        self.backoff_initial = backoff_initial
        self.backoff_max = backoff_max
        self.counters = LinkCounters()
        self.last_error: str | None = None
        self._clock = clock
        self._report = report or _log.warning
        self.on_input = on_input
        self._port: serial.SerialBase | None = None
        self._backoff = backoff_initial
        self._next_attempt = -math.inf
        self._ever_opened = False

    @property
    def connected(self) -> bool:
        return self._port is not None

    @property
    def next_attempt(self) -> float:
        """Clock time of the next reconnect attempt; -inf while none is pending."""
        return self._next_attempt

    def open(self, now: float | None = None) -> bool:
        """Try to open the port now, whatever the backoff; True when it is open."""
        if self._port is not None:
            return True
        now = self._clock() if now is None else now
        port = None
        try:
            # 8E2 as the MULTI module expects; pty and socket:// URLs accept and ignore it.
            # exclusive: a second driver on the same device would interleave frames.
            port = serial.serial_for_url(
                self.url,
                baudrate=OPEN_BAUDRATE,
                bytesize=serial.EIGHTBITS,
                parity=serial.PARITY_EVEN,
                stopbits=serial.STOPBITS_TWO,
                timeout=0,
                write_timeout=self.write_timeout,
                exclusive=True,
            )
            # 100000 baud is non-standard: pyserial 3.5 sets it through the custom-baud
            # ioctl only when changed on an open port; opening a tty at it directly fails
            # with termios.error on a second open (pyserial #805).
            port.baudrate = self.baudrate
        except (OSError, ValueError, termios.error) as exc:
            if port is not None:
                port.close()
            self.counters.open_failures += 1
            self.last_error = str(exc)
            self._next_attempt = now + self._backoff
            self._report(f'cannot open {self.url}: {exc}; next attempt in {self._backoff:.3g} s')
            self._backoff = min(2 * self._backoff, self.backoff_max)
            return False
        if self._ever_opened:
            self.counters.reconnects += 1
            self._report(f'reconnected to {self.url}')
        self._ever_opened = True
        self._port = port
        self._backoff = self.backoff_initial
        self._next_attempt = -math.inf
        return True

    def write(self, frame: bytes, now: float | None = None) -> bool:
        """Send one frame; False when it was not sent (port down, waiting, or failed)."""
        now = self._clock() if now is None else now
        if self._port is None and (now < self._next_attempt or not self.open(now)):
            self.counters.frames_dropped += 1
            return False
        try:
            self._drain_input()
            self._port.write(frame)
        except OSError as exc:  # pyserial's SerialException is an OSError
            self._lose(exc, now)
            return False
        self.counters.frames_written += 1
        return True

    def _drain_input(self) -> None:
        # Reading the module's telemetry keeps the input buffer empty and notices a peer
        # that closed a socket before a frame is lost to it.
        if self._port.in_waiting:
            data = self._port.read(_DRAIN_CHUNK)
            if data and self.on_input is not None:
                self.on_input(data)

    def _lose(self, exc: OSError, now: float) -> None:
        self.counters.write_errors += 1
        self.counters.frames_dropped += 1
        self.last_error = str(exc)
        self._close_port()
        self._backoff = self.backoff_initial
        self._next_attempt = now + self._backoff
        self._report(f'lost {self.url}: {exc}; reconnecting in {self._backoff:.3g} s')
        self._backoff = min(2 * self._backoff, self.backoff_max)

    def _close_port(self) -> None:
        port, self._port = self._port, None
        with contextlib.suppress(OSError):  # the device may be gone; nothing left to release
            port.close()

    def close(self) -> None:
        """Close the port; a later `write` opens it again."""
        if self._port is not None:
            self._close_port()

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class FrameScheduler:
    """Absolute deadlines every `period` seconds from the first `wait`.

    A loop that falls behind by whole periods skips them (counted in `missed`) instead of
    sending a burst of frames to catch up.
    """

    def __init__(
        self,
        period: float = FRAME_PERIOD,
        *,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not math.isfinite(period) or period <= 0:
            raise ValueError(f'frame period must be positive seconds, got {period}')
        self.period = period
        self.missed = 0
        self._clock = clock
        self._sleep = sleep
        self._deadline: float | None = None

    def wait(self) -> float:
        """Sleep until the next deadline and return it [s on the clock]."""
        now = self._clock()
        if self._deadline is None:
            self._deadline = now
            return now
        deadline = self._deadline + self.period
        if now > deadline + self.period:
            skipped = math.floor((now - deadline) / self.period)
            self.missed += skipped
            deadline += skipped * self.period
        if deadline > now:
            self._sleep(deadline - now)
        self._deadline = deadline
        return deadline
