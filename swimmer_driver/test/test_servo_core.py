"""Servo driver core with a fake clock: arming, rate limits, watchdog, clamping, drops."""

import math

import pytest

from swimmer_driver.servo.calibration import calibration_from_mapping
from swimmer_driver.servo.core import EXTRAPOLATION_LIMIT, DropReason, ServoDriverCore
from swimmer_driver.servo.watchdog import SetpointWatchdog

PERIOD = 0.011
RATE = 6.0
STEP = RATE * PERIOD  # 0.066 rad per frame
TIMEOUT = 0.2


class FakeClock:
    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def joint(name, channel, counts_per_rad=587.0):
    return {
        'name': name,
        'channel': channel,
        'neutral': 1024,
        'counts_per_rad': counts_per_rad,
        'lower': -1.2,
        'upper': 1.2,
        'max_rate': RATE,
    }


CALIBRATION = calibration_from_mapping(
    {'servo_calibration': {'joints': [joint('joint_1', 0), joint('joint_2', 1, -587.0)]}}
)


@pytest.fixture
def clock():
    return FakeClock()


@pytest.fixture
def core(clock):
    return ServoDriverCore(CALIBRATION, watchdog_timeout=TIMEOUT, frame_period=PERIOD, clock=clock)


def run_frames(core, clock, count, setpoint=None):
    """`count` frames one period apart, submitting `setpoint` before each if given;
    returns the last FrameCommand."""
    for _ in range(count):
        clock.t += PERIOD
        if setpoint is not None:
            core.submit(setpoint)
        command = core.next_frame(clock.t)
    return command


def test_starts_disarmed_at_neutral_and_ignores_setpoints(core, clock):
    assert core.next_frame(clock.t) == ((1024,) * 16, (0.0, 0.0), False)
    assert core.submit([0.5, 0.5]).accepted
    command = run_frames(core, clock, 10)
    assert command == ((1024,) * 16, (0.0, 0.0), False)


def test_arming_moves_from_neutral_at_the_rate_limit(core, clock):
    core.next_frame(clock.t)
    core.submit([1.0, -0.2])
    core.arm()
    angles = [core.next_frame(clock.t + PERIOD * k).commanded_angles for k in range(1, 5)]
    assert [a[0] for a in angles] == pytest.approx([STEP, 2 * STEP, 3 * STEP, 4 * STEP])
    assert [a[1] for a in angles] == pytest.approx([-STEP, -2 * STEP, -3 * STEP, -0.2])
    channels, commanded, armed = core.next_frame(clock.t + PERIOD * 5)
    assert armed
    assert channels[0] == round(1024 + 587.0 * 5 * STEP)
    assert channels[1] == round(1024 + 587.0 * 0.2)  # negative counts/rad, negative angle
    assert channels[2:] == (1024,) * 14


def test_rate_limit_follows_elapsed_time_but_never_jumps(core, clock):
    core.next_frame(0.0)
    core.arm()
    core.submit([1.0, 1.0])
    assert core.next_frame(0.005).commanded_angles[0] == pytest.approx(RATE * 0.005)
    # A stalled loop: one second late, the step is capped at two periods' worth.
    clock.t = 0.1
    core.submit([1.0, 1.0])
    assert core.next_frame(0.1).commanded_angles[0] == pytest.approx(RATE * 0.005 + 2 * STEP)


def test_watchdog_holds_then_returns_to_neutral_and_counts_trips(core, clock):
    core.next_frame(clock.t)
    core.arm()
    core.submit([0.3, 0.0])
    run_frames(core, clock, 10)
    assert core.next_frame(clock.t).commanded_angles[0] == pytest.approx(0.3)
    clock.t = TIMEOUT  # hold the last pose up to the timeout
    assert core.next_frame(clock.t).commanded_angles[0] == pytest.approx(0.3)
    assert core.counters.watchdog_trips == 0
    clock.t = TIMEOUT + 0.001  # then go back to neutral, rate-limited
    assert core.next_frame(clock.t).commanded_angles[0] == pytest.approx(0.3 - RATE * 0.001)
    assert core.counters.watchdog_trips == 1
    command = run_frames(core, clock, 3)
    assert command.commanded_angles[0] == pytest.approx(0.3 - RATE * 0.001 - 3 * STEP)
    command = run_frames(core, clock, 3)
    assert command == ((1024,) * 16, (0.0, 0.0), True)
    assert core.counters.watchdog_trips == 1  # one trip per stop, however long
    # Setpoints resume: follow again; stop again: second trip.
    core.submit([0.1, 0.0])
    assert run_frames(core, clock, 2).commanded_angles[0] == pytest.approx(0.1)
    clock.t += TIMEOUT + 0.01
    core.next_frame(clock.t)
    assert core.counters.watchdog_trips == 2


def test_out_of_range_setpoints_are_clamped_and_counted(core, clock):
    core.next_frame(clock.t)
    core.arm()
    result = core.submit([2.0, -3.0])
    assert (result.accepted, result.clamped) == (True, 2)
    result = core.submit([1.0, -3.0])
    assert result.clamped == 1
    assert core.counters.clamps == 3
    command = run_frames(core, clock, 40, setpoint=[1.0, -3.0])
    assert command.commanded_angles == pytest.approx((1.0, -1.2))
    assert command.channels[1] == 1728  # -1.2 rad at -587 counts/rad


@pytest.mark.parametrize(
    ('positions', 'reason'),
    [
        ([float('nan'), 0.0], DropReason.NON_FINITE),
        ([0.0, float('inf')], DropReason.NON_FINITE),
        ([0.1], DropReason.WRONG_LENGTH),
        ([0.1, 0.2, 0.3], DropReason.WRONG_LENGTH),
        ([[0.1, 0.2]], DropReason.WRONG_LENGTH),
        (0.1, DropReason.WRONG_LENGTH),
    ],
)
def test_invalid_setpoints_are_dropped_and_counted(core, clock, positions, reason):
    core.next_frame(clock.t)
    core.arm()
    core.submit([0.2, 0.2])
    result = core.submit(positions)
    assert (result.accepted, result.reason) == (False, reason)
    assert core.counters.drops == {reason: 1}
    assert core.counters.as_dict()['drops'] == 1
    assert run_frames(core, clock, 10).commanded_angles == pytest.approx((0.2, 0.2))


def test_stale_and_out_of_order_stamps_are_dropped(core, clock):
    clock.t = 10.0
    core.next_frame(clock.t)
    core.arm()
    assert core.submit([0.1, 0.1], stamp=9.95).accepted
    assert core.submit([0.2, 0.2], stamp=9.9).reason is DropReason.OUT_OF_ORDER
    assert core.submit([0.2, 0.2], stamp=10.0 - TIMEOUT - 0.01).reason is DropReason.OUT_OF_ORDER
    assert core.submit([0.2, 0.2], stamp=float('nan')).reason is DropReason.NON_FINITE
    clock.t = 11.0
    assert core.submit([0.3, 0.3], stamp=10.7).reason is DropReason.STALE
    counts = core.counters.as_dict()
    assert (counts['drops_out_of_order'], counts['drops_stale'], counts['drops_non_finite']) == (
        2,
        1,
        1,
    )
    assert counts['setpoints'] == 1


def test_watchdog_runs_from_the_stamp_and_a_future_stamp_buys_no_time(core, clock):
    core.next_frame(clock.t)
    core.arm()
    core.submit([0.1, 0.1], stamp=-0.15)  # 0.15 s old on arrival
    core.next_frame(0.04)
    assert core.counters.watchdog_trips == 0
    core.next_frame(0.06)
    assert core.counters.watchdog_trips == 1
    clock.t = 1.0
    core.submit([0.1, 0.1], stamp=5.0)
    core.next_frame(1.0 + TIMEOUT + 0.001)
    assert core.counters.watchdog_trips == 2
    assert core.setpoint_age(1.5) == pytest.approx(0.5)


def test_disarm_returns_to_neutral_rate_limited(core, clock):
    core.next_frame(clock.t)
    core.arm()
    core.submit([0.5, 0.0])
    run_frames(core, clock, 10)
    core.disarm()
    command = run_frames(core, clock, 1)
    assert command.armed is False
    assert command.commanded_angles[0] == pytest.approx(0.5 - STEP)
    assert run_frames(core, clock, 8).channels == (1024,) * 16


def test_counters_frames_write_errors(core, clock):
    run_frames(core, clock, 3)
    core.record_write(True)
    core.record_write(False)
    counts = core.counters.as_dict()
    assert (counts['frames'], counts['write_errors']) == (3, 1)


def test_bad_calls(core, clock):
    core.next_frame(1.0)
    with pytest.raises(ValueError, match='backwards'):
        core.next_frame(0.5)
    with pytest.raises(TypeError):
        core.submit(['left', 'right'])
    with pytest.raises(ValueError):
        ServoDriverCore(CALIBRATION, frame_period=0.0)
    with pytest.raises(ValueError):
        ServoDriverCore(CALIBRATION, watchdog_timeout=-1.0)


def test_watchdog_alone():
    watchdog = SetpointWatchdog(0.1)
    assert watchdog.check(0.0) and watchdog.trips == 0  # never fed: expired, no trip
    assert watchdog.age(0.0) == math.inf
    watchdog.feed(1.0)
    assert not watchdog.check(1.09)
    assert watchdog.check(1.1001) and watchdog.check(5.0)
    assert watchdog.trips == 1


def frames_written(core, clock, count, setpoint, written=True):
    """`count` frames one period apart following `setpoint`, each reported written (or
    not); returns the commanded angles of each."""
    angles = []
    for _ in range(count):
        clock.t += PERIOD
        core.submit(setpoint)
        command = core.next_frame(clock.t)
        core.record_write(written, clock.t)
        angles.append(command.commanded_angles)
    return angles


@pytest.mark.parametrize('failsafe, held', [('neutral', 0.0), ('hold', 0.5)])
def test_frames_that_never_went_out_move_nothing_and_a_gap_restarts_from_the_failsafe(
    clock, failsafe, held
):
    core = ServoDriverCore(
        CALIBRATION,
        watchdog_timeout=TIMEOUT,
        frame_period=PERIOD,
        clock=clock,
        failsafe=failsafe,
        failsafe_timeout=0.1,
    )
    core.arm()
    frames_written(core, clock, 20, [0.5, -0.5])  # there: 0.5 rad after 8 frames
    lost = frames_written(core, clock, 30, [1.0, -1.0], written=False)  # 0.33 s, port down
    # Each lost frame is computed from the pose the servos hold, never accumulated.
    assert all(
        a[0] == pytest.approx(0.5 + STEP) or a[0] == pytest.approx(held + STEP) for a in lost
    )
    back = frames_written(core, clock, 20, [1.0, -1.0])
    # Back on the wire: from the receiver's failsafe pose, one rate-limited step at a time.
    assert back[0][0] == pytest.approx(held + STEP)
    steps = [b[0] - a[0] for a, b in zip(back, back[1:], strict=False)]
    assert max(steps) <= STEP + 1e-9 and back[-1][0] == pytest.approx(1.0)
    assert core.counters.failsafe_restarts == (1 if failsafe == 'neutral' else 0)


def gait(t: float) -> tuple[list[float], list[float]]:
    """A joint path the rate limit allows (0.6 rad at 1 Hz: 3.8 rad/s < 6): angles, rates."""
    w = 2 * math.pi
    return [0.6 * math.sin(w * t), -0.6 * math.cos(w * t)], [
        0.6 * w * math.cos(w * t),
        0.6 * w * math.sin(w * t),
    ]


def frame_errors(lead: float, rates: bool) -> list[float]:
    """The commanded angles of 11 ms frames against the path at each frame's own time [rad],
    with a 50 Hz setpoint stream stamped for `lead` seconds after it is sent."""
    clock = FakeClock()
    core = ServoDriverCore(CALIBRATION, watchdog_timeout=TIMEOUT, frame_period=PERIOD, clock=clock)
    core.next_frame(0.0)
    core.arm()
    errors, next_setpoint = [], 0.0
    for i in range(1, 400):
        clock.t = i * PERIOD
        while next_setpoint <= clock.t:  # what arrived before this frame
            positions, velocities = gait(next_setpoint + lead)
            core.submit(positions, next_setpoint + lead, velocities if rates else ())
            next_setpoint += 0.02
        commanded = core.next_frame(clock.t).commanded_angles
        if clock.t > 0.5:  # past the ramp from neutral
            errors.extend(abs(c - g) for c, g in zip(commanded, gait(clock.t)[0], strict=True))
    return errors


def test_each_frame_carries_the_trajectory_at_its_own_time():
    # Held setpoints (no rates, for now): up to a setpoint period late, 0.075 rad at 3.8 rad/s.
    held = frame_errors(0.0, rates=False)
    assert max(held) > 0.04
    # Carried by their rates over the wait for the frame.
    carried = frame_errors(0.0, rates=True)
    assert max(carried) < 0.01
    # Published 30 ms ahead: interpolated, exact to the Hermite's error.
    ahead = frame_errors(0.03, rates=True)
    assert max(ahead) < 2e-4
    ahead_linear = frame_errors(0.03, rates=False)
    assert max(ahead_linear) < 0.01


def test_extrapolation_stops_then_holds_and_a_stopped_stream_plans_nothing(core, clock):
    core.next_frame(0.0)
    core.arm()
    core.submit([0.0, 0.0], 0.0, [1.0, -1.0])
    # Within the rate limit, the command follows the rate for 50 ms, then holds.
    assert core.next_frame(0.011).commanded_angles == pytest.approx((0.011, -0.011))
    assert core.next_frame(0.022).commanded_angles == pytest.approx((0.022, -0.022))
    assert core.next_frame(0.044).commanded_angles == pytest.approx((0.044, -0.044))
    assert core.next_frame(0.066).commanded_angles == pytest.approx((0.05, -0.05))
    assert core.next_frame(0.077).commanded_angles == pytest.approx((0.05, -0.05))
    # Rates that are not numbers, or not one per joint, drop the setpoint.
    clock.t = 0.08
    assert core.submit([0.1, 0.1], 0.08, [math.nan, 0.0]).reason is DropReason.NON_FINITE
    assert core.submit([0.1, 0.1], 0.08, [0.0]).reason is DropReason.WRONG_LENGTH
    # After a watchdog trip, a new stream starts from its own first sample, not the old plan.
    core.next_frame(0.3)
    clock.t = 0.5
    core.submit([0.3, 0.3], 0.6)
    for i in range(8):
        command = core.next_frame(0.5 + i * PERIOD)
    assert command.commanded_angles == pytest.approx((0.3, 0.3))  # not on the way from 0.05


def test_setpoint_rates_beyond_the_joint_rate_limits_are_clamped_and_counted(core, clock):
    core.next_frame(0.0)
    core.arm()
    # 1e6 rad/s at 0.3 rad: the rate is clamped to the joint's 6 rad/s, the position kept.
    result = core.submit([0.3, 0.0], 0.0, [1e6, -7.0])
    assert (result.accepted, result.clamped, result.rates_clamped) == (True, 0, 2)
    assert core.submit([0.3, 0.0], 0.0, [RATE, -RATE]).rates_clamped == 0  # at the limit
    assert core.counters.rate_clamps == 2 and core.counters.as_dict()['rate_clamps'] == 2
    # Carried at the joint's rate, not to the joint limit, for EXTRAPOLATION_LIMIT.
    angles = [core.next_frame(PERIOD * k).commanded_angles for k in range(1, 18)]  # 0.187 s
    carried = RATE * EXTRAPOLATION_LIMIT
    assert max(a[0] for a in angles) == pytest.approx(0.3 + carried)
    assert min(a[1] for a in angles) == pytest.approx(-carried)
