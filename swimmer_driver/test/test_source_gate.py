"""The setpoint source gate: the session's gait ids only; idle setpoints only while the
session's gait generator publishes alone; foreign publishers noted. Pure."""

from swimmer_driver.servo.core import DropReason
from swimmer_driver.servo.source_gate import SourceGate

NAMESPACE = '/swimmer'


def gate(source: str = 'run-1') -> SourceGate:
    return SourceGate(source, 'gait_generator', NAMESPACE)


def test_without_a_source_every_setpoint_passes():
    anyone = gate('')
    anyone.note_publishers([('console', '/')])
    assert anyone.refusal('', 5) is None
    assert anyone.refusal('other/gait', 5) is None


def test_only_the_sessions_gait_ids_pass():
    session = gate()
    assert session.refusal('run-1/forward', 1) is None
    assert session.refusal('run-1/forward', 3) is None  # a named gait is judged by its id
    assert session.refusal('run-2/forward', 1) is DropReason.FOREIGN_GAIT
    assert session.refusal('run-1', 1) is DropReason.FOREIGN_GAIT  # not '<source>/...'
    assert session.refusal('run-10/forward', 1) is DropReason.FOREIGN_GAIT


def test_idle_setpoints_only_while_the_generator_publishes_alone():
    session = gate()
    assert session.note_publishers([('gait_generator', NAMESPACE)]) == []
    assert session.refusal('', 1) is None
    assert session.refusal('', 0) is None
    assert session.refusal('', 2) is DropReason.FOREIGN_PUBLISHER  # before anyone is named


def test_foreign_publishers_are_named_once_and_refuse_idle_setpoints_until_gone():
    session = gate()
    seen = [('gait_generator', NAMESPACE), ('console', '/'), ('teleop', '/lab/')]
    assert session.note_publishers(seen) == ['/console', '/lab/teleop']
    assert session.foreign == {'/console', '/lab/teleop'}
    assert session.refusal('', 1) is DropReason.FOREIGN_PUBLISHER
    assert session.note_publishers(seen) == []  # named once
    assert session.refusal('run-1/forward', 3) is None
    # A gait generator of another namespace is foreign too.
    assert session.note_publishers([('gait_generator', '/other')]) == ['/other/gait_generator']
    assert session.note_publishers([('gait_generator', NAMESPACE)]) == []
    assert session.foreign == set()
    assert session.refusal('', 1) is None
