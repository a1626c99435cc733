"""Offline reading of recordings, no ROS needed: messages, per-topic columns, recovery.

A recording is one MCAP file or the parts NAME_0.mcap, NAME_1.mcap, ... of a split one
(see mcap_writer). Messages are decoded with mcap-ros2-support from the schemas in the file
alone. A file without its summary (the recorder was killed) is read front to back by
recover(), which keeps every message of its complete chunks.

    python -m swimmer_model.recording.reader FILE                 # topics, counts, rates, metadata
    python -m swimmer_model.recording.reader FILE --csv DIR [--topics T ...]   # one CSV per topic

(installed as the executable mcap_to_csv, with the same arguments; the CSV files are
csv_export's, a pandas table per topic is tables').
"""

import argparse
import heapq
import math
import struct
import sys
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, ChunkIndex, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap_ros2.decoder import DecoderFactory

from swimmer_model.recording.csv_export import write_csv
from swimmer_model.recording.files import part_path
from swimmer_model.recording.message_schemas import ROS2MSG, parse_offered_qos
from swimmer_model.units import NS_PER_S

MAGIC = b'\x89MCAP0\r\n'
# What reading the unfinished end of a killed file raises: a short read, a record cut in the
# middle, a chunk that does not decompress or fails its CRC.
TRUNCATED = (McapError, EOFError, ValueError, struct.error, RuntimeError, zstandard.ZstdError)

Entry = tuple[Schema | None, Channel, Message]
RECORD_HEAD = struct.Struct('<BQ')  # opcode, length
MESSAGE_HEAD = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
MESSAGE_OPCODE = 0x05
Columns = dict[str, np.ndarray]


class RecordingError(Exception):
    """A recording cannot be read as asked: the one-line reason."""


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic."""

    type_name: str  # schema name, e.g. swimmer_msgs/msg/SwimmerState
    message_count: int
    schema_encoding: str  # 'ros2msg', or '' when the recorder had no definition
    offered_qos: list[dict]  # the publishers' QoS profiles as recorded


def recording_files(path: str | Path) -> list[Path]:
    """The files of a recording: the file itself, else the parts of a split one, in order."""
    path = Path(path)
    if path.is_file():
        return [path]
    parts = []
    while part_path(path, len(parts)).is_file():
        parts.append(part_path(path, len(parts)))
    if not parts:
        raise RecordingError(f'{path}: no such recording (nor {part_path(path, 0).name})')
    return parts


def recover(path: str | Path) -> list[Entry]:
    """Every message of the complete chunks of one MCAP file, in file order.

    Reads with the non-seeking stream reader, so a file cut short (a killed recorder: no
    summary, a chunk half written) gives everything before the cut.
    """
    return Scan(Path(path)).entries


class Scan:
    """One file read front to back up to its first incomplete record."""

    def __init__(self, path: Path) -> None:
        self.entries: list[Entry] = []
        self.metadata: dict[str, dict[str, str]] = {}
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        with _open(path) as stream:
            try:
                for record in StreamReader(stream, validate_crcs=True).records:
                    self._add(record)
            except TRUNCATED:
                pass  # the unfinished end: everything before it is kept

    def _add(self, record: object) -> None:
        if isinstance(record, Message) and record.channel_id in self.channels:
            channel = self.channels[record.channel_id]
            self.entries.append((self.schemas.get(channel.schema_id), channel, record))
        elif isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)


def _open(path: Path):
    """The file opened for reading, checked to start as an MCAP file."""
    try:
        stream = open(path, 'rb')  # noqa: SIM115 returned to a with-statement
    except OSError as error:
        raise RecordingError(f'{path}: {error.strerror}') from None
    if stream.read(len(MAGIC)) != MAGIC:
        stream.close()
        raise RecordingError(f'{path}: not an MCAP file')
    stream.seek(0)
    return stream


class _Part:
    """One file of a recording: its summary, or its recovered messages if it has none."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.entries: list[Entry] | None = None
        self.chunk_indexes: list[ChunkIndex] = []
        with _open(path) as stream:
            stream.seek(-len(MAGIC), 2)
            summary = None
            if stream.read() == MAGIC:
                try:
                    stream.seek(0)
                    reader = make_reader(stream)
                    summary = reader.get_summary()
                    self.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
                except TRUNCATED:
                    summary = None
        if summary is None or summary.statistics is None:
            scan = Scan(path)
            self.entries = sorted(scan.entries, key=lambda entry: entry[2].log_time)
            self.metadata, self.channels, self.schemas = scan.metadata, scan.channels, scan.schemas
            self.counts = Counter(c.id for _, c, _ in self.entries)
        else:
            self.channels = dict(summary.channels)
            self.schemas = dict(summary.schemas)
            self.counts = Counter(summary.statistics.channel_message_counts)
            self.chunk_indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)

    @property
    def complete(self) -> bool:
        return self.entries is None

    def messages(
        self, topics: set[str] | None, start_time: int | None, in_order: bool = True
    ) -> Iterator[Entry]:
        """Messages in log-time order (or file order), of topics (None: all), from
        start_time [ns] on."""
        if self.entries is not None:
            yield from (
                e
                for e in self.entries
                if (topics is None or e[1].topic in topics)
                and (start_time is None or e[2].log_time >= start_time)
            )
            return
        if not in_order and self.chunk_indexes:
            yield from self._file_order(topics, start_time)
            return
        with _open(self.path) as stream:
            reader = make_reader(stream, validate_crcs=True)
            try:
                yield from reader.iter_messages(
                    topics=None if topics is None else sorted(topics),
                    start_time=start_time,
                    log_time_order=in_order,
                )
            except TRUNCATED as error:
                raise RecordingError(f'{self.path}: unreadable: {error}') from None

    def _file_order(self, topics: set[str] | None, start_time: int | None) -> Iterator[Entry]:
        """The messages of the indexed chunks in file order, as mcap's reader gives them
        without log-time order, from a loop over each decompressed chunk's records: an hour
        of states is read in a third of the time."""
        wanted = {
            channel_id: (self.schemas.get(channel.schema_id), channel)
            for channel_id, channel in self.channels.items()
            if topics is None or channel.topic in topics
        }
        with _open(self.path) as stream:
            try:
                for index in self.chunk_indexes:
                    if not wanted.keys() & index.message_index_offsets.keys() or (
                        start_time is not None and index.message_end_time < start_time
                    ):
                        continue
                    stream.seek(index.chunk_start_offset + RECORD_HEAD.size)
                    records, size = get_chunk_data_stream(
                        Chunk.read(ReadDataStream(stream)), validate_crc=True
                    )
                    data = records.read(size)
                    pos = 0
                    while pos < size:
                        opcode, length = RECORD_HEAD.unpack_from(data, pos)
                        body, pos = pos + RECORD_HEAD.size, pos + RECORD_HEAD.size + length
                        if opcode != MESSAGE_OPCODE:
                            continue
                        channel_id, sequence, log_time, publish_time = MESSAGE_HEAD.unpack_from(
                            data, body
                        )
                        found = wanted.get(channel_id)
                        if found is None or (start_time is not None and log_time < start_time):
                            continue
                        payload = data[body + MESSAGE_HEAD.size : pos]
                        message = Message(
                            channel_id=channel_id,
                            sequence=sequence,
                            log_time=log_time,
                            publish_time=publish_time,
                            data=payload,
                        )
                        yield found[0], found[1], message
                    if pos != size:
                        raise ValueError(f'a record runs past its chunk ({pos} > {size})')
            except TRUNCATED as error:
                raise RecordingError(f'{self.path}: unreadable: {error}') from None


class Recording:
    """A recording opened for reading: its topics, metadata and messages."""

    def __init__(self, path: str | Path) -> None:
        self.files = recording_files(path)
        self._parts = [_Part(file) for file in self.files]

    @property
    def complete(self) -> bool:
        """Every file has its summary (none was left by a killed recorder)."""
        return all(part.complete for part in self._parts)

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """Metadata records by name (every part carries the same)."""
        return self._parts[0].metadata

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name, with their message counts over all parts."""
        counts: Counter[str] = Counter()
        infos: dict[str, TopicInfo] = {}
        for part in self._parts:
            for channel in part.channels.values():
                counts[channel.topic] += part.counts[channel.id]
                schema = part.schemas.get(channel.schema_id)
                infos[channel.topic] = TopicInfo(
                    schema.name if schema else '',
                    0,
                    schema.encoding if schema else '',
                    parse_offered_qos(channel.metadata.get('offered_qos_profiles', '')),
                )
        return {
            topic: TopicInfo(info.type_name, counts[topic], info.schema_encoding, info.offered_qos)
            for topic, info in infos.items()
        }

    def messages(
        self,
        topics: Iterable[str] | None = None,
        start_time: int | None = None,
        in_order: bool = True,
    ) -> Iterator[Entry]:
        """Messages in log-time order over all parts, optionally of some topics only; with
        in_order False in file order, part after part (quicker, for callers that sort)."""
        wanted = None if topics is None else set(topics)
        parts = [part.messages(wanted, start_time, in_order) for part in self._parts]
        if in_order:
            yield from heapq.merge(*parts, key=lambda entry: entry[2].log_time)
        else:
            for part in parts:
                yield from part

    def start_time(self) -> int | None:
        """Log time of the first message [ns], None if there is none."""
        return next((entry[2].log_time for entry in self.messages()), None)


def read_topics(
    recording: str | Path | Recording, topics: Sequence[str] | None = None
) -> dict[str, Columns]:
    """Per topic, columns of equal length: log_time, publish_time [ns] and every leaf field.

    Fields are flattened to names like body_pose.x, joint_angles[0], links[2].yaw; a
    variable-length array gets as many columns as its longest instance, missing entries NaN
    (numbers) or '' (strings). Asked-for topics that are absent or have no ros2msg schema
    raise RecordingError; with topics None, topics without one are left out.
    """
    if not isinstance(recording, Recording):
        recording = Recording(recording)
    known = recording.topics
    wanted = set(known if topics is None else topics)
    undecodable = {t for t in wanted if t not in known or known[t].schema_encoding != ROS2MSG}
    if topics is not None and undecodable:
        raise RecordingError(
            f'{recording.files[0]}: no topic with a ros2msg schema named '
            f'{", ".join(sorted(undecodable))}'
        )
    tables: dict[str, _Table] = {}
    if wanted == undecodable:
        return {}
    for _, channel, message, decoded in decoded_messages(recording, wanted - undecodable):
        table = tables.setdefault(channel.topic, _Table())
        table.add(
            [('log_time', message.log_time), ('publish_time', message.publish_time)]
            + flatten(decoded)
        )
    return {topic: tables[topic].columns() for topic in sorted(tables)}


def decoded_messages(
    recording: Recording,
    topics: Iterable[str],
    fast: Callable[[Schema | None], Callable | None] | None = None,
    in_order: bool = True,
) -> Iterator[tuple[Schema | None, Channel, Message, SimpleNamespace]]:
    """The messages of topics in log-time order over all parts, each with its decoding
    (from the schema in the file); an undecodable message raises RecordingError.

    fast(schema) may give a quicker decoder for a schema (of the fields a caller needs);
    None falls back to the complete one. in_order as for Recording.messages."""
    decoders: dict[int, Callable] = {}  # by schema object: ids are per file
    for schema, channel, message in recording.messages(topics, in_order=in_order):
        decoder = decoders.get(id(schema))
        if decoder is None:
            decoder = (fast and fast(schema)) or _decoder(channel, schema)
            decoders[id(schema)] = decoder
        try:
            decoded = decoder(message.data)
        except Exception as error:  # noqa: BLE001 whatever the decoder raises: bad data
            raise RecordingError(f'{channel.topic}: cannot decode message: {error}') from None
        yield schema, channel, message, decoded


def _decoder(channel: Channel, schema: Schema) -> Callable[[bytes], SimpleNamespace]:
    try:
        decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
    except Exception as error:  # noqa: BLE001 whatever the .msg parser raises: a bad schema
        raise RecordingError(f'{channel.topic}: unusable schema: {error}') from None
    if decoder is None:
        raise RecordingError(f'{channel.topic}: no decoder for {channel.message_encoding}')
    return decoder


def flatten(value: object, prefix: str = '') -> list[tuple[str, object]]:
    """(name, leaf value) pairs of a decoded message, depth-first in field order."""
    if isinstance(value, SimpleNamespace):
        pairs = []
        for name in value.__slots__:
            pairs += flatten(getattr(value, name), f'{prefix}.{name}' if prefix else name)
        return pairs
    if isinstance(value, (list, tuple, bytes, bytearray)):
        pairs = []
        for index, item in enumerate(value):
            pairs += flatten(item, f'{prefix}[{index}]')
        return pairs
    return [(prefix, value)]


class _Table:
    """Rows of (name, value) pairs gathered into columns; absent cells are None.

    A column first seen in a later row (a longer array) is placed after its predecessor in
    that row, so columns keep the field order.
    """

    def __init__(self) -> None:
        self._columns: dict[str, list] = {}
        self._order: list[str] = []
        self._rows = 0

    def add(self, pairs: list[tuple[str, object]]) -> None:
        previous = None
        for name, value in pairs:
            column = self._columns.get(name)
            if column is None:
                column = self._columns[name] = [None] * self._rows
                at = 0 if previous is None else self._order.index(previous) + 1
                self._order.insert(at, name)
            column.append(value)
            previous = name
        self._rows += 1
        for column in self._columns.values():
            if len(column) < self._rows:
                column.append(None)

    def columns(self) -> Columns:
        return {name: _array(self._columns[name]) for name in self._order}


def _array(values: list) -> np.ndarray:
    """A column as numpy: numbers (NaN where absent), bools, or strings ('' where absent)."""
    present = [v for v in values if v is not None]
    if any(isinstance(v, str) for v in present):
        return np.array(['' if v is None else v for v in values], dtype=object)
    if len(present) == len(values):
        return np.asarray(values)
    return np.array([math.nan if v is None else float(v) for v in values], dtype=np.float64)


def describe(recording: Recording) -> str:
    """Topics with type, count and rate; metadata names; completeness."""
    lines = [
        f'{", ".join(str(f) for f in recording.files)}'
        + ('' if recording.complete else ' (no summary: recovered complete chunks)')
    ]
    times: dict[str, list[int]] = {}
    for _, channel, message in recording.messages():
        times.setdefault(channel.topic, []).append(message.log_time)
    for topic, info in sorted(recording.topics.items()):
        stamps = times.get(topic, [])
        span = (stamps[-1] - stamps[0]) / NS_PER_S if len(stamps) > 1 else 0.0
        rate = f'{(len(stamps) - 1) / span:9.2f} Hz' if span > 0 else ' ' * 12
        lines.append(f'  {topic:40s} {info.type_name:40s} {len(stamps):8d} {rate}')
    lines.append(f'metadata: {", ".join(sorted(recording.metadata)) or "none"}')
    return '\n'.join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line: a summary, or CSV files; bad input is one line and exit code 1."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('file', help='recording: an .mcap file or the name of a split one')
    parser.add_argument('--csv', metavar='DIR', help='write one CSV per topic into DIR')
    parser.add_argument(
        '--topics', nargs='+', metavar='TOPIC', help='with --csv: only these topics'
    )
    args = parser.parse_args(argv)
    try:
        recording = Recording(args.file)
        if args.csv is None:
            print(describe(recording))
            return 0
        for path in write_csv(read_topics(recording, args.topics), args.csv):
            print(path)
    except RecordingError as error:
        print(f'{parser.prog}: {error}', file=sys.stderr)
        return 1
    except OSError as error:
        print(f'{parser.prog}: {error.filename}: {error.strerror}', file=sys.stderr)
        return 1
    for topic, info in sorted(recording.topics.items()):
        if not args.topics and info.schema_encoding != ROS2MSG:
            print(f'{parser.prog}: {topic}: no ros2msg schema, not written', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
