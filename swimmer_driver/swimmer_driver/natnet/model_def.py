"""NAT_MODELDEF: the data descriptions (marker sets, rigid bodies, skeletons, force plates,
devices, cameras, assets) that give names to the ids streamed in frames."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

from swimmer_driver.natnet.buffer import MIN_CSTRING, VEC3, PackBuffer, ParseBuffer, Quat, Vec3
from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.messages import Message, MessageId
from swimmer_driver.natnet.version import Layout, Version, layout_of

FORCE_PLATE_CAL_SIZE = 12  # the calibration matrix is 12 x 12
FORCE_PLATE_CORNERS = 4  # corner points, 3 coordinates each
MIN_RIGID_BODY_DESCRIPTION = MIN_CSTRING + 4 + 4 + 12 + 4  # name, id, parent, offset, markers
_CAL_ROW = struct.Struct(f'<{FORCE_PLATE_CAL_SIZE}f')


class DataType(IntEnum):
    """Data description type tags."""

    MARKER_SET = 0
    RIGID_BODY = 1
    SKELETON = 2
    FORCE_PLATE = 3
    DEVICE = 4
    CAMERA = 5
    ASSET = 6


def _read_names(buf: ParseBuffer, what: str) -> tuple[str, ...]:
    count = buf.count(what, MIN_CSTRING)
    return tuple(buf.cstring(what) for _ in range(count))


def _write_names(out: PackBuffer, names: tuple[str, ...]) -> None:
    out.int32(len(names))
    for name in names:
        out.cstring(name)


@dataclass(frozen=True)
class MarkerSetDescription:
    """A named set of markers (a model's markers, or Motive's 'all')."""

    DATA_TYPE: ClassVar[DataType] = DataType.MARKER_SET
    name: str
    marker_names: tuple[str, ...] = ()

    @classmethod
    def read(cls, buf: ParseBuffer, layout: Layout) -> MarkerSetDescription:
        return cls(buf.cstring('marker set name'), _read_names(buf, 'marker set marker name'))

    def write(self, out: PackBuffer, layout: Layout) -> None:
        out.cstring(self.name)
        _write_names(out, self.marker_names)


@dataclass(frozen=True)
class RigidBodyMarker:
    """A marker of a rigid body: offset from the body (m), active label, name (NatNet 4.0+)."""

    offset: Vec3
    active_label: int = 0
    name: str = ''


@dataclass(frozen=True)
class RigidBodyDescription:
    """A rigid body: name, streaming id, parent id (-1 for none), offset from parent (m),
    orientation relative to the parent (qx, qy, qz, qw; on the wire from NatNet 4.2)."""

    DATA_TYPE: ClassVar[DataType] = DataType.RIGID_BODY
    name: str
    id: int
    parent_id: int = -1
    offset: Vec3 = (0.0, 0.0, 0.0)
    markers: tuple[RigidBodyMarker, ...] = ()
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)

    @classmethod
    def read(cls, buf: ParseBuffer, layout: Layout) -> RigidBodyDescription:
        name = buf.cstring('rigid body name')
        body_id = buf.int32('rigid body id')
        parent_id = buf.int32('rigid body parent id')
        offset = buf.vec3('rigid body offset')
        orientation = (
            buf.quat('rigid body orientation')
            if layout.rigid_body_orientation
            else (0.0, 0.0, 0.0, 1.0)
        )
        count = buf.count('rigid body marker', 12 + 4)
        offsets = buf.unpack_array(VEC3, count, 'rigid body marker offsets')
        labels = [buf.int32('rigid body marker active label') for _ in range(count)]
        names = [
            buf.cstring('rigid body marker name') if layout.rigid_body_marker_names else ''
            for _ in range(count)
        ]
        markers = tuple(map(RigidBodyMarker, offsets, labels, names))
        return cls(name, body_id, parent_id, offset, markers, orientation)

    def write(self, out: PackBuffer, layout: Layout) -> None:
        out.cstring(self.name)
        out.int32(self.id)
        out.int32(self.parent_id)
        out.vec3(self.offset)
        if layout.rigid_body_orientation:
            out.quat(self.orientation)
        out.int32(len(self.markers))
        for marker in self.markers:
            out.vec3(marker.offset)
        for marker in self.markers:
            out.int32(marker.active_label)
        if layout.rigid_body_marker_names:
            for marker in self.markers:
                out.cstring(marker.name)


def _read_rigid_bodies(buf: ParseBuffer, layout: Layout) -> tuple[RigidBodyDescription, ...]:
    count = buf.count('rigid body description', MIN_RIGID_BODY_DESCRIPTION)
    return tuple(RigidBodyDescription.read(buf, layout) for _ in range(count))


def _write_rigid_bodies(
    out: PackBuffer, bodies: tuple[RigidBodyDescription, ...], layout: Layout
) -> None:
    out.int32(len(bodies))
    for body in bodies:
        body.write(out, layout)


@dataclass(frozen=True)
class SkeletonDescription:
    """A skeleton: name, id and its bones as rigid body descriptions."""

    DATA_TYPE: ClassVar[DataType] = DataType.SKELETON
    name: str
    id: int
    rigid_bodies: tuple[RigidBodyDescription, ...] = ()

    @classmethod
    def read(cls, buf: ParseBuffer, layout: Layout) -> SkeletonDescription:
        name = buf.cstring('skeleton name')
        skeleton_id = buf.int32('skeleton id')
        return cls(name, skeleton_id, _read_rigid_bodies(buf, layout))

    def write(self, out: PackBuffer, layout: Layout) -> None:
        out.cstring(self.name)
        out.int32(self.id)
        _write_rigid_bodies(out, self.rigid_bodies, layout)


@dataclass(frozen=True)
class ForcePlateDescription:
    """A force plate: geometry (m), 12x12 calibration matrix, corners, channel names."""

    DATA_TYPE: ClassVar[DataType] = DataType.FORCE_PLATE
    id: int
    serial_number: str
    width: float
    length: float
    origin: Vec3
    calibration_matrix: tuple[tuple[float, ...], ...]
    corners: tuple[Vec3, ...]
    plate_type: int
    channel_data_type: int
    channel_names: tuple[str, ...] = ()

    @classmethod
    def read(cls, buf: ParseBuffer, layout: Layout) -> ForcePlateDescription:
        plate_id = buf.int32('force plate id')
        serial = buf.cstring('force plate serial number')
        width = buf.float32('force plate width')
        length = buf.float32('force plate length')
        origin = buf.vec3('force plate origin')
        matrix = tuple(
            buf.unpack(_CAL_ROW, 'force plate calibration matrix')
            for _ in range(FORCE_PLATE_CAL_SIZE)
        )
        corners = tuple(buf.unpack_array(VEC3, FORCE_PLATE_CORNERS, 'force plate corners'))
        plate_type = buf.int32('force plate type')
        channel_data_type = buf.int32('force plate channel data type')
        names = _read_names(buf, 'force plate channel name')
        return cls(
            plate_id,
            serial,
            width,
            length,
            origin,
            matrix,
            corners,
            plate_type,
            channel_data_type,
            names,
        )

    def write(self, out: PackBuffer, layout: Layout) -> None:
        if len(self.calibration_matrix) != FORCE_PLATE_CAL_SIZE:
            raise ValueError(f'calibration matrix needs {FORCE_PLATE_CAL_SIZE} rows')
        if len(self.corners) != FORCE_PLATE_CORNERS:
            raise ValueError(f'a force plate has {FORCE_PLATE_CORNERS} corners')
        out.int32(self.id)
        out.cstring(self.serial_number)
        out.float32(self.width)
        out.float32(self.length)
        out.vec3(self.origin)
        for row in self.calibration_matrix:
            out.pack(_CAL_ROW, *row)
        for corner in self.corners:
            out.vec3(corner)
        out.int32(self.plate_type)
        out.int32(self.channel_data_type)
        _write_names(out, self.channel_names)


@dataclass(frozen=True)
class DeviceDescription:
    """An analog device (e.g. a DAQ): id, names, type and channel names."""

    DATA_TYPE: ClassVar[DataType] = DataType.DEVICE
    id: int
    name: str
    serial_number: str
    device_type: int
    channel_data_type: int
    channel_names: tuple[str, ...] = ()

    @classmethod
    def read(cls, buf: ParseBuffer, layout: Layout) -> DeviceDescription:
        return cls(
            id=buf.int32('device id'),
            name=buf.cstring('device name'),
            serial_number=buf.cstring('device serial number'),
            device_type=buf.int32('device type'),
            channel_data_type=buf.int32('device channel data type'),
            channel_names=_read_names(buf, 'device channel name'),
        )

    def write(self, out: PackBuffer, layout: Layout) -> None:
        out.int32(self.id)
        out.cstring(self.name)
        out.cstring(self.serial_number)
        out.int32(self.device_type)
        out.int32(self.channel_data_type)
        _write_names(out, self.channel_names)


@dataclass(frozen=True)
class CameraDescription:
    """A camera: name, position (m) and orientation quaternion (qx, qy, qz, qw)."""

    DATA_TYPE: ClassVar[DataType] = DataType.CAMERA
    name: str
    position: Vec3
    orientation: Quat

    @classmethod
    def read(cls, buf: ParseBuffer, layout: Layout) -> CameraDescription:
        return cls(
            buf.cstring('camera name'), buf.vec3('camera position'), buf.quat('camera orientation')
        )

    def write(self, out: PackBuffer, layout: Layout) -> None:
        out.cstring(self.name)
        out.vec3(self.position)
        out.quat(self.orientation)


@dataclass(frozen=True)
class MarkerDescription:
    """A marker of an asset: name, id, initial position (m), size (m), params."""

    name: str
    id: int
    position: Vec3
    size: float
    params: int = 0

    @classmethod
    def read(cls, buf: ParseBuffer) -> MarkerDescription:
        return cls(
            buf.cstring('asset marker name'),
            buf.int32('asset marker id'),
            buf.vec3('asset marker position'),
            buf.float32('asset marker size'),
            buf.int16('asset marker params'),
        )

    def write(self, out: PackBuffer) -> None:
        out.cstring(self.name)
        out.int32(self.id)
        out.vec3(self.position)
        out.float32(self.size)
        out.int16(self.params)


@dataclass(frozen=True)
class AssetDescription:
    """An asset (NatNet 4.1, e.g. a trained marker set): rigid bodies and markers."""

    DATA_TYPE: ClassVar[DataType] = DataType.ASSET
    name: str
    asset_type: int
    id: int
    rigid_bodies: tuple[RigidBodyDescription, ...] = ()
    markers: tuple[MarkerDescription, ...] = ()

    @classmethod
    def read(cls, buf: ParseBuffer, layout: Layout) -> AssetDescription:
        name = buf.cstring('asset name')
        asset_type = buf.int32('asset type')
        asset_id = buf.int32('asset id')
        bodies = _read_rigid_bodies(buf, layout)
        count = buf.count('asset marker description', MIN_CSTRING + 4 + 12 + 4 + 2)
        markers = tuple(MarkerDescription.read(buf) for _ in range(count))
        return cls(name, asset_type, asset_id, bodies, markers)

    def write(self, out: PackBuffer, layout: Layout) -> None:
        out.cstring(self.name)
        out.int32(self.asset_type)
        out.int32(self.id)
        _write_rigid_bodies(out, self.rigid_bodies, layout)
        out.int32(len(self.markers))
        for marker in self.markers:
            marker.write(out)


@dataclass(frozen=True)
class UnknownDescription:
    """A description of a type this codec does not know, kept as bytes (NatNet 4.1+ only,
    where its byte count lets it be skipped)."""

    data_type: int
    data: bytes


Description = (
    MarkerSetDescription
    | RigidBodyDescription
    | SkeletonDescription
    | ForcePlateDescription
    | DeviceDescription
    | CameraDescription
    | AssetDescription
    | UnknownDescription
)
DESCRIPTION_TYPES: dict[int, type] = {
    cls.DATA_TYPE: cls
    for cls in (
        MarkerSetDescription,
        RigidBodyDescription,
        SkeletonDescription,
        ForcePlateDescription,
        DeviceDescription,
        CameraDescription,
        AssetDescription,
    )
}


@dataclass(frozen=True)
class ModelDefinitions(Message):
    """NAT_MODELDEF: the server's data descriptions, in the order it sent them."""

    MESSAGE_ID: ClassVar[MessageId] = MessageId.MODEL_DEF
    descriptions: tuple[Description, ...] = ()

    @property
    def rigid_bodies(self) -> tuple[RigidBodyDescription, ...]:
        """The rigid body descriptions (not skeleton bones or asset bodies)."""
        return tuple(d for d in self.descriptions if isinstance(d, RigidBodyDescription))

    @property
    def marker_sets(self) -> tuple[MarkerSetDescription, ...]:
        return tuple(d for d in self.descriptions if isinstance(d, MarkerSetDescription))

    def rigid_body_names(self) -> dict[int, str]:
        """Rigid body id -> name."""
        return {body.id: body.name for body in self.rigid_bodies}

    def rigid_body_ids(self) -> dict[str, int]:
        """Rigid body name -> id."""
        return {body.name: body.id for body in self.rigid_bodies}

    def problem(self) -> str:
        """What makes the set inconsistent ('' if nothing): a rigid body without a printable
        name or with a negative id, or two rigid bodies sharing a name or an id. A corrupt
        datagram can decode as a set; names must map to ids one to one."""
        bodies = self.rigid_bodies
        for body in bodies:
            if not body.name or not body.name.isprintable():
                return f'rigid body id {body.id} has the name {body.name!r}'
            if body.id < 0:
                return f'rigid body {body.name!r} has the id {body.id}'
        for what, values in (('name', [b.name for b in bodies]), ('id', [b.id for b in bodies])):
            repeated = sorted({v for v in values if values.count(v) > 1}, key=str)
            if repeated:
                return f'rigid body {what} {repeated[0]!r} defined twice'
        return ''

    @classmethod
    def read(cls, buf: ParseBuffer, version: Version) -> ModelDefinitions:
        layout = layout_of(version)
        count = buf.count('data description', 4)
        return cls(tuple(_read_description(buf, layout) for _ in range(count)))

    def write(self, out: PackBuffer, version: Version) -> None:
        layout = layout_of(version)
        out.int32(len(self.descriptions))
        for description in self.descriptions:
            if isinstance(description, UnknownDescription):
                if not layout.section_sizes:
                    raise NatNetError(
                        f'description type {description.data_type} needs NatNet 4.1 or later'
                    )
                out.int32(description.data_type)
                out.int32(len(description.data))
                out.raw(description.data)
                continue
            out.int32(description.DATA_TYPE)
            if layout.section_sizes:
                position = out.begin_size()
                description.write(out, layout)
                out.end_size(position)
            else:
                description.write(out, layout)


def _read_description(buf: ParseBuffer, layout: Layout) -> Description:
    offset = buf.offset
    data_type = buf.int32('data description type')
    cls = DESCRIPTION_TYPES.get(data_type)
    if not layout.section_sizes:
        if cls is None:
            raise NatNetError(f'unknown data description type {data_type} at offset {offset}')
        return cls.read(buf, layout)
    size = buf.int32('data description byte count')
    section = buf.section(size, f'data description of type {data_type}')
    if cls is None:
        return UnknownDescription(data_type, section.raw(size, 'unknown data description'))
    description = cls.read(section, layout)
    section.expect_end(cls.__name__)
    return description
