"""The frame pump with a fake clock whose sleep advances it: deadlines and missed deadlines,
each frame computed at its own transmit time, the watchdog back to neutral, the rate-limited
return to neutral with its neutral streak, bind frames for the bind window, the emergency
stop. No sleeps, no DDS."""

import math
import sys
import threading
from pathlib import Path

import pytest

from swimmer_driver.servo.bind_sequence import BindOutcome, BindPlan, BindRequests
from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.core import ServoDriverCore
from swimmer_driver.servo.driver_status import Level, health
from swimmer_driver.servo.frame_pump import NEUTRAL_STREAK, NEUTRAL_TIMEOUT, CoreFrames, FramePump
from swimmer_driver.servo.multi import MultiFrame, decode_frame

PERIOD = 0.011  # [s] the driver's default frame period
RATE = 6.0  # [rad/s] max_rate of both joints in servos_3link.yaml
COUNTS_PER_RAD = 587.0
MAX_STEP = math.ceil(RATE * 2 * PERIOD * COUNTS_PER_RAD)  # counts: a late frame's bound
TIMEOUT = 0.3  # [s] the watchdog
ONE_STEP = math.ceil(RATE * PERIOD * COUNTS_PER_RAD)  # counts: 39, one frame's rate limit
FAILSAFE = 0.1  # [s] the receiver's failsafe timeout, the core's default


CALIBRATION = load_calibration(
    Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'servos_3link.yaml'
)
NEUTRAL = CALIBRATION.neutral_channels()
TEMPLATE = MultiFrame(NEUTRAL)


class FakeTime:
    """A clock and its sleep: sleeping advances the clock at once (by `late` more)."""

    def __init__(self) -> None:
        self.t = 100.0
        self.late = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds + self.late


class FakeLink:
    """Keeps each frame written with its time; `ok` says whether writes go out."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, MultiFrame]] = []
        self.ok = True
        self.closed = False

    def write(self, frame: bytes, now: float | None = None) -> bool:
        if self.ok:
            self.frames.append((now, decode_frame(frame)))
        return self.ok

    def close(self) -> None:
        self.closed = True


class ReceiverLink(FakeLink):
    """A link that goes down (`ok` false), with the receiver behind it: the receiver holds
    the last frame it got, and its failsafe (neutral) once none came for FAILSAFE [s].
    `jumps` keeps, for each frame it got, the largest step [counts] from what it held then;
    a failing write blocks for `stall` [s] (a stuck port's write timeout)."""

    def __init__(self, time: FakeTime) -> None:
        super().__init__()
        self.time = time
        self.stall = 0.0
        self.jumps: list[int] = []

    def held(self, now: float) -> tuple[int, ...]:
        if not self.frames or now - self.frames[-1][0] >= FAILSAFE:
            return joints(NEUTRAL)
        return joints(self.frames[-1][1].channels)

    def write(self, frame: bytes, now: float | None = None) -> bool:
        if not self.ok:
            self.time.t += self.stall
            return False
        held = self.held(now)
        super().write(frame, now)
        got = joints(self.frames[-1][1].channels)
        self.jumps.append(max(abs(a - b) for a, b in zip(got, held, strict=True)))
        return True


def joints(channels):
    return tuple(channels[j.channel] for j in CALIBRATION.joints)


def pose(*angles):
    return joints(CALIBRATION.angles_to_channels(angles).channels)


def max_step(frames):
    return max(
        max(abs(a - b) for a, b in zip(x, y, strict=True))
        for x, y in zip(frames, frames[1:], strict=False)
    )


class Rig:
    """A core, its pump and a fake link on one fake clock; `written` keeps what the pump
    handed to its sink."""

    def __init__(self, watchdog_timeout: float = TIMEOUT, plan: BindPlan | None = None) -> None:
        self.time = FakeTime()
        self.link = ReceiverLink(self.time)
        self.watchdog_timeout = watchdog_timeout
        self.core = ServoDriverCore(
            CALIBRATION, watchdog_timeout=watchdog_timeout, frame_period=PERIOD, clock=self.time
        )
        self.written = []
        self.pump = FramePump(
            self.link,
            CoreFrames(self.core, TEMPLATE),
            limits=CALIBRATION.channel_limits(),
            period=PERIOD,
            binds=BindRequests(plan or BindPlan()),
            clock=self.time,
            sleep=self.time.sleep,
            on_written=self.written.append,
        )

    def run(self, seconds: float, setpoint=None) -> list:
        """Steps for `seconds`, submitting `setpoint` (for now) before each if given."""
        end, out = self.time.t + seconds, []
        while self.time.t < end - 1e-9:
            if setpoint is not None:
                self.core.submit(setpoint, self.time.t)
                self.last_stamp = self.time.t
            out.append(self.pump.step())
        return out

    def health(self):
        return health(
            connected=True,
            last_error=None,
            foreign=set(),
            armed=self.core.armed,
            setpoint_age=self.core.setpoint_age(),
            watchdog_timeout=self.watchdog_timeout,
        )


def test_frames_on_absolute_deadlines_and_late_periods_skipped_not_bursted():
    rig = Rig()
    start = rig.time.t
    for _ in range(5):
        rig.pump.step()
    times = [t - start for t, _ in rig.link.frames]
    assert times == pytest.approx([k * PERIOD for k in range(5)], abs=1e-12)
    assert rig.pump.missed == 0
    rig.time.t += 3.5 * PERIOD  # the loop stalled: the deadlines at 5 and 6 periods passed
    rig.pump.step()
    rig.pump.step()
    assert rig.pump.missed == 2
    late, next_one = (t - start for t, _ in rig.link.frames[-2:])
    assert late == pytest.approx(7.5 * PERIOD)  # at once, one frame, not three
    assert next_one == pytest.approx(8 * PERIOD)  # back on the original grid


def test_each_frame_carries_the_trajectory_at_its_own_transmit_time():
    rig = Rig()
    rig.core.arm()
    t0 = rig.time.t
    rig.core.submit([0.0, 0.0], t0)  # samples ahead: 3 rad/s on joint_1, within the rate
    rig.core.submit([0.3, -0.3], t0 + 0.1)
    rig.time.late = 0.002  # every frame goes out 2 ms after its deadline
    rig.run(0.09)
    assert len(rig.written) >= 7
    for written in rig.written:
        elapsed = written.time - t0
        assert written.command.commanded_angles == pytest.approx(
            (3 * elapsed, -3 * elapsed), abs=1e-9
        )
        assert joints(written.frame.channels) == joints(written.command.channels)
    late = [w.time - t0 for w in rig.written[1:]]  # the transmit times, not the deadlines
    assert late == pytest.approx([k * PERIOD + 0.002 for k in range(1, len(rig.written))])


def test_watchdog_holds_the_pose_then_returns_to_neutral_rate_limited():
    rig = Rig()
    rig.core.arm()
    held = pose(0.4, -0.4)
    rig.run(0.5, [0.4, -0.4])
    assert joints(rig.link.frames[-1][1].channels) == held
    last = rig.last_stamp
    rig.run(TIMEOUT + 0.5)
    assert rig.core.counters.watchdog_trips == 1
    assert rig.health() == (Level.WARN, 'armed, no fresh setpoints: neutral')
    after = [(t - last, joints(f.channels)) for t, f in rig.link.frames if t > last]
    first_change = next(t for t, c in after if c != held)
    assert all(c == held for t, c in after if t < TIMEOUT)
    assert TIMEOUT <= first_change <= TIMEOUT + PERIOD
    back = next(t for t, c in after if c == joints(NEUTRAL))
    assert max_step([c for _, c in after]) <= MAX_STEP  # back to neutral rate-limited
    assert all(c == joints(NEUTRAL) for t, c in after if t >= back)

    rig.run(1.2, [0.4, -0.4])  # fresh setpoints are followed again
    assert joints(rig.link.frames[-1][1].channels) == held
    assert rig.health() == (Level.OK, 'armed, following setpoints')
    assert rig.core.counters.watchdog_trips == 1


def test_disarmed_frames_stay_neutral_and_arming_ramps_within_the_rate_limit():
    rig = Rig(watchdog_timeout=1.0)
    rig.run(0.6, [0.5, -0.3])
    assert rig.health() == (Level.OK, 'disarmed: neutral')
    assert {joints(f.channels) for _, f in rig.link.frames} == {joints(NEUTRAL)}
    assert not any(w.command.armed for w in rig.written)
    rig.core.arm()
    armed_at = len(rig.link.frames)
    rig.run(0.6, [0.5, -0.3])
    following = [joints(f.channels) for _, f in rig.link.frames[armed_at:]]
    assert following[-1] == pose(0.5, -0.3) == (1318, 848)
    assert max_step(following) <= MAX_STEP  # rate-limited from neutral, never a jump
    assert rig.written[-1].command.armed
    rig.core.disarm()
    disarmed_at = len(rig.link.frames)
    rig.run(0.5, [0.5, -0.3])
    assert joints(rig.link.frames[-1][1].channels) == joints(NEUTRAL)
    assert max_step([joints(f.channels) for _, f in rig.link.frames[disarmed_at:]]) <= MAX_STEP
    assert not rig.written[-1].command.armed


def test_return_to_neutral_is_rate_limited_ends_with_the_neutral_streak_and_closes():
    rig = Rig(watchdog_timeout=1.0)
    rig.core.arm()
    rig.run(0.5, [0.6, -0.6])
    rig.core.disarm()
    assert rig.pump.return_to_neutral(NEUTRAL)
    frames = [joints(f.channels) for _, f in rig.link.frames]
    held = max(i for i, c in enumerate(frames) if c == pose(0.6, -0.6))
    tail = frames[held:]
    assert max_step(tail) <= MAX_STEP
    assert tail[-NEUTRAL_STREAK:] == [joints(NEUTRAL)] * NEUTRAL_STREAK
    assert joints(NEUTRAL) not in tail[:-NEUTRAL_STREAK]
    assert rig.link.closed
    # Every frame of the return went to the sink too (the node publishes them), numbered.
    assert [joints(w.frame.channels) for w in rig.written] == frames
    assert [w.sequence for w in rig.written] == list(range(1, len(frames) + 1))


def test_return_to_neutral_gives_up_after_its_timeout_and_still_closes():
    rig = Rig()
    rig.link.ok = False  # nothing goes out: no streak
    assert not rig.pump.return_to_neutral(NEUTRAL)
    assert rig.link.closed
    assert rig.core.counters.frames == math.ceil(NEUTRAL_TIMEOUT / PERIOD)
    assert rig.core.counters.write_errors == rig.core.counters.frames
    assert not rig.written


def test_emergency_stop_takes_over_a_shutdown_stuck_elsewhere():
    rig = Rig(watchdog_timeout=1.0)
    rig.core.arm()
    rig.run(0.3, [0.6, -0.6])
    sent = len(rig.link.frames)
    emergency = threading.Event()
    emergency.set()
    # The shutdown sees the emergency stop has the port: no frame, the port left open ...
    assert not rig.pump.return_to_neutral(NEUTRAL, abandon=emergency.is_set)
    assert len(rig.link.frames) == sent and not rig.link.closed
    # ... which the emergency stop takes to neutral at the rate limit, then closes.
    rig.core.disarm()
    assert rig.pump.return_to_neutral(NEUTRAL)
    tail = [joints(f.channels) for _, f in rig.link.frames[sent - 1 :]]
    assert max_step(tail) <= MAX_STEP
    assert tail[-NEUTRAL_STREAK:] == [joints(NEUTRAL)] * NEUTRAL_STREAK
    assert rig.link.closed


def test_bind_frames_replace_the_normal_frames_for_the_bind_window():
    plan = BindPlan(window=0.2, listen=0.1)
    rig = Rig(plan=plan)
    rig.run(0.05)
    template = MultiFrame(NEUTRAL, rx_num=5)
    result = []
    binding = threading.Thread(target=lambda: result.append(rig.pump.bind(template)))
    binding.start()
    while not rig.pump.binds.active:
        binding.join(0.001)
    start, before = rig.time.t, len(rig.link.frames)
    rig.run(plan.window + plan.listen + 0.05)
    binding.join()
    (done,) = result
    assert done is not None and done.outcome is BindOutcome.NO_TELEMETRY
    during = [(t - start, f) for t, f in rig.link.frames[before:]]
    bind_frames = [f for t, f in during if t < plan.window]
    listen = [f for t, f in during if plan.window <= t < plan.window + plan.listen]
    after = [f for t, f in during if t >= plan.window + plan.listen]
    assert bind_frames and all(f.bind and f.rx_num == 5 for f in bind_frames)
    assert listen and not any(f.bind for f in listen) and {f.rx_num for f in listen} == {5}
    assert after and {(f.bind, f.rx_num) for f in after} == {(False, 0)}
    # The bind's frames are no commands of the core: the sink sees them without one.
    bind_written = [w for w in rig.written[before:] if w.time < start + plan.window + plan.listen]
    assert bind_written and all(w.command is None for w in bind_written)
    assert all(w.command is not None for w in rig.written[:before])
    assert rig.written[-1].command is not None
    assert not rig.pump.binds.active


def test_a_frame_outside_the_limits_is_refused_and_a_failed_write_is_not_echoed():
    lines = []
    rig = Rig()
    rig.pump.report = lines.append
    rig.pump.limits = [(1100, 1200)] * 16  # neutral 1024 is outside
    assert rig.pump.step() is None
    assert rig.pump.refused == 1 and lines[0].startswith('frame refused: ')
    assert not rig.link.frames and rig.core.counters.write_errors == 0
    rig.pump.limits = CALIBRATION.channel_limits()
    rig.link.ok = False
    assert rig.pump.step() is None
    assert not rig.written and rig.core.counters.write_errors == 1


TARGET = [0.6, -0.6]


def link_lost_then_back(rig: Rig) -> None:
    """The port gone for 0.3 s (the receiver at its failsafe), the first frame back late."""
    rig.link.ok = False
    rig.run(0.3, TARGET)
    rig.link.ok = True
    rig.time.late = 0.7 * PERIOD  # the reopen, a busy machine
    rig.run(PERIOD, TARGET)


def port_stuck_then_back(rig: Rig) -> None:
    """One write blocked for the write timeout and failed, the port reopened at once."""
    rig.link.ok, rig.link.stall = False, 0.1
    rig.run(PERIOD, TARGET)
    rig.link.ok = True


def frames_stalled_past_the_failsafe(rig: Rig) -> None:
    """No frame for 0.3 s (the frame thread did not run): the receiver's failsafe tripped."""
    rig.time.t += 0.3


def setpoint_watchdog_tripped(rig: Rig) -> None:
    """The setpoints stopped: to neutral at the rate limit, then they came back."""
    rig.run(TIMEOUT + 0.3)


@pytest.mark.parametrize(
    'fault',
    [
        link_lost_then_back,
        port_stuck_then_back,
        frames_stalled_past_the_failsafe,
        setpoint_watchdog_tripped,
    ],
)
def test_after_a_fault_the_frames_ramp_from_what_the_receiver_holds(fault):
    rig = Rig()
    rig.core.arm()
    rig.run(0.5, TARGET)
    assert joints(rig.link.frames[-1][1].channels) == pose(*TARGET)
    got = len(rig.link.jumps)
    fault(rig)
    rig.time.late = 0.0
    rig.run(0.6, TARGET)
    # Every frame the receiver got is within one frame's rate limit of what it held, the
    # first after the fault included, and the ramp reaches the setpoint again.
    assert max(rig.link.jumps) <= ONE_STEP
    assert max(rig.link.jumps[got:]) > 0  # it did ramp (from neutral)
    assert joints(rig.link.frames[-1][1].channels) == pose(*TARGET)


def test_the_frame_thread_raises_its_priority_and_says_once_what_it_was_granted(monkeypatch):
    monkeypatch.setattr(sys, 'setswitchinterval', lambda _: None)  # the process's, not ours
    time, link, release = FakeTime(), FakeLink(), threading.Event()
    said = []
    pump = FramePump(
        link,
        CoreFrames(ServoDriverCore(CALIBRATION, clock=time), TEMPLATE),
        clock=time,
        sleep=lambda _: release.wait(),  # one frame, then the thread waits for the test
        announce=lambda line: said.append((line, threading.current_thread().name)),
    )
    pump.start()
    while not link.frames:
        release.wait(0.001)
    pump.stop(0.0)
    release.set()
    pump.stop()
    assert pump.priority is not None  # whatever the system granted, and no failure
    assert said == [(f'frame thread: {pump.priority}', 'servo-frames')]
