"""Fast decoding of the fields the analysis reads from the two high-rate swimmer_msgs types.

An hour at 100 Hz is 360,000 SwimmerStates; the generic decoder (mcap-ros2-support, which
builds every nested LinkPose) takes about 100 us each. These read only the leading fields
straight from the CDR bytes (XCDR1 as ROS 2 writes it: 4-byte encapsulation header, each
primitive aligned to its size from the end of that header), a few microseconds each. They are
used only when the schema in the file declares exactly the expected leading fields; otherwise
the caller falls back to the generic decoder. Pure Python.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from types import SimpleNamespace

from mcap.records import Schema

from swimmer_model.recording.message_schemas import SEPARATOR

ORIGIN = 4  # CDR alignment is counted from the end of the encapsulation header
STATE_FIELDS = (
    ('std_msgs/Header', 'header'),
    ('uint64', 'frame_number'),
    ('bool', 'valid'),
    ('geometry_msgs/Pose2D', 'body_pose'),
    ('geometry_msgs/Twist', 'body_velocity'),
    ('string[]', 'joint_names'),
    ('float64[]', 'joint_angles'),
    ('float64[]', 'joint_rates'),
)
SETPOINT_FIELDS = (
    ('std_msgs/Header', 'header'),
    ('string[]', 'name'),
    ('float64[]', 'position'),
    ('float64[]', 'velocity'),
    ('float64', 'phase'),
    ('uint32', 'cycle'),
    ('string', 'gait_id'),
    ('uint8', 'state'),
)
GAIT_FIELD = ('Gait', 'gait')
GAIT_FIELDS = (
    ('uint8', 'family'),
    ('float64', 'amplitude'),
    ('float64', 'frequency'),
    ('float64', 'phase'),
    ('float64', 'offset'),
    ('float64[]', 'amplitudes'),
    ('float64[]', 'phases'),
    ('float64[]', 'offsets'),
    ('uint32', 'ramp_cycles'),
    ('uint32', 'cycles'),
)


def fields(text: str, name: str | None = None) -> list[tuple[str, str]]:
    """(type, name) of the fields (not constants) of the top-level message of a ros2msg
    schema, or of its dependency `name` (e.g. 'swimmer_msgs/Gait')."""
    blocks = text.split(f'{SEPARATOR}\n')
    if name is not None:
        header = f'MSG: {name}\n'
        blocks = [b[len(header) :] for b in blocks[1:] if b.startswith(header)]
        if not blocks:
            return []
    out = []
    for line in blocks[0].splitlines():
        words = line.split('#', 1)[0].split()
        if len(words) >= 2 and '=' not in ''.join(words[1:]):
            out.append((words[0], words[1]))
    return out


_FORMATS = {
    endian: {code: struct.Struct(endian + code) for code in ('I', 'i', 'Q', 'd')} for endian in '<>'
}


class _Cursor:
    """Reads CDR primitives in order from one message."""

    __slots__ = ('data', 'pos', 'e', 'f')

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = ORIGIN
        self.e = '<' if data[1] & 1 else '>'
        self.f = _FORMATS[self.e]

    def _take(self, code: str, size: int):
        pos = self.pos + (-(self.pos - ORIGIN)) % size
        self.pos = pos + size
        return self.f[code].unpack_from(self.data, pos)[0]

    def u8(self) -> int:
        value = self.data[self.pos]
        self.pos += 1
        return value

    def u32(self) -> int:
        pos = self.pos + (-(self.pos - ORIGIN)) % 4
        self.pos = pos + 4
        return self.f['I'].unpack_from(self.data, pos)[0]

    def i32(self) -> int:
        return self._take('i', 4)

    def u64(self) -> int:
        return self._take('Q', 8)

    def f64(self) -> float:
        return self._take('d', 8)

    def f64s(self, count: int | None = None) -> tuple[float, ...]:
        n = self.u32() if count is None else count
        if n == 0:
            return ()
        pos = self.pos + (-(self.pos - ORIGIN)) % 8
        self.pos = pos + 8 * n
        return struct.unpack_from(f'{self.e}{n}d', self.data, pos)

    def string(self) -> str:
        n = self.u32()
        value = self.data[self.pos : self.pos + n - 1].decode()
        self.pos += n
        return value

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.u32())]

    def header(self) -> SimpleNamespace:
        sec, nanosec = self.i32(), self.u32()
        return SimpleNamespace(
            stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id=self.string()
        )


def _state(data: bytes) -> SimpleNamespace:
    c = _Cursor(data)
    header, frame, valid = c.header(), c.u64(), bool(c.u8())
    x, y, theta = c.f64s(3)
    c.f64s(6)  # body velocity
    return SimpleNamespace(
        header=header,
        frame_number=frame,
        valid=valid,
        body_pose=SimpleNamespace(x=x, y=y, theta=theta),
        joint_names=c.strings(),
        joint_angles=c.f64s(),
        joint_rates=c.f64s(),
    )


def _setpoints(with_gait: bool) -> Callable[[bytes], SimpleNamespace]:
    def decode(data: bytes) -> SimpleNamespace:
        c = _Cursor(data)
        msg = SimpleNamespace(
            header=c.header(),
            name=c.strings(),
            position=c.f64s(),
            velocity=c.f64s(),
            phase=c.f64(),
            cycle=c.u32(),
            gait_id=c.string(),
            state=c.u8(),
        )
        if with_gait:
            family = c.u8()
            amplitude, frequency, phase, offset = c.f64s(4)
            msg.gait = SimpleNamespace(
                family=family,
                amplitude=amplitude,
                frequency=frequency,
                phase=phase,
                offset=offset,
                amplitudes=c.f64s(),
                phases=c.f64s(),
                offsets=c.f64s(),
                ramp_cycles=c.u32(),
                cycles=c.u32(),
            )
        return msg

    return decode


def fast_decoder(schema: Schema | None) -> Callable[[bytes], SimpleNamespace] | None:
    """A decoder of the leading fields for SwimmerState and JointSetpoints schemas that
    declare them as expected; None for anything else."""
    if schema is None or schema.encoding != 'ros2msg':
        return None
    text = schema.data.decode('utf-8', 'replace')
    top = fields(text)
    if schema.name == 'swimmer_msgs/msg/SwimmerState' and tuple(top[:8]) == STATE_FIELDS:
        return _state
    if schema.name == 'swimmer_msgs/msg/JointSetpoints' and tuple(top[:8]) == SETPOINT_FIELDS:
        if len(top) == 8:
            return _setpoints(False)
        if top[8] == GAIT_FIELD and tuple(fields(text, 'swimmer_msgs/Gait')) == GAIT_FIELDS:
            return _setpoints(True)
    return None
