"""What the MCAP ros2 profile stores about a topic, computed the way rosbag2 does.

- The schema: the complete ``ros2msg`` definition of its type, from the installed
  ``share/<pkg>/msg/*.msg`` files: the top-level text, then for every dependency, depth-first
  in sorted order and each once, a newline, a line of 80 '=', ``MSG: pkg/Name`` and its text.
- The channel's ``offered_qos_profiles``: the publishers' QoS as rosbag2's YAML list.
- Whether the type starts with a std_msgs/Header, so a recorder can take the publish time
  from the stamp in the CDR bytes without deserialising.

Pure: no rclpy (ament_index_python finds the share directories, message_class imports the
generated message modules).
"""

import importlib
import re
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from swimmer_model.units import NS_PER_S

ROS2MSG = 'ros2msg'
SEPARATOR = '=' * 80
PRIMITIVE_TYPES = frozenset(
    (
        'bool',
        'byte',
        'char',
        'float32',
        'float64',
        'int8',
        'uint8',
        'int16',
        'uint16',
        'int32',
        'uint32',
        'int64',
        'uint64',
        'string',
        'wstring',
    )
)
HEADER_TYPES = frozenset(('std_msgs/Header', 'std_msgs/msg/Header'))
# A field's type at the start of a line ("pkg/Name" in "pkg/Name[] name"), as rosbag2 matches it.
FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
# CDR: a 4-byte encapsulation header, then the Header's stamp: int32 sec, uint32 nanosec.
STAMP_OFFSET = 4
STAMP_LE = struct.Struct('<iI')
STAMP_BE = struct.Struct('>iI')
LITTLE_ENDIAN_FLAG = 0x01  # second encapsulation byte: CDR_LE = 0x01, CDR_BE = 0x00


class DefinitionNotFound(LookupError):
    """A message type (or one of its dependencies) has no installed .msg file."""


@dataclass(frozen=True)
class MessageDefinition:
    """A message type's complete definition as an MCAP schema stores it."""

    type_name: str  # 'pkg/msg/Name', the schema name of the ros2 profile
    encoding: str  # 'ros2msg', or '' when no definition was found (schema data empty)
    text: str

    @property
    def header_first(self) -> bool:
        """True when the first field is a std_msgs/Header (its stamp opens the CDR data)."""
        return self.encoding == ROS2MSG and first_field_type(self.text) in HEADER_TYPES


def _share_directory(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package))


class MessageDefinitions:
    """Complete ros2msg definitions from the installed interface packages, cached per type."""

    def __init__(self, share_directory: Callable[[str], Path] = _share_directory) -> None:
        self._share_directory = share_directory
        self._texts: dict[str, str] = {}

    def get(self, type_name: str) -> MessageDefinition:
        """The definition of 'pkg/msg/Name' (or 'pkg/Name'); raises DefinitionNotFound."""
        seen: set[str] = set()
        return MessageDefinition(_full_name(type_name), ROS2MSG, self._append(type_name, seen))

    def get_or_empty(self, type_name: str) -> MessageDefinition:
        """As get(), but an empty definition (encoding '') when it is not installed."""
        try:
            return self.get(type_name)
        except DefinitionNotFound:
            return MessageDefinition(_full_name(type_name), '', '')

    def _append(self, type_name: str, seen: set[str]) -> str:
        """The text of type_name followed by its not yet seen dependencies, depth-first."""
        text = self._text(type_name)
        package = type_name.split('/')[0]
        parts = [text]
        for dependency in sorted(dependencies(text, package)):
            if dependency not in seen:
                seen.add(dependency)
                parts.append(f'\n{SEPARATOR}\nMSG: {dependency}\n')
                parts.append(self._append(dependency, seen))
        return ''.join(parts)

    def _text(self, type_name: str) -> str:
        if type_name not in self._texts:
            package, interface, name = _split(type_name)
            try:
                path = self._share_directory(package) / interface / f'{name}.msg'
                self._texts[type_name] = path.read_bytes().decode('utf-8')
            except (LookupError, OSError, UnicodeDecodeError) as error:
                raise DefinitionNotFound(f'no .msg definition for {type_name}: {error}') from None
        return self._texts[type_name]


def _split(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split('/')
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise DefinitionNotFound(f'not a message type name: {type_name!r}')


def _full_name(type_name: str) -> str:
    package, interface, name = _split(type_name)
    return f'{package}/{interface}/{name}'


def message_class(type_name: str) -> type:
    """The generated Python class of 'pkg/msg/Name'; ImportError or AttributeError if absent."""
    package, interface, name = _split(type_name)
    return getattr(importlib.import_module(f'{package}.{interface}'), name)


def dependencies(text: str, package: str) -> set[str]:
    """The non-primitive field types of a .msg text; bare names belong to package."""
    found = set()
    for match in FIELD_TYPE.finditer(text):
        kind = match.group(1)
        if kind not in PRIMITIVE_TYPES:
            found.add(kind if '/' in kind else f'{package}/{kind}')
    return found


def first_field_type(text: str) -> str | None:
    """The type of the first field (not constant) of a .msg text, None if it has none."""
    for line in text.splitlines():
        words = line.split('#', 1)[0].split(maxsplit=1)
        if len(words) == 2 and '=' not in words[1]:
            return words[0]
    return None


def header_stamp_ns(data: bytes) -> int | None:
    """The Header stamp [ns] at the start of a CDR message, None if too short or negative."""
    if len(data) < STAMP_OFFSET + STAMP_LE.size:
        return None
    layout = STAMP_LE if data[1] & LITTLE_ENDIAN_FLAG else STAMP_BE
    sec, nanosec = layout.unpack_from(data, STAMP_OFFSET)
    stamp = sec * NS_PER_S + nanosec
    return stamp if stamp >= 0 else None


# offered_qos_profiles, rosbag2's YAML (format version 9: policy names, durations sec/nsec).
QOS_KEYS = (
    'history',
    'depth',
    'reliability',
    'durability',
    'deadline',
    'lifespan',
    'liveliness',
    'liveliness_lease_duration',
    'avoid_ros_namespace_conventions',
)


def duration_yaml(nanoseconds: int) -> dict[str, int]:
    """A duration as rosbag2 writes it: {sec, nsec}."""
    sec, nsec = divmod(int(nanoseconds), NS_PER_S)
    return {'sec': sec, 'nsec': nsec}


def offered_qos_yaml(profiles: Sequence[Mapping]) -> str:
    """The offered_qos_profiles text of a channel: the profiles in rosbag2's key order."""
    return yaml.safe_dump(
        [{key: profile[key] for key in QOS_KEYS if key in profile} for profile in profiles],
        sort_keys=False,
    )


def parse_offered_qos(text: str) -> list[dict]:
    """The profiles of an offered_qos_profiles text ([] for empty or unreadable text)."""
    try:
        profiles = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return [p for p in profiles if isinstance(p, dict)] if isinstance(profiles, list) else []


def adapted_qos(profiles: Sequence[Mapping]) -> tuple[str, str]:
    """(reliability, durability) that connects to every profile without losing messages.

    Reliable only if every publisher offers reliable (a reliable reader does not match a
    best-effort writer); transient_local only if every one offers it (rosbag2's rule).
    """
    reliable = all(p.get('reliability') == 'reliable' for p in profiles)
    latched = bool(profiles) and all(p.get('durability') == 'transient_local' for p in profiles)
    return ('reliable' if reliable else 'best_effort', 'transient_local' if latched else 'volatile')
