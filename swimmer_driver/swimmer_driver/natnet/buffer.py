"""Bounds-checked little-endian reading and writing of NatNet payloads."""

from __future__ import annotations

import struct

from swimmer_driver.natnet.errors import NatNetError

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

INT16 = struct.Struct('<h')
UINT16 = struct.Struct('<H')
INT32 = struct.Struct('<i')
UINT32 = struct.Struct('<I')
UINT64 = struct.Struct('<Q')
FLOAT32 = struct.Struct('<f')
FLOAT64 = struct.Struct('<d')
BOOL8 = struct.Struct('<?')
VEC3 = struct.Struct('<3f')
QUAT = struct.Struct('<4f')

TEXT_ENCODING = 'utf-8'
MIN_CSTRING = 1  # bytes of the shortest string: its NUL


class ParseBuffer:
    """A read cursor over `data[offset:end]` whose every read is bounds-checked.

    Offsets in error messages are absolute positions in `data` (the whole packet when the
    buffer wraps a received datagram).
    """

    __slots__ = ('_data', '_offset', '_end')

    def __init__(self, data: bytes, offset: int = 0, end: int | None = None) -> None:
        self._data = bytes(data)
        self._offset = offset
        self._end = len(self._data) if end is None else end

    @property
    def offset(self) -> int:
        """Absolute position of the next byte to read."""
        return self._offset

    @property
    def remaining(self) -> int:
        """Bytes left before the end of this buffer."""
        return self._end - self._offset

    def _advance(self, size: int, what: str) -> int:
        start = self._offset
        if size > self._end - start:
            raise NatNetError(
                f'truncated {what}: needs {size} bytes at offset {start}, {self._end - start} left'
            )
        self._offset = start + size
        return start

    def unpack(self, fmt: struct.Struct, what: str) -> tuple:
        """Read one struct."""
        return fmt.unpack_from(self._data, self._advance(fmt.size, what))

    def unpack_array(self, fmt: struct.Struct, count: int, what: str) -> list[tuple]:
        """Read `count` consecutive structs."""
        start = self._advance(fmt.size * count, what)
        return list(fmt.iter_unpack(self._data[start : self._offset]))

    def int16(self, what: str) -> int:
        return INT16.unpack_from(self._data, self._advance(2, what))[0]

    def uint16(self, what: str) -> int:
        return UINT16.unpack_from(self._data, self._advance(2, what))[0]

    def int32(self, what: str) -> int:
        return INT32.unpack_from(self._data, self._advance(4, what))[0]

    def uint32(self, what: str) -> int:
        return UINT32.unpack_from(self._data, self._advance(4, what))[0]

    def uint64(self, what: str) -> int:
        return UINT64.unpack_from(self._data, self._advance(8, what))[0]

    def float32(self, what: str) -> float:
        return FLOAT32.unpack_from(self._data, self._advance(4, what))[0]

    def float64(self, what: str) -> float:
        return FLOAT64.unpack_from(self._data, self._advance(8, what))[0]

    def bool8(self, what: str) -> bool:
        return self._data[self._advance(1, what)] != 0

    def vec3(self, what: str) -> Vec3:
        return VEC3.unpack_from(self._data, self._advance(12, what))

    def quat(self, what: str) -> Quat:
        return QUAT.unpack_from(self._data, self._advance(16, what))

    def raw(self, size: int, what: str) -> bytes:
        """Read `size` bytes as they are."""
        start = self._advance(size, what)
        return self._data[start : self._offset]

    def cstring(self, what: str) -> str:
        """Read a NUL-terminated string."""
        start = self._offset
        nul = self._data.find(b'\0', start, self._end)
        if nul < 0:
            raise NatNetError(f'unterminated {what}: no NUL between offset {start} and {self._end}')
        self._offset = nul + 1
        return self._data[start:nul].decode(TEXT_ENCODING, errors='replace')

    def fixed_string(self, size: int, what: str) -> str:
        """Read a `size`-byte field holding a NUL-terminated string; bytes after the NUL are
        ignored."""
        field = self.raw(size, what)
        return field.split(b'\0', 1)[0].decode(TEXT_ENCODING, errors='replace')

    def count(self, what: str, item_size: int) -> int:
        """Read an int32 item count and check that many items of at least `item_size` bytes fit."""
        offset = self._offset
        return self.check_count(self.int32(f'{what} count'), item_size, what, offset)

    def check_count(self, count: int, item_size: int, what: str, offset: int) -> int:
        """Return `count` if it is non-negative and that many `item_size`-byte items fit."""
        if count < 0 or count * item_size > self._end - self._offset:
            raise NatNetError(
                f'bad {what} count {count} at offset {offset}: {self._end - self._offset} bytes '
                f'left, {item_size} or more needed per item'
            )
        return count

    def section(self, size: int, what: str) -> ParseBuffer:
        """Split off the next `size` bytes as their own buffer and skip them here."""
        if size < 0:
            raise NatNetError(f'negative byte count {size} of {what} at offset {self._offset}')
        start = self._advance(size, what)
        return ParseBuffer(self._data, start, self._offset)

    def expect_end(self, what: str) -> None:
        """Check that everything was read."""
        if self._offset != self._end:
            raise NatNetError(
                f'{self._end - self._offset} unread bytes after {what} at offset {self._offset}'
            )


class PackBuffer:
    """A growing little-endian byte buffer with the write methods matching ParseBuffer.

    `struct.error` (a value out of range for its field) propagates; `packet.encode_packet`
    turns it into NatNetError.
    """

    __slots__ = ('_data',)

    def __init__(self) -> None:
        self._data = bytearray()

    def __len__(self) -> int:
        return len(self._data)

    def getvalue(self) -> bytes:
        return bytes(self._data)

    def pack(self, fmt: struct.Struct, *values: object) -> None:
        self._data += fmt.pack(*values)

    def int16(self, value: int) -> None:
        self._data += INT16.pack(value)

    def uint16(self, value: int) -> None:
        self._data += UINT16.pack(value)

    def int32(self, value: int) -> None:
        self._data += INT32.pack(value)

    def uint32(self, value: int) -> None:
        self._data += UINT32.pack(value)

    def uint64(self, value: int) -> None:
        self._data += UINT64.pack(value)

    def float32(self, value: float) -> None:
        self._data += FLOAT32.pack(value)

    def float64(self, value: float) -> None:
        self._data += FLOAT64.pack(value)

    def bool8(self, value: bool) -> None:
        self._data += BOOL8.pack(value)

    def vec3(self, value: Vec3) -> None:
        self._data += VEC3.pack(*value)

    def quat(self, value: Quat) -> None:
        self._data += QUAT.pack(*value)

    def raw(self, value: bytes) -> None:
        self._data += value

    def cstring(self, value: str) -> None:
        encoded = value.encode(TEXT_ENCODING)
        if b'\0' in encoded:
            raise struct.error(f'string {value!r} contains NUL')
        self._data += encoded + b'\0'

    def fixed_string(self, value: str, size: int) -> None:
        encoded = value.encode(TEXT_ENCODING)
        if len(encoded) >= size or b'\0' in encoded:
            raise struct.error(f'string {value!r} does not fit a {size}-byte field')
        self._data += encoded.ljust(size, b'\0')

    def begin_size(self) -> int:
        """Reserve an int32 byte count; pass the returned position to `end_size`."""
        position = len(self._data)
        self._data += b'\0\0\0\0'
        return position

    def end_size(self, position: int) -> None:
        """Fill the byte count reserved at `position` with the bytes written since."""
        INT32.pack_into(self._data, position, len(self._data) - position - 4)
