"""Binding a DSM receiver to the MULTI module: which frames to send, and whether it answered.

A bind is `window` seconds of frames with the bind bit (the module transmits bind packets;
a receiver in bind mode takes the module's ID and RX number and answers with its bind
response), then `listen` seconds of normal frames, all at the neutral pose (DSM receivers
store the positions seen while binding as their failsafe). The module relays the
receiver's answer as telemetry when it reports telemetry at all; a module that sends no
telemetry leaves the question open, and the caller confirms the bind with a test motion
the mocap sees. Pure: times in seconds on the caller's clock.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import threading
from collections.abc import Iterable
from dataclasses import dataclass

from swimmer_driver.servo.multi import MultiFrame
from swimmer_driver.servo.telemetry import (
    StatusFlags,
    Telemetry,
    TelemetryDecoder,
    TelemetryType,
)

DEFAULT_BIND_WINDOW = 5.0
"""Seconds of bind frames: a DSM receiver in bind mode binds within a few seconds."""
DEFAULT_LISTEN = 1.0
"""Seconds of normal frames after the bind frames, for the answer to come through."""


class BindOutcome(enum.StrEnum):
    ANSWERED = 'answered'  # the receiver's bind response came back
    NO_ANSWER = 'no_answer'  # the module reports telemetry, the receiver did not answer
    NO_TELEMETRY = 'no_telemetry'  # the module reports nothing: confirm by a test motion


@dataclass(frozen=True)
class BindPlan:
    """window: seconds of bind frames; listen: seconds of normal frames after them."""

    window: float = DEFAULT_BIND_WINDOW
    listen: float = DEFAULT_LISTEN

    def __post_init__(self) -> None:
        for name in ('window', 'listen'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'bind {name} must be positive seconds, got {value}')


class BindSequence:
    """The frames of one bind from `start` [s]: `frame(now)` until it returns None, feeding
    the module's telemetry to `receive`; then `outcome` and `message`."""

    def __init__(self, template: MultiFrame, plan: BindPlan, start: float) -> None:
        self.template = template
        self.plan = plan
        self.start = start
        self.telemetry_seen = 0
        self.binding_reported = False
        self.answered = False

    def frame(self, now: float) -> MultiFrame | None:
        """The frame to send at `now`; None once the bind is over."""
        elapsed = now - self.start
        if elapsed >= self.plan.window + self.plan.listen:
            return None
        return dataclasses.replace(self.template, bind=elapsed < self.plan.window)

    def receive(self, messages: Iterable[Telemetry]) -> None:
        for message in messages:
            self.telemetry_seen += 1
            if message.kind == TelemetryType.DSM_BIND:
                self.answered = True
            status = message.status
            if status is not None and status & StatusFlags.BINDING:
                self.binding_reported = True

    @property
    def outcome(self) -> BindOutcome:
        if self.answered:
            return BindOutcome.ANSWERED
        return BindOutcome.NO_ANSWER if self.telemetry_seen else BindOutcome.NO_TELEMETRY

    @property
    def message(self) -> str:
        """One line for the user."""
        rx = self.template.rx_num
        if self.outcome is BindOutcome.ANSWERED:
            return f'bound: the receiver answered the bind (RX number {rx})'
        if self.outcome is BindOutcome.NO_ANSWER:
            binding = 'sent bind packets' if self.binding_reported else 'did not report binding'
            return (
                f'not bound: the module {binding} for {self.plan.window:g} s but no receiver '
                'answered; put the receiver in bind mode (bind plug in, power it up) and '
                'bind again'
            )
        return (
            'no telemetry from the module: the bind cannot be confirmed on the serial line; '
            'confirm it with a test motion'
        )


class BindRequests:
    """Thread-safe binds for a frame loop that also sends normal frames (the servo driver):
    `begin` from a service, `frame` from the frame thread (None: send the normal frame),
    `receive` with the bytes the module sent back, `wait` for the outcome."""

    def __init__(self, plan: BindPlan = BindPlan()) -> None:
        self.plan = plan
        self._lock = threading.Lock()
        self._sequence: BindSequence | None = None
        self._decoder = TelemetryDecoder()
        self._done = threading.Event()
        self._done.set()

    @property
    def active(self) -> bool:
        return not self._done.is_set()

    def begin(self, template: MultiFrame, now: float) -> BindSequence:
        with self._lock:
            self._sequence = BindSequence(template, self.plan, now)
            self._done.clear()
            return self._sequence

    def frame(self, now: float) -> MultiFrame | None:
        with self._lock:
            if self._sequence is None or self._done.is_set():
                return None
            frame = self._sequence.frame(now)
            if frame is None:
                self._done.set()
            return frame

    def receive(self, data: bytes) -> None:
        messages = self._decoder.feed(data)
        with self._lock:
            if self._sequence is not None and messages:
                self._sequence.receive(messages)

    def wait(self, timeout: float) -> BindSequence | None:
        """The finished bind, or None if it did not finish within `timeout` [s]."""
        return self._sequence if self._done.wait(timeout) else None
