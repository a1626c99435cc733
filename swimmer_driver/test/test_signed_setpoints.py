"""The servo driver with the session's command key (`servo.driver.Driver` on a loop:// port
and a fake clock): it follows the setpoints signed with the key and none of an intruder's
that copies the gait id and stamps its setpoints ahead, unsigned or signed with another key;
the first refusal said in one line, every one counted."""

import math
from pathlib import Path

import pytest

from swimmer_driver.servo.driver import Driver
from swimmer_driver.servo.parameters import ServoDriverParams
from swimmer_driver.servo.source_gate import Signature
from swimmer_model.trust.command_key import CommandSigner, create_key, load_key

CALIBRATION_PATH = (
    Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'servos_3link.yaml'
)
JOINTS = ['joint_1', 'joint_2']
GAIT_ID = 'run-1/harmonic_3link-1'
AMPLITUDE = 0.3  # [rad] of the session's gait
INTRUDER_POSE = [1.1, -1.1]  # [rad] far outside it
AHEAD = 0.4  # [s] the intruder's stamps lead the clock
RUNNING = 2


class FakeClock:
    def __init__(self) -> None:
        self.t = 10.0

    def __call__(self) -> float:
        return self.t


def driver(clock: FakeClock, key_file: Path | str, **values) -> Driver:
    params = ServoDriverParams().model_dump() | {
        'calibration': str(CALIBRATION_PATH),
        'port': 'loop://',
        'arm_on_start': True,
        'gait_source': 'run-1',
        'command_key_file': str(key_file),
        **values,
    }
    return Driver(params, '/swimmer', lambda _: None, print, print, clock)


def send(d: Driver, signer: CommandSigner | None, stamp: float, position, cycle: int):
    """One setpoint stamped `stamp` [s] (tagged by `signer`, or unsigned); the driver's line."""
    stamp_ns = round(stamp * 1e9)
    velocity = [0.0, 0.0]
    tag = b''
    if signer is not None:
        tag = signer.setpoint_tag(stamp_ns, JOINTS, position, velocity, GAIT_ID, cycle, RUNNING)
    age = d.clock() - stamp
    signature = Signature(stamp_ns, cycle, RUNNING, tag)
    return d.take_setpoint(JOINTS, GAIT_ID, 2, position, age, velocity, signature)


@pytest.mark.parametrize('intruder_key', ['unsigned', 'another_key'])
def test_signed_setpoints_are_followed_and_an_intruders_never(tmp_path, intruder_key):
    clock = FakeClock()
    d = driver(clock, create_key(tmp_path / 'command.key'))
    session = CommandSigner(load_key(tmp_path / 'command.key'))
    intruder = None
    if intruder_key == 'another_key':
        intruder = CommandSigner(load_key(create_key(tmp_path / 'other.key')))
    d.gate.note_publishers([('gait_generator', '/swimmer'), ('intruder', '/')])
    frames, lines = [], []
    d.pump.on_written = frames.append
    for i in range(150):  # 3 s at 50 Hz: the generator's setpoint, then the intruder's
        clock.t += 0.01
        position = [AMPLITUDE * math.sin(0.5 * clock.t), -AMPLITUDE * math.cos(0.5 * clock.t)]
        lines.append(send(d, session, clock.t, position, i // 25))
        lines.append(send(d, intruder, clock.t + AHEAD, INTRUDER_POSE, i // 25))
        d.pump.send()
        clock.t += 0.01
        d.pump.send()
    angles = [w.command.commanded_angles for w in frames if w.command is not None]
    assert len(angles) == 300
    assert max(abs(a) for pose in angles for a in pose) <= AMPLITUDE + 1e-6  # 0 intruder frames
    values = d.status.values()
    assert values['drops_unsigned'] == 150
    assert values['setpoints'] == 150  # every one of the generator's submitted ...
    assert values['drops'] == 150  # ... and taken: only the intruder's dropped
    assert values['drops_foreign_gait'] == values['drops_foreign_publisher'] == 0
    said = [line for line in lines if line is not None]
    assert said == [
        f'setpoint refused: not signed by the session (gait id {GAIT_ID!r}); '
        'further ones only counted (drops_unsigned)'
    ]
    assert values['foreign_publishers'] == 1  # still noted for the diagnostics


def test_a_copied_signed_setpoint_moves_nothing_and_an_altered_one_is_unsigned(tmp_path):
    clock = FakeClock()
    d = driver(clock, create_key(tmp_path / 'command.key'))
    session = CommandSigner(load_key(tmp_path / 'command.key'))
    stamp_ns = round(clock.t * 1e9)
    tag = session.setpoint_tag(stamp_ns, JOINTS, [0.2, 0.1], [0.0, 0.0], GAIT_ID, 1, RUNNING)
    signature = Signature(stamp_ns, 1, RUNNING, tag)
    assert d.take_setpoint(JOINTS, GAIT_ID, 2, [0.2, 0.1], 0.0, [0.0, 0.0], signature) is None
    clock.t += 0.02
    newer = send(d, session, clock.t, [0.2, 0.2], 1)
    assert newer is None
    # The older message again (a replay) is older than the newest taken.
    again = d.take_setpoint(JOINTS, GAIT_ID, 2, [0.2, 0.1], 0.02, [0.0, 0.0], signature)
    assert again == 'setpoint dropped: out_of_order'
    # Any field changed under the copied tag: refused as unsigned.
    ahead = Signature(stamp_ns + 400_000_000, 1, RUNNING, tag)
    d.take_setpoint(JOINTS, GAIT_ID, 2, [0.2, 0.1], -0.38, [0.0, 0.0], ahead)
    d.take_setpoint(JOINTS, GAIT_ID, 2, [1.1, 0.1], 0.0, [0.0, 0.0], signature)
    d.take_setpoint(JOINTS, 'run-1/other-2', 2, [0.2, 0.1], 0.0, [0.0, 0.0], signature)
    assert d.take_setpoint(JOINTS, GAIT_ID, 2, [0.2, 0.1], 0.0) is None  # said once only
    assert d.status.values()['drops_unsigned'] == 4


def test_with_a_key_the_gait_id_no_longer_decides_and_without_one_it_does(tmp_path):
    clock = FakeClock()
    d = driver(clock, create_key(tmp_path / 'command.key'))
    session = CommandSigner(load_key(tmp_path / 'command.key'))
    stamp_ns = round(clock.t * 1e9)
    tag = session.setpoint_tag(stamp_ns, JOINTS, [0.1, 0.1], [], '', 0, 0)
    d.gate.note_publishers([('console', '/')])
    idle = Signature(stamp_ns, 0, 0, tag)  # an idle setpoint, signed, beside a foreign publisher
    assert d.take_setpoint(JOINTS, '', 2, [0.1, 0.1], 0.0, (), idle) is None
    plain = driver(FakeClock(), '')  # no key: the gait-id gate as before
    assert plain.take_setpoint(JOINTS, 'run-2/x', 1, [0.1, 0.1], 0.0) == (
        "setpoint refused: foreign_gait (gait id 'run-2/x')"
    )


def test_a_key_file_it_cannot_use_stops_the_start_in_one_line(tmp_path):
    shared = tmp_path / 'shared.key'
    shared.write_text('00' * 32)
    shared.chmod(0o644)
    with pytest.raises(ValueError, match=r'^\S+shared.key: the command key is readable by others'):
        driver(FakeClock(), shared)
    with pytest.raises(ValueError, match=r'^\S+missing.key: cannot read the command key'):
        driver(FakeClock(), tmp_path / 'missing.key')
