"""A session's command key: setpoints and gait modulations are trusted for who signed them.

Anyone on a session's ROS domain can publish on its topics and copy any name or id it sees,
so a command is trusted only if it carries a tag that needs a secret no outsider has: an
HMAC-SHA256 over the command's fields under a random key the session runner makes for each
run (a file readable by its owner only, never a parameter: parameters can be read by anyone
on the graph). The gait generator signs its setpoints, the steering node its modulations;
the servo driver and the gait generator refuse what does not verify. A recorded command
cannot be replayed into a later session (another key) and, within a session, a copied one is
refused as older than the newest the receiver took. Pure: hashlib and hmac only.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import struct
from collections.abc import Sequence
from pathlib import Path

KEY_BYTES = 32  # [bytes] of randomness in a key
TAG_BYTES = hashlib.sha256().digest_size  # [bytes] in a tag


class CommandKeyError(ValueError):
    """A key file that cannot be used; the message is one line naming the file."""


def create_key(path: Path) -> Path:
    """Write a new random key to `path` (created here, owner read/write only, never an
    existing file); the path."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as error:
        raise CommandKeyError(f'{path}: cannot create the command key: {error.strerror}') from None
    with os.fdopen(fd, 'w') as file:
        file.write(os.urandom(KEY_BYTES).hex() + '\n')
    return path


def load_key(path: str | Path) -> bytes:
    """The key in `path`; CommandKeyError when it is missing, readable by others or not a key."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        text = path.read_text().strip()
    except OSError as error:
        raise CommandKeyError(f'{path}: cannot read the command key: {error.strerror}') from None
    if mode & 0o077:
        raise CommandKeyError(f'{path}: the command key is readable by others (chmod 600 it)')
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b''
    if len(key) != KEY_BYTES:
        raise CommandKeyError(f'{path}: not a command key ({2 * KEY_BYTES} hex digits)')
    return key


def signer_from_file(path: str | Path) -> CommandSigner | None:
    """The signer of the key in `path`, None for '' (no key: nothing signed or checked);
    CommandKeyError as load_key."""
    return CommandSigner(load_key(path)) if str(path) else None


def _text(value: str) -> bytes:
    data = value.encode()
    return struct.pack('<I', len(data)) + data


def _floats(values: Sequence[float]) -> bytes:
    return struct.pack(f'<I{len(values)}d', len(values), *values)


class CommandSigner:
    """Tags for setpoints and modulations under one key, and their checks."""

    def __init__(self, key: bytes) -> None:
        self._key = key

    def _tag(self, kind: bytes, body: bytes) -> bytes:
        return hmac.new(self._key, kind + b'\0' + body, hashlib.sha256).digest()

    def setpoint_tag(
        self,
        stamp_ns: int,
        names: Sequence[str],
        position: Sequence[float],
        velocity: Sequence[float],
        gait_id: str,
        cycle: int,
        state: int,
    ) -> bytes:
        """The tag of a JointSetpoints' fields that move the servos."""
        body = b''.join(
            [
                struct.pack('<q', stamp_ns),
                struct.pack('<I', len(names)),
                *(_text(n) for n in names),
                _floats(position),
                _floats(velocity),
                _text(gait_id),
                struct.pack('<IB', cycle, state),
            ]
        )
        return self._tag(b'setpoint', body)

    def modulation_tag(
        self,
        stamp_ns: int,
        gait_id: str,
        cycle: int,
        amplitude: float,
        phase: float,
        offset: float,
        stop: bool,
    ) -> bytes:
        """The tag of a GaitModulation's fields."""
        body = b''.join(
            [
                struct.pack('<q', stamp_ns),
                _text(gait_id),
                struct.pack('<I3d?', cycle, amplitude, phase, offset, stop),
            ]
        )
        return self._tag(b'modulation', body)

    @staticmethod
    def matches(tag: bytes | Sequence[int], expected: bytes) -> bool:
        """Whether a received tag is the expected one (constant time)."""
        return hmac.compare_digest(bytes(tag), expected)
