"""NatNet protocol versions and the bitstream layout each one implies."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, NamedTuple

from swimmer_driver.natnet.errors import NatNetError

if TYPE_CHECKING:
    from swimmer_driver.natnet.buffer import PackBuffer, ParseBuffer


_VERSION = struct.Struct('<4B')


class Version(NamedTuple):
    """A NatNet (or application) version, major.minor.build.revision; compares as a tuple."""

    major: int
    minor: int = 0
    build: int = 0
    revision: int = 0

    @classmethod
    def read(cls, buf: ParseBuffer, what: str) -> Version:
        """Read four unsigned bytes."""
        return cls(*buf.unpack(_VERSION, what))

    def write(self, out: PackBuffer) -> None:
        """Write four unsigned bytes."""
        out.pack(_VERSION, *self)

    @classmethod
    def parse(cls, text: str) -> Version:
        """Parse '4.1' or '4.1.0.0'; ValueError for anything else."""
        parts = text.split('.')
        if not 1 <= len(parts) <= 4:
            raise ValueError(f'not a version: {text!r}')
        return cls(*(int(part) for part in parts))

    def __str__(self) -> str:
        return '.'.join(str(part) for part in self)


# Bitstreams whose layouts are implemented and tested (Motive 2.x streams 3.x, Motive 3.x 4.x;
# 4.2 is Motive 3.1 and later, the newest the current NatNet SDK documents).
SUPPORTED_VERSIONS = (Version(3, 0), Version(3, 1), Version(4, 0), Version(4, 1), Version(4, 2))
NEWEST_VERSION = SUPPORTED_VERSIONS[-1]


@dataclass(frozen=True)
class Layout:
    """The version-dependent fields of a NatNet 3.x/4.x bitstream.

    3.0 and 3.1 share one layout, as in OptiTrack's depacketizer, which gates nothing on 3.x
    minor versions.
    """

    section_sizes: bool  # 4.1+: an int32 byte count after each frame section's item count,
    #                      and after each data description's type
    assets: bool  # 4.1+: an asset section in frames (and asset data descriptions)
    precision_timestamp: bool  # 4.1+: two uint32 (seconds, fraction) after the tick stamps
    rigid_body_marker_names: bool  # 4.0+: marker names in rigid body descriptions
    rigid_body_orientation: bool  # 4.2+: an orientation quaternion after a rigid body
    #                               description's offset


@cache
def layout_of(version: Version) -> Layout:
    """The layout of a bitstream version; NatNetError for a version whose layout this codec
    does not know (before 3.0, or a 4.x minor after the newest supported one): guessing
    would misread every frame."""
    if version.major != 3 and not (version.major == 4 and version.minor <= NEWEST_VERSION.minor):
        raise NatNetError(
            f'unsupported NatNet version {version}: this codec reads 3.x and 4.0 to '
            f'{NEWEST_VERSION.major}.{NEWEST_VERSION.minor}'
        )
    v41 = version >= (4, 1)
    return Layout(
        section_sizes=v41,
        assets=v41,
        precision_timestamp=v41,
        rigid_body_marker_names=version.major >= 4,
        rigid_body_orientation=version >= (4, 2),
    )
