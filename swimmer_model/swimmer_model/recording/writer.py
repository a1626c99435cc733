"""MCAP recordings of the ros2 profile: chunked, indexed, compressed, split, crash-safe.

Built on mcap's Writer with its own size-based chunking turned off: this writer closes every
chunk itself, when its messages reach chunk_size bytes or chunk_duration after it opened,
and hands it to the operating system at once. So a killed process leaves every closed chunk
on disk (reader.recover() reads them back), and close() completes the file with its
summary, statistics and indexes.

Parts: without a split limit the recording is the output path itself (run/session.mcap);
with one, the parts are NAME_0.mcap, NAME_1.mcap, ... next to it (run/session_0.mcap, ...),
each a complete file with its own schemas, channels and metadata. Existing files are never
overwritten.

Pure: no rclpy.
"""

import errno
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from swimmer_model.recording.files import part_path
from swimmer_model.recording.message_schemas import MessageDefinition
from swimmer_model.units import NS_PER_S

PROFILE = 'ros2'
MESSAGE_ENCODING = 'cdr'
LIBRARY = f'swimmer_model; {LIBRARY_IDENTIFIER}'
COMPRESSIONS = {
    'zstd': CompressionType.ZSTD,
    'lz4': CompressionType.LZ4,
    'none': CompressionType.NONE,
}
MESSAGE_RECORD_OVERHEAD = 31  # opcode, length, channel id, sequence, log and publish times
NEVER = 2**62  # chunk size given to mcap's Writer: it never closes one itself
RECORD = 9  # an MCAP record's opcode and length
QOS_KEY = 'offered_qos_profiles'  # channel metadata, as rosbag2 writes it
# The summary's records besides schemas and channels: statistics, summary offsets, the
# footer and the closing magic (upper bounds; the per-channel counts are added).
SUMMARY_FIXED = RECORD + 42 + 6 * (RECORD + 17) + RECORD + 20 + 8
CHUNK_INDEX = RECORD + 48 + 8  # per chunk, plus 10 bytes per channel and the compression name


@dataclass(frozen=True)
class WriterOptions:
    """How a recording is chunked, compressed and split."""

    chunk_size: int = 256 * 1024  # bytes of message records per chunk
    chunk_duration: int = NS_PER_S  # ns a chunk stays open at most (what a kill loses)
    compression: str = 'zstd'  # one of COMPRESSIONS
    split_size: int = 0  # bytes per part, 0 = no split by size
    split_duration: int = 0  # ns of log time per part, 0 = no split by time

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ValueError(
                f'compression {self.compression!r} is not one of {", ".join(COMPRESSIONS)}'
            )
        if self.chunk_size <= 0 or self.chunk_duration <= 0:
            raise ValueError('chunk_size and chunk_duration must be positive')
        if self.split_size < 0 or self.split_duration < 0:
            raise ValueError('split_size and split_duration must not be negative')

    @property
    def split(self) -> bool:
        return bool(self.split_size or self.split_duration)


@dataclass(frozen=True)
class _Topic:
    topic: str
    definition: MessageDefinition
    offered_qos: str


class RecordingWriter:
    """Writes raw CDR messages into one recording; not thread-safe (see BackgroundWriter)."""

    def __init__(
        self,
        output: str | Path,
        options: WriterOptions = WriterOptions(),
        metadata: Mapping[str, Mapping[str, str]] | None = None,
    ) -> None:
        self._output = Path(output)
        self._options = options
        self._metadata = {name: dict(values) for name, values in (metadata or {}).items()}
        first = part_path(self._output, 0) if options.split else self._output
        for path in {self._output, first}:
            if path.exists():
                raise FileExistsError(errno.EEXIST, 'refusing to overwrite', str(path))
        self.paths: list[Path] = []
        self.message_counts: Counter[int] = Counter()  # channel id -> messages written
        self._topics: list[_Topic] = []
        self._file: BinaryIO | None = None
        self._mcap: Writer | None = None
        self._chunk_bytes = 0
        self._chunk_start: int | None = None  # log time of the open chunk's first message
        self._part_start: int | None = None  # log time of the part's first message
        self._rotate_due = False
        self._open_part()

    def add_topic(self, topic: str, definition: MessageDefinition, offered_qos: str = '') -> int:
        """Register a topic; return its channel id (the same in every part)."""
        self._topics.append(_Topic(topic, definition, offered_qos))
        return self._register(self._topics[-1])

    def write(self, channel_id: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Add one message [times in ns]; close the chunk or the part when it is due."""
        if self._rotate_due or self._part_expired(log_time):
            self._rotate()
        elif self._chunk_start is not None and (
            log_time - self._chunk_start >= self._options.chunk_duration
        ):
            self._close_chunk()
        if self._chunk_start is None:
            self._chunk_start = log_time
        if self._part_start is None:
            self._part_start = log_time
        self._mcap.add_message(
            channel_id, log_time, data, publish_time, self.message_counts[channel_id]
        )
        self.message_counts[channel_id] += 1
        self._chunk_bytes += MESSAGE_RECORD_OVERHEAD + len(data)
        if self._chunk_bytes >= self._options.chunk_size:
            self._close_chunk()

    def poll(self, now: int) -> None:
        """Close the open chunk if it is chunk_duration old at time now [ns, log-time clock]."""
        if self._chunk_start is not None and now - self._chunk_start >= (
            self._options.chunk_duration
        ):
            self._close_chunk()

    def close(self) -> None:
        """Complete the current part (summary, indexes, footer); later calls do nothing."""
        if self._mcap is not None:
            self._finish_part()

    def _part_expired(self, log_time: int) -> bool:
        duration = self._options.split_duration
        return (
            bool(duration)
            and self._part_start is not None
            and (log_time - self._part_start >= duration)
        )

    def _close_chunk(self) -> None:
        self._mcap.flush()  # finishes the chunk, writes it and its index, flushes
        self._chunk_bytes = 0
        self._chunk_start = None
        self._chunks += 1
        split_size = self._options.split_size
        self._rotate_due = bool(split_size) and (
            self._file.tell() + self._summary_bytes() >= split_size
        )

    def _summary_bytes(self) -> int:
        """What finish() will still write [bytes]: the summary repeats every schema and
        channel and holds an index per chunk, so a part's size counts them."""
        schemas = {topic.definition.type_name: topic.definition for topic in self._topics}
        channels = len(self._topics)
        return (
            sum(
                RECORD + 14 + len(d.type_name) + len(d.encoding) + len(d.text)
                for d in schemas.values()
            )
            + sum(
                RECORD
                + 24
                + len(t.topic)
                + len(MESSAGE_ENCODING)
                + len(QOS_KEY)
                + len(t.offered_qos)
                for t in self._topics
            )
            + sum(RECORD + 20 + len(name) for name in self._metadata)
            + self._chunks * (CHUNK_INDEX + 10 * channels + len(self._options.compression))
            + SUMMARY_FIXED
            + 10 * channels
        )

    def _rotate(self) -> None:
        self._finish_part()
        self._open_part()

    def _open_part(self) -> None:
        path = part_path(self._output, len(self.paths)) if self._options.split else self._output
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(path, 'xb')  # noqa: SIM115 closed in _finish_part
        self.paths.append(path)
        self._mcap = Writer(
            self._file, chunk_size=NEVER, compression=COMPRESSIONS[self._options.compression]
        )
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        for name, values in self._metadata.items():
            self._mcap.add_metadata(name, values)
        self._schema_ids: dict[str, int] = {}  # type name -> schema id in this part
        for index, topic in enumerate(self._topics):
            if self._register(topic) != index + 1:
                raise RuntimeError('channel ids differ between parts')
        self._file.flush()  # header and metadata are on disk before any message
        self._chunk_bytes = 0
        self._chunks = 0
        self._chunk_start = self._part_start = None
        self._rotate_due = False

    def _register(self, topic: _Topic) -> int:
        definition = topic.definition
        if definition.type_name not in self._schema_ids:
            self._schema_ids[definition.type_name] = self._mcap.register_schema(
                definition.type_name, definition.encoding, definition.text.encode()
            )
        return self._mcap.register_channel(
            topic.topic,
            MESSAGE_ENCODING,
            self._schema_ids[definition.type_name],
            {QOS_KEY: topic.offered_qos},
        )

    def _finish_part(self) -> None:
        try:
            self._mcap.finish()
        finally:
            self._file.close()
            self._mcap = None


class BackgroundWriter:
    """A RecordingWriter fed through a queue by one thread of its own.

    put() never waits for compression or the disk, so subscriptions keep up; a write error
    (disk full) stops writing, is kept in ``error``, and every later message is counted in
    ``dropped``.
    """

    def __init__(
        self,
        writer: RecordingWriter,
        poll_period: float = 0.1,
        now: Callable[[], int] = time.time_ns,
    ) -> None:
        self._writer = writer
        self._poll_period = poll_period
        self._now = now
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self.dropped: Counter[int] = Counter()
        self.error: str | None = None
        self._thread = threading.Thread(target=self._run, name='mcap_writer', daemon=True)
        self._thread.start()

    @property
    def written(self) -> Mapping[int, int]:
        """Messages handed to the file, by channel id."""
        return self._writer.message_counts

    @property
    def queued(self) -> int:
        return self._queue.qsize()

    @property
    def paths(self) -> list[Path]:
        return self._writer.paths

    def add_topic(self, topic: str, definition: MessageDefinition, offered_qos: str = '') -> int:
        """Register a topic (waits for a write in progress); return its channel id."""
        with self._lock:
            return self._writer.add_topic(topic, definition, offered_qos)

    def put(self, channel_id: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Queue one message for writing."""
        self._queue.put((channel_id, log_time, publish_time, data))

    def close(self) -> None:
        """Write everything queued, then complete the file."""
        self._queue.put(None)
        self._thread.join()
        with self._lock:
            if self.error is None:
                self._guarded(self._writer.close)

    def _run(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=self._poll_period)
            except queue.Empty:
                with self._lock:
                    if self.error is None:
                        self._guarded(self._writer.poll, self._now())
                continue
            if item is None:
                return
            with self._lock:
                if self.error is not None or not self._guarded(self._writer.write, *item):
                    self.dropped[item[0]] += 1

    def _guarded(self, action: Callable, *args) -> bool:
        try:
            action(*args)
        except OSError as error:
            path = error.filename or self._writer.paths[-1]  # mcap writes to a file object
            self.error = f'{path}: {error.strerror or error}'
            return False
        return True
