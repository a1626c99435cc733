"""The gait generator's command core on a fake clock: set_gait, live parameters, refusals,
the autostart wait, modulations and the servo lag lead. No DDS, no sleeps."""

import math
from array import array
from pathlib import Path

import pytest
from swimmer_pytest import LogLines as Lines

from swimmer_model.config.gait import GaitConfig, parameter_limits
from swimmer_model.config.parameters import GaitGeneratorParams
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.config.servo_lag import ServoLag, load_servo_lag, save_servo_lag
from swimmer_model.control.steering_loop import Level
from swimmer_model.gait_generator.command import (
    REFUSED,
    Command,
    GaitCommands,
    gait_from_values,
    modulation_tag,
)
from swimmer_model.gaits.values import GaitState, Modulation
from swimmer_model.supervisor_lines import GAIT_ENDED, GAIT_STARTED
from swimmer_model.trust.command_key import CommandSigner, create_key, load_key

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
RATE = 100.0  # Hz, the setpoint rate under test
GAIT = {
    'family': 'harmonic_3link',
    'amplitude': 0.6,
    'frequency': 1.0,
    'phase': 1.0,
    'offset': 0.0,
    'ramp_cycles': 1,
    'cycles': 0,
}


def values(**changes) -> dict:
    """The node's parameter values as declared (ROS's [0.0] for the empty lists)."""
    gait = {key: field.default for key, field in GaitConfig.model_fields.items()}
    declared = {**GaitGeneratorParams().model_dump(), **gait, 'family': 'harmonic_3link'}
    declared.update({key: [0.0] for key in ('lower', 'upper', 'max_rate')})
    declared.update({key: [0.0] for key in ('amplitudes', 'phases', 'offsets')})
    return {**declared, 'rate': RATE, **changes}


def core(**changes) -> tuple[GaitCommands, Lines]:
    given = values(**changes)
    log = Lines()
    return GaitCommands(parameter_limits(load_robot(ROBOT), given), given, log), log


class Clock:
    """Ticks the core at RATE from t = 0 [s]; the setpoints of each run are kept."""

    def __init__(self, commands: GaitCommands, subscribers: int = 0) -> None:
        self.commands, self.subscribers, self.t = commands, subscribers, 0.0
        self.points = []

    def run(self, seconds: float) -> list:
        start = len(self.points)
        for _ in range(round(seconds * RATE)):
            self.points.append(self.commands.tick(self.t, lambda: self.subscribers))
            self.t += 1.0 / RATE
        return self.points[start:]


def test_set_gait_runs_refuses_changes_frequency_and_stops():
    commands, log = core()
    clock = Clock(commands)
    refused = commands.set_gait(Command.SET, {**GAIT, 'amplitude': 1.5})
    assert not refused.accepted and 'beyond its limits' in refused.message

    accepted = commands.set_gait(Command.SET, GAIT)
    assert accepted.accepted and accepted.gait_id
    assert accepted.message == f'{accepted.gait_id} accepted'
    mine = [p for p in clock.run(2.5) if p.gait_id == accepted.gait_id]  # ramp in, running
    states = [p.state for p in mine]
    assert GaitState.RAMP_IN in states and states[-1] == GaitState.RUNNING
    assert max(abs(v) for p in mine for v in p.position) == pytest.approx(0.6, abs=0.01)

    # A live frequency change: accepted, and the phase advances at the new rate from then on.
    assert commands.set_parameters({'frequency': 0.5}) is None
    after = clock.run(1.0)[5:]
    advance = [(b.phase - a.phase) % (2 * math.pi) for a, b in zip(after, after[1:], strict=False)]
    assert sorted(advance)[len(advance) // 2] == pytest.approx(2 * math.pi * 0.5 / RATE, rel=0.1)
    assert all(p.gait_id == accepted.gait_id for p in after)  # the same gait, not a new one
    too_fast = commands.set_parameters({'frequency': 3.0})
    assert too_fast is not None and 'rate limit' in too_fast

    stopped = commands.set_gait(Command.STOP, {})
    assert stopped.accepted and stopped.message == 'ramping out to the neutral shape'
    points = clock.run(6.0)  # to the cycle boundary (up to 2 s at 0.5 Hz) and the 2 s ramp out
    assert points[-1].state == GaitState.IDLE and max(map(abs, points[-1].position)) == 0.0
    assert GaitState.RAMP_OUT in {p.state for p in points}
    assert log.said(f'ended {accepted.gait_id}')
    assert [text for _, text in log.lines if text.startswith('set_gait: ')] == [
        f'set_gait: {refused.message}',
        f'set_gait: {accepted.message}',
        f'set_gait: {stopped.message}',
    ]


def test_pause_resume_a_changed_gait_and_an_unknown_command():
    commands, log = core()
    clock = Clock(commands)
    first = commands.set_gait(Command.SET, GAIT).gait_id
    clock.run(1.5)
    assert commands.set_gait(Command.PAUSE, {}).message == 'paused'
    paused = clock.run(0.5)
    assert {p.state for p in paused} == {GaitState.PAUSED}
    assert paused[0].phase == paused[-1].phase
    assert commands.set_gait(Command.RESUME, {}).message == 'resumed'
    assert clock.run(0.1)[-1].state == GaitState.RUNNING
    unknown = commands.set_gait(9, {})
    assert not unknown.accepted and unknown.message.startswith('set_gait: command: 9 ')
    # A gait parameter other than the frequency: a new gait once the current ramps out.
    assert commands.set_parameters({'amplitude': 0.5}) is None
    assert log.said('parameters changed: harmonic_3link-2 follows')
    later = clock.run(4.0)
    assert {p.gait_id for p in later} >= {first, 'harmonic_3link-2'}
    refused = commands.set_parameters({'amplitude': 1.5})
    assert refused.startswith('parameters: amplitude: ') and 'beyond its limits' in refused
    assert commands.values['amplitude'] == 0.5  # the refused change is not kept
    assert commands.set_parameters({'rate': 10.0}) is None  # not a gait key: nothing to do


def test_a_session_refuses_outside_commands_and_counts_them():
    commands, log = core(allow_external_commands=False)
    reply = commands.set_gait(Command.SET, GAIT)
    assert (reply.accepted, reply.message) == (False, REFUSED)
    assert log.lines == [('warning', f'set_gait: {REFUSED}')]
    assert commands.set_parameters({'frequency': 0.5}) == REFUSED
    assert commands.set_parameters({'autostart': True}) is None  # not a gait key
    assert commands.refused_commands == 2
    assert commands.summary('/swimmer/joint_setpoints') == (
        'gait_generator: published 0 messages on /swimmer/joint_setpoints, refused 2 commands'
    )


def test_the_autostart_gait_waits_for_its_subscribers():
    commands, log = core(autostart=True, autostart_subscribers=2, **GAIT)
    clock = Clock(commands, subscribers=1)
    waiting = clock.run(12.0)
    assert {p.state for p in waiting} == {GaitState.IDLE}
    # said at once and then every 5 s, not every tick
    assert len(log.said('waiting for 2 subscribers to start the gait')) == 3
    clock.subscribers = 2
    started = clock.run(0.5)
    assert log.said('started harmonic_3link-1')
    assert started[-1].gait_id == 'harmonic_3link-1' and commands.pending_start is None
    with pytest.raises(ConfigError, match='amplitude'):
        core(autostart=True, **{**GAIT, 'amplitude': 1.5})  # refused before it starts


def test_the_supervisor_is_told_when_a_gait_starts_and_when_it_ends():
    # the session runner times the session from these, not from log text
    commands, _ = core(autostart=True, autostart_subscribers=1, **{**GAIT, 'cycles': 1})
    said = []
    commands.on_status = lambda event, value: said.append((event, value))
    clock = Clock(commands, subscribers=0)
    clock.run(1.0)
    assert said == []  # waiting for its subscribers: nothing started
    clock.subscribers = 1
    points = clock.run(8.0)  # a ramp in, one cycle and a ramp out at 1 Hz
    gait_id = next(p.gait_id for p in points if p.gait_id)
    assert points[-1].state == GaitState.IDLE and not points[-1].gait_id
    assert said == [(GAIT_STARTED, gait_id), (GAIT_ENDED, gait_id)]


def test_an_explicit_gait_replaces_the_autostart_one():
    commands, _ = core(autostart=True, autostart_subscribers=3, **GAIT)
    commands.set_gait(Command.SET, {**GAIT, 'amplitude': 0.3})
    assert commands.pending_start is None
    assert Clock(commands).run(0.1)[-1].gait_id == 'harmonic_3link-1'


def test_stop_wins_over_a_pending_switch_and_the_autostart_gait():
    commands, _ = core()
    clock = Clock(commands)
    first = commands.set_gait(Command.SET, GAIT).gait_id
    clock.run(2.5)
    switch = commands.set_gait(Command.SET, {**GAIT, 'amplitude': 0.9}).gait_id
    clock.run(1.0)
    stopped = commands.set_gait(Command.STOP, {})
    assert stopped.accepted and stopped.message == 'ramping out to the neutral shape'
    points = clock.run(10.0)
    assert switch not in {p.gait_id for p in points} and points[-1].gait_id == ''
    assert {p.gait_id for p in points} == {first, ''}
    assert max(abs(v) for p in points for v in p.position) <= 0.6 + 1e-9

    waiting, _ = core(autostart=True, autostart_subscribers=2, **GAIT)
    assert waiting.set_gait(Command.STOP, {}).accepted
    clock = Clock(waiting, subscribers=2)
    assert {p.state for p in clock.run(3.0)} == {GaitState.IDLE}


def test_gait_values_keep_the_per_joint_lists_for_the_harmonic_family_only():
    assert 'amplitudes' not in gait_from_values(values())
    harmonic = gait_from_values(
        values(family='harmonic', amplitudes=array('d', [0.1, 0.2]), phases=[0, 1])
    )
    assert harmonic['amplitudes'] == [0.1, 0.2] and harmonic['phases'] == [0.0, 1.0]


def test_modulations_are_applied_or_refused_in_one_line_and_counted():
    commands, log = core()
    clock = Clock(commands)
    gait_id = commands.set_gait(Command.SET, {**GAIT, 'frequency': 0.5, 'amplitude': 0.78}).gait_id
    clock.run(2.5)  # in cycle 1
    commands.modulate(Modulation(gait_id, 2, 0.78, 1.2, 0.1))
    assert log.lines[-1] == (
        'debug',
        f'cycle 2 of {gait_id}: amplitude 0.780, phase 1.200, offset 0.100 rad',
    )
    commands.modulate(Modulation(gait_id, 1, 0.78, 1.2, 0.1))
    level, line = log.lines[-1]
    assert level == 'warning'
    assert line == (
        'modulation refused (1 so far): for cycle 1, but cycle 1 is already running; allowed: >= 2'
    )
    commands.modulate(Modulation(gait_id, 3, 0.0, 0.0, 0.0, stop=True))
    assert log.lines[-1] == ('info', f'stop from cycle 3 of {gait_id}')
    assert (commands.modulations, commands.refused_modulations) == (2, 1)
    assert commands.summary('joint_setpoints').endswith(', applied 2 modulations, refused 1')


def joint_yaws(position) -> list[float]:
    """The link yaws of a 3-link swimmer whose base link is at 0 and joints at position."""
    return [0.0, float(position[0]), float(position[0] + position[1])]


def test_the_lead_is_measured_each_running_cycle_and_kept_for_the_next_session(tmp_path):
    path = tmp_path / 'servo_lag.yaml'
    gait = {**GAIT, 'frequency': 0.5, 'amplitude': 0.5}
    commands, log = core(lag_compensation=True, servo_lag_file=str(path), **gait)
    commands.start_lead()
    assert log.said('servo lag: no file yet, measured from the first cycles')
    assert commands.save_servo_lag() is None  # nothing measured yet
    commands.set_gait(Command.SET, gait)
    delay = 3  # ticks: the servos 30 ms behind their commands, seen 10 ms late
    sent, t = [], 0.0
    for _ in range(round(12.0 * RATE)):
        sent.append(commands.tick(t, lambda: 0).position)
        if len(sent) > delay:
            commands.measure(t + 0.01, 0.01, joint_yaws(sent[-1 - delay]))
        t += 1.0 / RATE
    measured = log.said('cycles measured)')
    assert measured and measured[0].startswith('servo lag lead 30.0, 30.0 ms, ratio 1.000')
    line = commands.save_servo_lag()
    stored = load_servo_lag(path)
    assert line == f'gait_generator: servo lag of {stored.windows} cycles saved to {path}'
    assert stored.joints == ['joint_1', 'joint_2'] and stored.frequency == 0.5
    assert stored.lag == pytest.approx([0.03, 0.03], abs=1e-3)

    again, log = core(lag_compensation=True, servo_lag_file=str(path), **gait)
    again.start_lead()
    assert log.said(f'(from {path})')
    assert again.schedule.lead.lag == pytest.approx((0.03, 0.03), abs=1e-3)


def test_a_servo_lag_file_of_other_joints_or_beyond_the_limits(tmp_path):
    path = tmp_path / 'servo_lag.yaml'
    save_servo_lag(
        path, ServoLag(joints=['a', 'b'], lag=[0.0, 0.0], ratio=[1, 1], frequency=1, windows=1)
    )
    commands, _ = core(lag_compensation=True, servo_lag_file=str(path))
    with pytest.raises(ValueError, match=r"servo lag of joints \['a', 'b'\], not"):
        commands.start_lead()
    joints = ['joint_1', 'joint_2']
    save_servo_lag(
        path, ServoLag(joints=joints, lag=[0.5, 0.0], ratio=[1, 1], frequency=1, windows=1)
    )
    commands, log = core(lag_compensation=True, servo_lag_file=str(path))
    commands.start_lead()
    assert commands.lag_refused == 1 and commands.schedule.lead is None
    assert log.lines[-1][0] == 'warning'
    assert log.lines[-1][1].startswith(f'servo lag lead refused (from {path}): lags [0.5, 0.0] s')


def signed_core(tmp_path, **changes) -> tuple[GaitCommands, Lines, CommandSigner]:
    """The session's gait generator: its gait at autostart, no outside commands, a key."""
    key = create_key(tmp_path / 'command.key')
    given = {**GAIT, 'frequency': 0.5, 'amplitude': 0.78, 'autostart': True}
    commands, log = core(
        allow_external_commands=False, command_key_file=str(key), **given, **changes
    )
    return commands, log, CommandSigner(load_key(key))


@pytest.mark.parametrize('outsider', ['unsigned', 'another_key'])
def test_with_a_key_only_modulations_signed_with_it_are_applied(tmp_path, outsider):
    commands, log, session = signed_core(tmp_path)
    clock = Clock(commands)
    clock.run(2.5)  # in cycle 1
    gait_id = commands.last_gait_id
    other = CommandSigner(load_key(create_key(tmp_path / 'other.key')))
    for stamp_ns, modulation in enumerate(
        [Modulation(gait_id, 2, 0.78, 1.0, 0.3), Modulation(gait_id, 2, 0.0, 0.0, 0.0, stop=True)]
    ):
        tag = b'' if outsider == 'unsigned' else modulation_tag(other, modulation, stamp_ns)
        commands.modulate(modulation, stamp_ns, tag)
    running = clock.run(4.0)  # cycles 2 and 3: the outsider's offset and stop never applied
    assert {p.state for p in running} == {GaitState.RUNNING}
    assert {p.spec.offset for p in running} == {0.0}
    peak = max(abs(v) for p in running for v in p.position)
    assert peak == pytest.approx(0.78, abs=0.02)  # still the gait
    assert (commands.modulations, commands.refused_modulations) == (0, 2)
    refusals = log.said('not signed by the session')
    assert refusals == [
        'modulation refused: not signed by the session; further ones only counted '
        '(refused_modulations)'
    ]  # once
    health = commands.health()
    assert health.level == Level.WARN and health.values['unsigned_modulations'] == 2
    assert health.message == 'refusing modulations not signed by the session (2 so far)'
    # Its steering's modulation, signed with the session's key, is applied.
    mine = Modulation(gait_id, commands.schedule.step(clock.t).cycle + 1, 0.78, 1.0, 0.1)
    commands.modulate(mine, 7, modulation_tag(session, mine, 7))
    assert commands.modulations == 1
    assert {p.spec.offset for p in clock.run(4.0)[-50:]} == {0.1}
    # A copy of it with a field changed is refused.
    copied = Modulation(gait_id, mine.cycle + 2, 0.78, 1.0, 0.3)
    commands.modulate(copied, 7, modulation_tag(session, mine, 7))
    assert commands.refused_modulations == 3


def test_without_a_key_modulations_are_taken_as_before_and_a_bad_key_is_refused(tmp_path):
    commands, _ = core()
    assert commands.health().level == Level.OK
    gait_id = commands.set_gait(Command.SET, {**GAIT, 'frequency': 0.5}).gait_id
    Clock(commands).run(2.5)
    commands.modulate(Modulation(gait_id, 2, 0.6, 1.0, 0.1))
    assert commands.modulations == 1
    shared = tmp_path / 'shared.key'
    shared.write_text('00' * 32)
    shared.chmod(0o644)
    with pytest.raises(ValueError, match='the command key is readable by others'):
        core(command_key_file=str(shared))
