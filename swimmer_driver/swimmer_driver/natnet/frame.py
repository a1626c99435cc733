"""NAT_FRAMEOFDATA: one motion-capture frame (rigid bodies, markers, skeletons, assets,
analog data, timing)."""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, NamedTuple, TypeVar

from swimmer_driver.natnet.buffer import (
    FLOAT32,
    MIN_CSTRING,
    VEC3,
    PackBuffer,
    ParseBuffer,
    Quat,
    Vec3,
)
from swimmer_driver.natnet.messages import Message, MessageId
from swimmer_driver.natnet.version import Layout, Version, layout_of

T = TypeVar('T')

_RIGID_BODY = struct.Struct('<i3f4ffh')  # id, position, orientation, mean error, params
_MARKER = struct.Struct('<i3ffhf')  # id, position, size, params, residual
_SUFFIX = struct.Struct('<IIdQQQ')  # timecode, subframe, timestamp, three tick stamps
_PRECISION = struct.Struct('<II')  # precision timestamp seconds, fraction (4.1+)
_TAIL = struct.Struct('<hi')  # frame params, end-of-data tag

RIGID_BODY_TRACKING_VALID = 0x01  # rigid body params: tracked in this frame
FRAME_RECORDING = 0x01  # frame params: Motive is recording
FRAME_MODELS_CHANGED = 0x02  # frame params: the tracked model list changed
MARKER_OCCLUDED = 0x01
MARKER_POINT_CLOUD_SOLVED = 0x02
MARKER_MODEL_SOLVED = 0x04
MARKER_HAS_MODEL = 0x08
MARKER_UNLABELED = 0x10
MARKER_ACTIVE = 0x20


@dataclass(frozen=True, slots=True)
class RigidBody:
    """A rigid body's pose: position (m, Motive's frame, Y-up by default), orientation
    quaternion (qx, qy, qz, qw), mean marker error (m), tracking validity."""

    id: int
    position: Vec3
    orientation: Quat
    mean_error: float = 0.0
    tracking_valid: bool = True

    @classmethod
    def from_fields(cls, fields: tuple) -> RigidBody:
        body_id, x, y, z, qx, qy, qz, qw, error, params = fields
        return cls(
            body_id, (x, y, z), (qx, qy, qz, qw), error, bool(params & RIGID_BODY_TRACKING_VALID)
        )

    def write(self, out: PackBuffer) -> None:
        params = RIGID_BODY_TRACKING_VALID if self.tracking_valid else 0
        out.pack(_RIGID_BODY, self.id, *self.position, *self.orientation, self.mean_error, params)


@dataclass(frozen=True, slots=True)
class LabeledMarker:
    """A labeled marker: id (model id << 16 | marker id), position (m), size (m), params
    flags, residual (m)."""

    id: int
    position: Vec3
    size: float = 0.0
    params: int = 0
    residual: float = 0.0

    @classmethod
    def from_fields(cls, fields: tuple) -> LabeledMarker:
        marker_id, x, y, z, size, params, residual = fields
        return cls(marker_id, (x, y, z), size, params, residual)

    def write(self, out: PackBuffer) -> None:
        out.pack(_MARKER, self.id, *self.position, self.size, self.params, self.residual)

    @property
    def model_id(self) -> int:
        return (self.id >> 16) & 0xFFFF

    @property
    def marker_id(self) -> int:
        return self.id & 0xFFFF

    @property
    def occluded(self) -> bool:
        return bool(self.params & MARKER_OCCLUDED)

    @property
    def point_cloud_solved(self) -> bool:
        return bool(self.params & MARKER_POINT_CLOUD_SOLVED)

    @property
    def model_solved(self) -> bool:
        return bool(self.params & MARKER_MODEL_SOLVED)

    @property
    def has_model(self) -> bool:
        return bool(self.params & MARKER_HAS_MODEL)

    @property
    def unlabeled(self) -> bool:
        return bool(self.params & MARKER_UNLABELED)

    @property
    def active(self) -> bool:
        return bool(self.params & MARKER_ACTIVE)


@dataclass(frozen=True, slots=True)
class MarkerSet:
    """A named marker set's marker positions (m)."""

    name: str
    markers: tuple[Vec3, ...] = ()


@dataclass(frozen=True, slots=True)
class Skeleton:
    """A skeleton's bones as rigid bodies."""

    id: int
    rigid_bodies: tuple[RigidBody, ...] = ()


@dataclass(frozen=True, slots=True)
class Asset:
    """An asset (NatNet 4.1+): its rigid bodies and markers."""

    id: int
    rigid_bodies: tuple[RigidBody, ...] = ()
    markers: tuple[LabeledMarker, ...] = ()


@dataclass(frozen=True, slots=True)
class AnalogData:
    """A force plate's or device's samples this frame: one tuple of values per channel."""

    id: int
    channels: tuple[tuple[float, ...], ...] = ()


class Timecode(NamedTuple):
    """SMPTE timecode packed as hours, minutes, seconds, frames (one byte each), and subframe."""

    value: int = 0
    subframe: int = 0

    @property
    def hours(self) -> int:
        return (self.value >> 24) & 0xFF

    @property
    def minutes(self) -> int:
        return (self.value >> 16) & 0xFF

    @property
    def seconds(self) -> int:
        return (self.value >> 8) & 0xFF

    @property
    def frames(self) -> int:
        return self.value & 0xFF

    def __str__(self) -> str:
        """HH:MM:SS:FF.subframe, as OptiTrack's TimecodeStringify prints it."""
        fields = (self.hours, self.minutes, self.seconds, self.frames, self.subframe)
        return '{:2d}:{:2d}:{:2d}:{:2d}.{:d}'.format(*fields).replace(' ', '0')


@dataclass(frozen=True, slots=True)
class Frame(Message):
    """NAT_FRAMEOFDATA: everything Motive streams for one camera frame.

    `timestamp` is Motive's software time (s). The tick stamps count the server's
    high-resolution clock (ServerInfo.clock_frequency_hz): camera mid-exposure, camera data
    received, and transmission. The precision timestamp (seconds, fraction; NatNet 4.1+) is
    zero unless Motive has a PTP/precision clock.
    """

    MESSAGE_ID: ClassVar[MessageId] = MessageId.FRAME_OF_DATA
    frame_number: int
    rigid_bodies: tuple[RigidBody, ...] = ()
    marker_sets: tuple[MarkerSet, ...] = ()
    unlabeled_markers: tuple[Vec3, ...] = ()
    skeletons: tuple[Skeleton, ...] = ()
    assets: tuple[Asset, ...] = ()
    labeled_markers: tuple[LabeledMarker, ...] = ()
    force_plates: tuple[AnalogData, ...] = ()
    devices: tuple[AnalogData, ...] = ()
    timecode: Timecode = Timecode()
    timestamp: float = 0.0
    camera_mid_exposure: int = 0
    camera_data_received: int = 0
    transmit: int = 0
    precision_seconds: int = 0
    precision_fraction: int = 0
    params: int = 0

    @property
    def is_recording(self) -> bool:
        return bool(self.params & FRAME_RECORDING)

    @property
    def tracked_models_changed(self) -> bool:
        """Motive's model list changed: the data descriptions should be requested again."""
        return bool(self.params & FRAME_MODELS_CHANGED)

    def software_latency(self, clock_frequency_hz: int) -> float:
        """Seconds from the camera data reaching Motive to transmission."""
        return (self.transmit - self.camera_data_received) / clock_frequency_hz

    def system_latency(self, clock_frequency_hz: int) -> float:
        """Seconds from the middle of the camera exposure to transmission."""
        return (self.transmit - self.camera_mid_exposure) / clock_frequency_hz

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> Frame:
        layout = layout_of(version)
        frame_number = buf.int32('frame number')
        marker_sets = _read_section(buf, layout, 'marker set', 4 + MIN_CSTRING, _read_marker_sets)
        unlabeled = _read_section(buf, layout, 'unlabeled marker', VEC3.size, _read_vec3s)
        bodies = _read_section(buf, layout, 'rigid body', _RIGID_BODY.size, _read_rigid_bodies)
        skeletons = _read_section(buf, layout, 'skeleton', 8, _read_skeletons)
        assets = _read_section(buf, layout, 'asset', 12, _read_assets) if layout.assets else ()
        labeled = _read_section(buf, layout, 'labeled marker', _MARKER.size, _read_markers)
        force_plates = _read_section(buf, layout, 'force plate', 8, _read_force_plates)
        devices = _read_section(buf, layout, 'device', 8, _read_devices)
        timecode, subframe, timestamp, mid, received, transmit = buf.unpack(_SUFFIX, 'frame suffix')
        precision = (
            buf.unpack(_PRECISION, 'precision timestamp') if layout.precision_timestamp else (0, 0)
        )
        params, _end_of_data = buf.unpack(_TAIL, 'frame params and end-of-data tag')
        return cls(
            frame_number,
            bodies,
            marker_sets,
            unlabeled,
            skeletons,
            assets,
            labeled,
            force_plates,
            devices,
            Timecode(timecode, subframe),
            timestamp,
            mid,
            received,
            transmit,
            precision[0],
            precision[1],
            params,
        )

    def write(self, out: PackBuffer, version: Version) -> None:
        """Encode; assets and the precision timestamp are dropped before NatNet 4.1."""
        layout = layout_of(version)
        out.int32(self.frame_number)
        _write_section(out, layout, self.marker_sets, _write_marker_set)
        _write_section(out, layout, self.unlabeled_markers, PackBuffer.vec3)
        _write_section(out, layout, self.rigid_bodies, _write_item)
        _write_section(out, layout, self.skeletons, _write_skeleton)
        if layout.assets:
            _write_section(out, layout, self.assets, _write_asset)
        _write_section(out, layout, self.labeled_markers, _write_item)
        _write_section(out, layout, self.force_plates, _write_analog)
        _write_section(out, layout, self.devices, _write_analog)
        out.pack(
            _SUFFIX,
            self.timecode.value,
            self.timecode.subframe,
            self.timestamp,
            self.camera_mid_exposure,
            self.camera_data_received,
            self.transmit,
        )
        if layout.precision_timestamp:
            out.pack(_PRECISION, self.precision_seconds, self.precision_fraction)
        out.pack(_TAIL, self.params, 0)


def _read_section(
    buf: ParseBuffer,
    layout: Layout,
    what: str,
    min_item_size: int,
    read_items: Callable[[ParseBuffer, int], tuple[T, ...]],
) -> tuple[T, ...]:
    """Read an int32 item count, the section's int32 byte count (4.1+), then the items; in
    4.1+ the items must fill the byte count exactly."""
    offset = buf.offset
    count = buf.int32(f'{what} count')
    if not layout.section_sizes:
        buf.check_count(count, min_item_size, what, offset)
        return read_items(buf, count)
    section = buf.section(buf.int32(f'{what} byte count'), f'{what} section')
    section.check_count(count, min_item_size, what, offset)
    items = read_items(section, count)
    section.expect_end(f'the {count} items of the {what} section')
    return items


def _write_section(
    out: PackBuffer, layout: Layout, items: Sequence[T], write_item: Callable[[PackBuffer, T], None]
) -> None:
    out.int32(len(items))
    position = out.begin_size() if layout.section_sizes else -1
    for item in items:
        write_item(out, item)
    if layout.section_sizes:
        out.end_size(position)


def _read_vec3s(buf: ParseBuffer, count: int) -> tuple[Vec3, ...]:
    return tuple(buf.unpack_array(VEC3, count, 'marker positions'))


def _read_rigid_bodies(buf: ParseBuffer, count: int) -> tuple[RigidBody, ...]:
    return tuple(map(RigidBody.from_fields, buf.unpack_array(_RIGID_BODY, count, 'rigid bodies')))


def _read_markers(buf: ParseBuffer, count: int) -> tuple[LabeledMarker, ...]:
    return tuple(map(LabeledMarker.from_fields, buf.unpack_array(_MARKER, count, 'markers')))


def _read_marker_sets(buf: ParseBuffer, count: int) -> tuple[MarkerSet, ...]:
    return tuple(
        MarkerSet(buf.cstring('marker set name'), _read_vec3s(buf, buf.count('marker', VEC3.size)))
        for _ in range(count)
    )


def _read_skeletons(buf: ParseBuffer, count: int) -> tuple[Skeleton, ...]:
    return tuple(
        Skeleton(
            buf.int32('skeleton id'),
            _read_rigid_bodies(buf, buf.count('skeleton rigid body', _RIGID_BODY.size)),
        )
        for _ in range(count)
    )


def _read_assets(buf: ParseBuffer, count: int) -> tuple[Asset, ...]:
    return tuple(
        Asset(
            buf.int32('asset id'),
            _read_rigid_bodies(buf, buf.count('asset rigid body', _RIGID_BODY.size)),
            _read_markers(buf, buf.count('asset marker', _MARKER.size)),
        )
        for _ in range(count)
    )


def _read_analog(buf: ParseBuffer, count: int, what: str) -> tuple[AnalogData, ...]:
    items = []
    for _ in range(count):
        item_id = buf.int32(f'{what} id')
        channels = []
        for _ in range(buf.count(f'{what} channel', 4)):
            samples = buf.count(f'{what} sample', FLOAT32.size)
            channels.append(buf.unpack(struct.Struct(f'<{samples}f'), f'{what} samples'))
        items.append(AnalogData(item_id, tuple(channels)))
    return tuple(items)


def _read_force_plates(buf: ParseBuffer, count: int) -> tuple[AnalogData, ...]:
    return _read_analog(buf, count, 'force plate')


def _read_devices(buf: ParseBuffer, count: int) -> tuple[AnalogData, ...]:
    return _read_analog(buf, count, 'device')


def _write_item(out: PackBuffer, item: RigidBody | LabeledMarker) -> None:
    item.write(out)


def _write_marker_set(out: PackBuffer, marker_set: MarkerSet) -> None:
    out.cstring(marker_set.name)
    out.int32(len(marker_set.markers))
    for marker in marker_set.markers:
        out.vec3(marker)


def _write_skeleton(out: PackBuffer, skeleton: Skeleton) -> None:
    out.int32(skeleton.id)
    out.int32(len(skeleton.rigid_bodies))
    for body in skeleton.rigid_bodies:
        body.write(out)


def _write_asset(out: PackBuffer, asset: Asset) -> None:
    out.int32(asset.id)
    out.int32(len(asset.rigid_bodies))
    for body in asset.rigid_bodies:
        body.write(out)
    out.int32(len(asset.markers))
    for marker in asset.markers:
        marker.write(out)


def _write_analog(out: PackBuffer, item: AnalogData) -> None:
    out.int32(item.id)
    out.int32(len(item.channels))
    for samples in item.channels:
        out.int32(len(samples))
        out.pack(struct.Struct(f'<{len(samples)}f'), *samples)
