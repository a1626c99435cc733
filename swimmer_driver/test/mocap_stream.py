"""A known 3-link swimmer motion as NatNet frames, and the ways a stream goes bad: test helper.

Rigid bodies carry the exact truth (no marker noise), in Motive's Y-up frame, so a bridge
that handles a frame right gives joint angles within float32 rounding of the gait's.
"""

from __future__ import annotations

import math
import random
import struct
from dataclasses import replace
from pathlib import Path

import numpy as np

from swimmer_driver.mocap.mapping import MocapMapping, RigidBodyEntry
from swimmer_driver.natnet.frame import Frame, RigidBody
from swimmer_driver.natnet.model_def import ModelDefinitions, RigidBodyDescription
from swimmer_driver.natnet.packet import encode_packet
from swimmer_driver.natnet.version import Version
from swimmer_model.config.robot import load_robot
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics import se2
from swimmer_model.physics.kinematics import link_poses

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
RATE = 100.0  # [Hz]
IDS = (11, 12, 13)
NAMES = ('link_1', 'link_2', 'link_3')
VERSION = Version(4, 1)
ANGLE_TOLERANCE = 1e-4  # [rad] float32 quaternions on the wire
POSITION_TOLERANCE = 1e-5  # [m]
DEFINITIONS = ModelDefinitions(
    tuple(RigidBodyDescription(n, i) for n, i in zip(NAMES, IDS, strict=True))
)
MAPPING = MocapMapping(
    'y', tuple(RigidBodyEntry(link=k, name=NAMES[k], id=IDS[k]) for k in range(3))
)
RIGID_BODY_COUNT_OFFSET = 24  # 4.1: header, frame number, marker sets and unlabeled sections
TIMESTAMP_FROM_END = 2 + 4 + 8 + 8 + 8 + 8 + 8  # params, tag, precision, three ticks, time


class Motion:
    """Base pose drifting and turning, the 3-link gait at 0.5 Hz: truth per frame number."""

    def __init__(self) -> None:
        self.swimmer = load_robot(ROBOT).swimmer
        self.gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * 0.5)

    @staticmethod
    def time(frame: int) -> float:
        return frame / RATE

    def links(self, frame: int) -> np.ndarray:
        """(3, 3) link poses x, y, yaw in the pool frame."""
        t = self.time(frame)
        base = np.array([2.0 + 0.05 * t, 0.75 + 0.03 * math.sin(2.0 * t), 2.9 + 1.5 * t])
        return se2.compose(base, link_poses(self.swimmer, self.gait.theta(t)))

    def theta(self, frame: int) -> np.ndarray:
        return np.asarray(self.gait.theta(self.time(frame)), dtype=float)

    def frame(self, frame: int) -> Frame:
        bodies = tuple(
            RigidBody(
                body_id, (x, 0.02, -y), (0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)), 3e-4
            )
            for body_id, (x, y, yaw) in zip(IDS, self.links(frame).tolist(), strict=True)
        )
        return Frame(
            frame,
            rigid_bodies=bodies,
            timestamp=self.time(frame),
            camera_mid_exposure=1_000_000 * frame,
            camera_data_received=1_000_000 * frame + 2_000_000,
            transmit=1_000_000 * frame + 3_000_000,
        )

    def packet(self, frame: int) -> bytes:
        return encode_packet(self.frame(frame), VERSION)


def about_y(yaw: float) -> tuple[float, float, float, float]:
    """Motive's quaternion of a pool yaw (a rotation about Motive's +y axis)."""
    return 0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)


def _body(frame: Frame, index: int, **changes) -> Frame:
    bodies = list(frame.rigid_bodies)
    bodies[index] = replace(bodies[index], **changes)
    return replace(frame, rigid_bodies=tuple(bodies))


def flipped(frame: Frame, index: int) -> Frame:
    """Motive's 180-degree flip of a symmetric marker set: the body turned half a turn."""
    qx, qy, qz, qw = frame.rigid_bodies[index].orientation
    return _body(frame, index, orientation=(-qz, qw, qx, -qy))  # q * (0, 1, 0, 0): about y


BAD_KINDS = (
    'nan timestamp',
    'inf timestamp',
    'negative timestamp',
    'nan quaternion',
    'inf quaternion',
    'zero quaternion',
    'nan position',
    'huge position',
    'flip',
    'duplicate id',
    'wrong count',
    'truncated',
    'frame number jump',
    'stale frame',
)


def bad_packet(kind: str, motion: Motion, frame: int, rng: random.Random) -> bytes:
    """A bad version of frame `frame`'s packet, of one kind of BAD_KINDS."""
    good = motion.frame(frame)
    link = rng.randrange(3)
    big = rng.choice((math.inf, -math.inf))
    frames = {
        'nan timestamp': lambda: replace(good, timestamp=math.nan),
        'inf timestamp': lambda: replace(good, timestamp=big),
        'negative timestamp': lambda: replace(good, timestamp=-1.0),
        'nan quaternion': lambda: _body(good, link, orientation=(math.nan, 0.0, 0.0, 1.0)),
        'inf quaternion': lambda: _body(good, link, orientation=(0.0, big, 0.0, 0.5)),
        'zero quaternion': lambda: _body(good, link, orientation=(0.0, 0.0, 0.0, 0.0)),
        'nan position': lambda: _body(good, link, position=(math.nan, 0.0, 0.0)),
        'huge position': lambda: _body(good, link, position=(3e30, 0.0, 0.0)),
        'flip': lambda: flipped(good, link),
        'duplicate id': lambda: _body(good, (link + 1) % 3, id=IDS[link]),
        'frame number jump': lambda: replace(good, frame_number=frame + 100_000),
        'stale frame': lambda: motion.frame(max(frame - 5, 0)),
    }
    if kind in frames:
        return encode_packet(frames[kind](), VERSION)
    packet = bytearray(motion.packet(frame))
    if kind == 'wrong count':
        count = struct.unpack_from('<i', packet, RIGID_BODY_COUNT_OFFSET)[0]
        struct.pack_into('<i', packet, RIGID_BODY_COUNT_OFFSET, count + rng.choice((-2, -1, 1, 7)))
        return bytes(packet)
    if kind == 'truncated':
        return bytes(packet[: rng.randrange(1, len(packet))])
    raise ValueError(kind)


def mutated(packet: bytes, rng: random.Random) -> bytes:
    """A random corruption of a packet: flipped bytes, NaN/inf/huge floats at any offset,
    a truncation, trailing bytes, or a different size in the header."""
    data = bytearray(packet)
    kind = rng.randrange(6)
    if kind == 0:
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    elif kind == 1:
        value = rng.choice((math.nan, math.inf, -math.inf, 3e38, -3e38, 1e-30))
        struct.pack_into('<f', data, rng.randrange(4, len(data) - 3), value)
    elif kind == 2:
        value = rng.choice((math.nan, math.inf, -math.inf, 1e300, -5.0, rng.uniform(0, 1e6)))
        struct.pack_into('<d', data, len(data) - TIMESTAMP_FROM_END, value)
    elif kind == 3:
        del data[rng.randrange(len(data)) :]
    elif kind == 4:
        data += rng.randbytes(rng.randint(1, 40))
    else:
        struct.pack_into('<H', data, 2, rng.randrange(1 << 16))
    return bytes(data)
