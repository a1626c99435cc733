"""Repair a recording left by a killed recorder into a complete, indexed MCAP.

    python -m swimmer_model.recording.recover FILE [--output OUT]

(also `python -m swimmer_bringup.recover`, and installed as `recover`).

A recorder killed mid-session (SIGKILL, power loss, a full disk) leaves a file without its
summary and footer: the project's reader recovers it, but rosbags, mcap's seeking reader and
Foxglove refuse it ("File end magic is invalid"). This reads every complete record front to
back (schemas, channels, metadata, the messages of every complete chunk; at most the chunk
that was open when the recorder died is lost) and writes them into a new file with chunk
indexes, statistics and summary. Without --output the file is repaired in place: the new
file is written next to it and renamed over it only once complete, and the damaged original
is kept as FILE.damaged. A file that is already complete is left alone. Pure: no rclpy.
"""

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import Writer

from swimmer_model.recording.reader import MAGIC, RecordingError, Scan
from swimmer_model.recording.writer import COMPRESSIONS, LIBRARY, PROFILE

DAMAGED_SUFFIX = '.damaged'
RECOVERED_CHUNK = 1024 * 1024  # bytes per chunk of the repaired file


@dataclass(frozen=True)
class Repaired:
    """What recover() did: where the file is, how many messages it holds, the original."""

    path: Path
    messages: int
    original: Path | None  # the damaged file kept, None if it was already complete


def is_complete(path: Path) -> bool:
    """Whether the file ends with its footer and a summary that mcap's seeking reader reads."""
    try:
        with open(path, 'rb') as stream:
            stream.seek(0, os.SEEK_END)
            if stream.tell() < 2 * len(MAGIC):
                return False
            stream.seek(-len(MAGIC), os.SEEK_END)
            if stream.read() != MAGIC:
                return False
            stream.seek(0)
            return make_reader(stream).get_summary() is not None
    except (OSError, McapError, ValueError):
        return False


def recover(path: str | Path, output: str | Path | None = None) -> Repaired:
    """Rewrite `path` into a complete MCAP at `output` (default: in place); see the module.

    Raises RecordingError with a one-line reason (not an MCAP file, unreadable, disk full).
    """
    path = Path(path)
    if output is None and is_complete(path):
        return Repaired(path, _count(path), None)
    scan = Scan(path)
    target = Path(output) if output is not None else path
    partial = target.with_name(f'.{target.name}.recovering')
    try:
        with open(partial, 'wb') as stream:
            _write(scan, stream)
            stream.flush()
            os.fsync(stream.fileno())
        original = None
        if output is None:
            original = path.with_name(path.name + DAMAGED_SUFFIX)
            os.replace(path, original)
        os.replace(partial, target)
    except OSError as error:
        partial.unlink(missing_ok=True)
        raise RecordingError(f'{error.filename or target}: {error.strerror or error}') from None
    return Repaired(target, len(scan.entries), original)


def _write(scan: Scan, stream) -> None:
    writer = Writer(stream, chunk_size=RECOVERED_CHUNK, compression=COMPRESSIONS['zstd'])
    writer.start(profile=PROFILE, library=LIBRARY)
    for name, values in scan.metadata.items():
        writer.add_metadata(name, values)
    schema_ids = {0: 0}
    for old_id, schema in sorted(scan.schemas.items()):
        schema_ids[old_id] = writer.register_schema(schema.name, schema.encoding, schema.data)
    channel_ids = {}
    for old_id, channel in sorted(scan.channels.items()):
        channel_ids[old_id] = writer.register_channel(
            channel.topic,
            channel.message_encoding,
            schema_ids.get(channel.schema_id, 0),
            dict(channel.metadata),
        )
    for _, _, message in scan.entries:
        writer.add_message(
            channel_ids[message.channel_id],
            message.log_time,
            message.data,
            message.publish_time,
            message.sequence,
        )
    writer.finish()


def _count(path: Path) -> int:
    with open(path, 'rb') as stream:
        statistics = make_reader(stream).get_summary().statistics
    return statistics.message_count if statistics else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='recover',
        description=__doc__.split('\n\n')[1].split('\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('file', type=Path, help='the MCAP file a killed recorder left')
    parser.add_argument('--output', type=Path, help='write the repaired file here instead')
    args = parser.parse_args(argv)
    try:
        result = recover(args.file, args.output)
    except RecordingError as error:
        print(f'recover: {error}', file=sys.stderr)
        return 1
    if result.original is None and args.output is None:
        print(f'recover: {result.path} is complete ({result.messages} messages); left alone')
    else:
        kept = f'; the damaged file is {result.original}' if result.original else ''
        print(f'recover: {result.path}: {result.messages} messages, indexed{kept}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
