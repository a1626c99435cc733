"""The servo driver without ROS: its parts built from the node's parameter values, and what
it does with a setpoint, an arm request and a bind request.

The parts: the calibration and the frame header (`neutral_frame`), the `ServoDriverCore`,
the `SerialLink`, the `FramePump` that writes the core's frames (on its thread, nothing
else), the `Handover` that gives each frame written to `on_written` on a thread of its own,
the `SourceGate` and the diagnostics (`DriverStatus`). The servo_driver node declares the
parameters, builds a `Driver` from their values and converts messages to and from these
calls. Pure.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

from swimmer_driver.servo.bind_sequence import BindOutcome
from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.core import FailsafePose, ServoDriverCore
from swimmer_driver.servo.driver_status import DriverStatus
from swimmer_driver.servo.frame_pump import CoreFrames, FramePump, WrittenFrame
from swimmer_driver.servo.handover import Handover
from swimmer_driver.servo.parameters import neutral_frame
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_driver.servo.source_gate import UNSIGNED, Signature, SourceGate
from swimmer_model.thread_priority import raise_thread_priority
from swimmer_model.trust.command_key import signer_from_file

Report = Callable[[str], None]
ECHO_TIMEOUT = 1.0
"""[s] longest wait at the end for the frames written to be handed over."""
GIL_SHARER_PRIORITY = 1
"""The real-time priority (at most; the lowest there is) of the driver's threads that share
the GIL with the frame pump's: above other work, below the pump."""


class Reply(NamedTuple):
    """A service's answer, and the line to log ('' for none; a warning when `warn`)."""

    success: bool
    message: str
    log: str = ''
    warn: bool = False


def outside_refusal(what: str, call: str) -> Reply:
    """A `what` request from outside the session (allow_external_commands false) refused."""
    message = (
        f'refused: this session does not take {what} requests from outside '
        '(ros.allow_external_commands)'
    )
    return Reply(False, message, f'{call} {message}', warn=True)


class Driver:
    """One servo driver from its parameter `values` (ValueError, one line, for values that
    cannot work, a port that does not open included). `on_written` gets every frame the
    pump wrote, on the echo thread (`echo`); `warn` the link's reports; `error` each frame
    refused by the limits and each echo failure; `info` the start line and the frame
    thread's priority."""

    def __init__(
        self,
        values: Mapping[str, Any],
        namespace: str,
        on_written: Callable[[WrittenFrame], None],
        warn: Report,
        error: Report,
        clock: Callable[[], float] = time.monotonic,
        info: Report = lambda _: None,
    ) -> None:
        for name in ('calibration', 'port'):
            if not values[name]:
                raise ValueError(f'parameter {name} is required')
        self.values = values
        signer = signer_from_file(values['command_key_file'])  # before the port opens
        self.calibration = load_calibration(values['calibration'])
        self.template = neutral_frame(self.calibration, values)
        highest = max(j.channel for j in self.calibration.joints)
        if highest >= values['dsm_channels']:
            raise ValueError(
                f'{self.calibration.source}: channel {highest} needs dsm_channels >= {highest + 1}'
            )
        self.names = list(self.calibration.names)
        self.neutral = self.calibration.neutral_channels()
        self.core = ServoDriverCore(
            self.calibration,
            watchdog_timeout=values['watchdog_timeout'],
            frame_period=values['frame_period'],
            clock=clock,
            failsafe=FailsafePose(values['failsafe_pose']),
            failsafe_timeout=values['failsafe_timeout'],
        )
        self.link = SerialLink(values['port'], clock=clock, report=warn)
        if not self.link.open():
            raise ValueError(f'cannot open port {self.link.url}: {self.link.last_error}')
        self.echo: Handover[WrittenFrame] = Handover(on_written, name='servo-echo', report=error)
        self.pump = FramePump(
            self.link,
            CoreFrames(self.core, self.template),
            limits=self.calibration.channel_limits(),
            period=values['frame_period'],
            clock=clock,
            on_written=self.echo.put,
            report=error,
            announce=info,
        )
        self.link.on_input = self.pump.binds.receive
        self.gate = SourceGate(
            values['gait_source'],
            values['setpoint_publisher'],
            namespace,
            signer,
        )
        self.status = DriverStatus(
            self.core, self.link, self.pump, self.gate, values['watchdog_timeout'], clock
        )
        if values['arm_on_start']:
            self.core.arm()
        self.clock = clock
        self.info = info

    def start(self) -> None:
        """Raise the calling thread (the node's executor thread) to GIL_SHARER_PRIORITY, say
        the start line (armed or not, the joints, the port, the frame period, that grant),
        then start the echo thread (which inherits it) and the frame pump's thread.

        The pump's thread wakes on time at its own (highest) priority but needs the GIL: a
        thread of this process holding it and descheduled by other work would stall it (the
        driver's write period p99 17-19 ms beside load, 11.6 ms with this)."""
        shared = raise_thread_priority(highest=GIL_SHARER_PRIORITY)
        state = 'armed' if self.core.armed else 'disarmed'
        period = self.values['frame_period']
        self.info(
            f'{state}, {len(self.names)} joints on {self.link.url}, a frame every {period} s; '
            f'executor and echo threads: {shared}'
        )
        self.echo.start()
        self.pump.start()

    def take_setpoint(
        self,
        names: Sequence[str],
        gait_id: str,
        publishers: int,
        positions: Sequence[float],
        age: float,
        velocities: Sequence[float] = (),
        signature: Signature = UNSIGNED,
    ) -> str | None:
        """Hand a setpoint `age` [s] old (negative: ahead of its time) to the core, unless
        it names other joints or the gate refuses it (`signature`: its other signed fields
        and its tag); a warning line, or None."""
        if names and list(names) != self.names:
            self.status.requests.dropped_names += 1
            return f'setpoint dropped: joints {list(names)} are not {self.names}'
        refused = self.gate.refusal(gait_id, publishers, names, positions, velocities, signature)
        if refused is not None:
            self.core.refuse(refused)
            return self.gate.refusal_line(refused, gait_id)
        result = self.core.submit(positions, self.clock() - age, velocities)
        if not result.accepted:
            return f'setpoint dropped: {result.reason.value}'
        if result.clamped:
            return f'setpoint clamped to the joint limits ({result.clamped} joints)'
        if result.rates_clamped:
            return (
                f'setpoint rates clamped to the joint rate limits ({result.rates_clamped} joints)'
            )
        return None

    def arm(self, on: bool) -> Reply:
        if not self.values['allow_external_commands']:
            self.status.requests.refused_arm += 1
            return outside_refusal('arm', f'arm({on})')
        (self.core.arm if on else self.core.disarm)()
        message = 'armed' if on else 'disarmed: returning to neutral'
        return Reply(True, message, message)

    def bind(self) -> Reply:
        """Bind the receiver (blocking for the bind window; disarmed only)."""
        if not self.values['allow_external_commands']:
            self.status.requests.refused_bind += 1
            return outside_refusal('bind', 'bind')
        if self.core.armed:
            return Reply(False, 'armed: disarm (arm false) first')
        if self.pump.binds.active:
            return Reply(False, 'a bind is already running')
        done = self.pump.bind(self.template)
        message = done.message if done is not None else 'bind did not finish'
        success = done is not None and done.outcome is BindOutcome.ANSWERED
        return Reply(success, message, f'bind: {message}')

    def return_to_neutral(self, abandon: Callable[[], bool] = lambda: False) -> bool:
        """Disarm and send the rate-limited frames back to neutral; close the port; hand
        over the frames written (for at most ECHO_TIMEOUT)."""
        self.core.disarm()
        done = self.pump.return_to_neutral(self.neutral, abandon=abandon)
        self.echo.stop(ECHO_TIMEOUT)
        return done
