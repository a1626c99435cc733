"""Readers for the recorded Motive session in ../shared/data/natnet: UDP datagrams out of a
pcapng capture, and the transcript OptiTrack's SDK sample client printed for the same session.

Test helpers only: pcapng (blocks: section header, interface description, enhanced and simple
packets) carrying Ethernet / IPv4 / UDP, no IP fragments.
"""

from __future__ import annotations

import ipaddress
import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

SECTION_HEADER = 0x0A0D0D0A
INTERFACE_DESCRIPTION = 0x00000001
SIMPLE_PACKET = 0x00000003
ENHANCED_PACKET = 0x00000006
BYTE_ORDER_MAGIC = 0x1A2B3C4D
OPTION_END = 0
OPTION_TS_RESOLUTION = 9
LINKTYPE_ETHERNET = 1
ETHERTYPE_IPV4 = 0x0800
ETHERTYPE_VLAN = 0x8100
ETHERNET_HEADER = 14
VLAN_TAG = 4
IP_PROTOCOL_UDP = 17
IP_MORE_FRAGMENTS = 0x2000
IP_FRAGMENT_OFFSET = 0x1FFF
UDP_HEADER = 8


class UdpDatagram(NamedTuple):
    """One captured UDP datagram; time in seconds since the epoch."""

    time: float
    source: tuple[str, int]
    destination: tuple[str, int]
    payload: bytes


def read_pcapng(path: Path) -> Iterator[UdpDatagram]:
    """Yield the IPv4/UDP datagrams of an Ethernet pcapng capture, in capture order."""
    data = path.read_bytes()
    order = '<'
    resolutions: list[float] = []  # seconds per timestamp unit, per interface
    offset = 0
    while offset + 12 <= len(data):
        block_type = struct.unpack_from(order + 'I', data, offset)[0]
        if block_type == SECTION_HEADER:
            magic = struct.unpack_from('<I', data, offset + 8)[0]
            order = '<' if magic == BYTE_ORDER_MAGIC else '>'
            resolutions = []
        length = struct.unpack_from(order + 'I', data, offset + 4)[0]
        body = data[offset + 8 : offset + length - 4]
        offset += length
        if block_type == INTERFACE_DESCRIPTION:
            link_type = struct.unpack_from(order + 'H', body)[0]
            if link_type != LINKTYPE_ETHERNET:
                raise ValueError(f'link type {link_type} is not Ethernet')
            resolutions.append(_timestamp_resolution(body[8:], order))
        elif block_type == ENHANCED_PACKET:
            interface, high, low, captured = struct.unpack_from(order + 'IIII', body)
            time = ((high << 32) | low) * resolutions[interface]
            datagram = _udp_datagram(time, body[20 : 20 + captured])
            if datagram is not None:
                yield datagram
        elif block_type == SIMPLE_PACKET:
            datagram = _udp_datagram(0.0, body[4:])
            if datagram is not None:
                yield datagram


def _timestamp_resolution(options: bytes, order: str) -> float:
    offset = 0
    while offset + 4 <= len(options):
        code, length = struct.unpack_from(order + 'HH', options, offset)
        if code == OPTION_END:
            break
        if code == OPTION_TS_RESOLUTION:
            value = options[offset + 4]
            return 2.0 ** -(value & 0x7F) if value & 0x80 else 10.0**-value
        offset += 4 + (length + 3) // 4 * 4
    return 1e-6


def _udp_datagram(time: float, frame: bytes) -> UdpDatagram | None:
    offset = ETHERNET_HEADER
    ethertype = struct.unpack_from('>H', frame, 12)[0]
    if ethertype == ETHERTYPE_VLAN:
        ethertype = struct.unpack_from('>H', frame, 16)[0]
        offset += VLAN_TAG
    if ethertype != ETHERTYPE_IPV4:
        return None
    ip = frame[offset:]
    header_length = (ip[0] & 0x0F) * 4
    total_length, _identification, fragment = struct.unpack_from('>HHH', ip, 2)
    if ip[9] != IP_PROTOCOL_UDP or fragment & (IP_MORE_FRAGMENTS | IP_FRAGMENT_OFFSET):
        return None
    source = str(ipaddress.IPv4Address(ip[12:16]))
    destination = str(ipaddress.IPv4Address(ip[16:20]))
    udp = ip[header_length:total_length]
    source_port, destination_port, udp_length = struct.unpack_from('>HHH', udp)
    payload = udp[UDP_HEADER:udp_length]
    return UdpDatagram(time, (source, source_port), (destination, destination_port), payload)


@dataclass
class PrintedRigidBody:
    """A rigid body as the sample client printed it (numbers as the printed strings)."""

    id: int
    error: str
    valid: int
    pose: tuple[str, ...] = ()  # x, y, z, qx, qy, qz, qw


@dataclass
class PrintedLabeledMarker:
    model_id: int
    marker_id: int
    occluded: int
    point_cloud_solved: int
    model_solved: int
    size: str
    position: tuple[str, str, str]


@dataclass
class PrintedFrame:
    """One frame of the sample client's transcript; numbers kept as printed (%.2f)."""

    frame_number: int
    timestamp: str = ''
    software_latency_ms: str = ''
    system_latency_ms: str = ''
    timecode: str = ''
    other_markers: list[tuple[str, str, str]] = field(default_factory=list)
    rigid_bodies: list[PrintedRigidBody] = field(default_factory=list)
    skeleton_count: int = -1
    labeled_markers: list[PrintedLabeledMarker] = field(default_factory=list)
    force_plate_count: int = -1
    device_count: int = -1


_NUMBER = r'(-?\d+\.\d+)'
_FRAME_LINES = {
    'timestamp': re.compile(rf'^Timestamp : {_NUMBER}$'),
    'software_latency_ms': re.compile(rf'^Software latency : {_NUMBER} milliseconds$'),
    'system_latency_ms': re.compile(rf'^System latency : {_NUMBER} milliseconds$'),
    'timecode': re.compile(r'^Timecode : (\S+)$'),
}
_FRAME_ID = re.compile(r'^FrameID : (\d+)$')
_OTHER_MARKER = re.compile(rf'^Other Marker \d+ : {_NUMBER}\t{_NUMBER}\t{_NUMBER}$')
_RIGID_BODY = re.compile(r'^Rigid Body \[ID=(-?\d+)\s+Error=(-?\d+\.\d+)\s+Valid=(\d)\]$')
_POSE = re.compile(r'^\t' + r'\t'.join([_NUMBER] * 7) + '$')
_LABELED = re.compile(
    r'^Labeled Marker \[ModelID=(\d+), MarkerID=(\d+), Occluded=(\d), PCSolved=(\d), '
    rf'ModelSolved=(\d)\] \[size={_NUMBER}\] \[pos={_NUMBER},{_NUMBER},{_NUMBER}\]$'
)
_COUNTS = {
    'skeleton_count': re.compile(r'^Skeletons \[Count=(\d+)\]$'),
    'force_plate_count': re.compile(r'^Force Plate \[Count=(\d+)\]$'),
    'device_count': re.compile(r'^Device \[Count=(\d+)\]$'),
}


def read_sample_client_frames(path: Path) -> list[PrintedFrame]:
    """Parse every frame of the transcript; lines other threads interleaved are skipped."""
    frames: list[PrintedFrame] = []
    for line in path.read_text().splitlines():
        if match := _FRAME_ID.match(line):
            frames.append(PrintedFrame(int(match[1])))
            continue
        if not frames:
            continue
        frame = frames[-1]
        for name, pattern in _FRAME_LINES.items():
            if match := pattern.match(line):
                setattr(frame, name, match[1])
        for name, pattern in _COUNTS.items():
            if match := pattern.match(line):
                setattr(frame, name, int(match[1]))
        if match := _OTHER_MARKER.match(line):
            frame.other_markers.append(match.groups())
        elif match := _RIGID_BODY.match(line):
            frame.rigid_bodies.append(PrintedRigidBody(int(match[1]), match[2], int(match[3])))
        elif match := _POSE.match(line):
            frame.rigid_bodies[-1].pose = match.groups()
        elif match := _LABELED.match(line):
            ids = tuple(int(value) for value in match.groups()[:5])
            frame.labeled_markers.append(
                PrintedLabeledMarker(*ids, size=match[6], position=match.groups()[6:9])
            )
    return frames


@dataclass
class PrintedDescription:
    """A data description as printed: type, name, and either the rigid body's id, parent,
    offset and marker positions, or the marker set's marker names."""

    data_type: int
    name: str = ''
    id: int = 0
    parent_id: int = 0
    offset: tuple[str, ...] = ()
    marker_positions: list[tuple[str, str, str]] = field(default_factory=list)
    marker_names: list[str] = field(default_factory=list)


_DESCRIPTIONS_START = re.compile(r'Received \d+ Data Descriptions:')
_DESCRIPTION = re.compile(r'^Data Description # \d+ \(type=(\d+)\)$')
_DESCRIPTION_FIELDS = {
    'name': re.compile(r'^(?:RigidBody|MarkerSet) Name : (.*)$'),
    'id': re.compile(r'^RigidBody ID : (-?\d+)$'),
    'parent_id': re.compile(r'^RigidBody Parent ID : (-?\d+)$'),
    'offset': re.compile(rf'^Parent Offset : {_NUMBER},{_NUMBER},{_NUMBER}$'),
}
_MARKER_POSITION = re.compile(rf'^\t\tPosition: {_NUMBER}, {_NUMBER}, {_NUMBER}$')
_MARKER_NAME = re.compile(r'^(\w+)$')


def read_sample_client_descriptions(path: Path) -> list[PrintedDescription]:
    """Parse the data descriptions the transcript printed (between 'Received N Data
    Descriptions' and the next frame)."""
    descriptions: list[PrintedDescription] = []
    lines = iter(path.read_text().splitlines())
    for line in lines:
        if _DESCRIPTIONS_START.search(line):
            break
    for line in lines:
        if _FRAME_ID.match(line):
            break
        if match := _DESCRIPTION.match(line):
            descriptions.append(PrintedDescription(int(match[1])))
            continue
        if not descriptions:
            continue
        description = descriptions[-1]
        for name, pattern in _DESCRIPTION_FIELDS.items():
            if match := pattern.match(line):
                value = match.groups() if name == 'offset' else match[1]
                setattr(description, name, int(value) if name.endswith('id') else value)
                break
        else:
            if match := _MARKER_POSITION.match(line):
                description.marker_positions.append(match.groups())
            elif match := _MARKER_NAME.match(line):
                description.marker_names.append(match[1])
    return descriptions


def read_sample_client_server(path: Path) -> dict[str, str]:
    """The server facts the transcript printed: application, versions, frame rate."""
    text = path.read_text()
    patterns = {
        'app_name': r'^Application: (\S+) \(ver\. [\d.]+\)',
        'app_version': r'^Application: \S+ \(ver\. ([\d.]+)\)',
        'natnet_version': r'^NatNet Version: ([\d.]+)',
        'server_ip': r'^Server IP:(\S+)',
        'frame_rate': rf'^Mocap Framerate : {_NUMBER}',
    }
    return {name: re.search(pattern, text, re.M)[1] for name, pattern in patterns.items()}
