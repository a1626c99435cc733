"""Which setpoints the servo driver follows: the session's only.

With the session's command key (swimmer_model.trust), a setpoint moves the servos only if
its tag verifies under the key: the tag covers every field that moves them (stamp, names,
positions, velocities, gait id, cycle, state), so nobody without the key can make one, and
a copy is older than the newest taken (the core drops it as out of order). The gait id and
who publishes then decide nothing (an outsider can copy a gait id and publish under any node
name); the publishers are still noted, for the diagnostics.

Without a key but with a source set (a session's run id), the older rule: a setpoint naming
a gait moves the servos only if the gait is that source's ('<source>/...'); an idle setpoint
(no gait id) only while the session's gait generator is the topic's one publisher. The node
feeds the gate the topic's publishers (node name, namespace) from time to time; every
publisher that is not the session's generator is noted as foreign. With neither, every
setpoint passes. Pure.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

from swimmer_driver.servo.core import DropReason
from swimmer_model.trust.command_key import CommandSigner


class Signature(NamedTuple):
    """A setpoint's signed fields besides its names, positions, velocities and gait id, and
    its tag (b'': unsigned)."""

    stamp_ns: int
    cycle: int
    state: int
    tag: bytes


UNSIGNED = Signature(0, 0, 0, b'')


class SourceGate:
    """`refusal` for each setpoint, `note_publishers` for each look at the topic."""

    def __init__(
        self, source: str, publisher: str, namespace: str, signer: CommandSigner | None = None
    ) -> None:
        """source: the session's run id ('' = any); publisher, namespace: the node name and
        namespace of the session's gait generator; signer: the session's command key (None:
        the source rule decides)."""
        self.source = source
        self.own = (publisher, namespace)
        self.signer = signer
        self.foreign: set[str] = set()  # full names of the other publishers seen last
        self._unsigned_said = False

    def refusal(
        self,
        gait_id: str,
        publishers: int,
        names: Sequence[str] = (),
        positions: Sequence[float] = (),
        velocities: Sequence[float] = (),
        signature: Signature = UNSIGNED,
    ) -> DropReason | None:
        """Why a setpoint with `gait_id` (and, with a key, these fields) is not the
        session's, or None when it is; `publishers`: the topic's matched publisher count now."""
        if self.signer is not None:
            stamp, cycle, state, tag = signature
            expected = self.signer.setpoint_tag(
                stamp, names, positions, velocities, gait_id, cycle, state
            )
            return None if self.signer.matches(tag, expected) else DropReason.UNSIGNED
        if not self.source:
            return None
        if gait_id:
            return None if gait_id.startswith(f'{self.source}/') else DropReason.FOREIGN_GAIT
        # An idle setpoint names no gait: only trusted while nobody else publishes. The count
        # of matched publishers is current before any outsider's message can arrive.
        alone = publishers <= 1 and not self.foreign
        return None if alone else DropReason.FOREIGN_PUBLISHER

    def refusal_line(self, reason: DropReason, gait_id: str) -> str | None:
        """The warning for a refused setpoint; for unsigned ones only the first (an intruder
        would otherwise fill the log), the rest counted."""
        if reason is not DropReason.UNSIGNED:
            return f'setpoint refused: {reason.value} (gait id {gait_id!r})'
        if self._unsigned_said:
            return None
        self._unsigned_said = True
        return (
            f'setpoint refused: not signed by the session (gait id {gait_id!r}); '
            f'further ones only counted (drops_{reason.value})'
        )

    def note_publishers(self, publishers: Iterable[tuple[str, str]]) -> list[str]:
        """Take the topic's publishers (node name, namespace) as they are now; the full
        names of the foreign ones not seen before, sorted (to warn about)."""
        found = {
            f'{namespace.rstrip("/")}/{name}'
            for name, namespace in publishers
            if (name, namespace) != self.own
        }
        new = sorted(found - self.foreign)
        self.foreign = found
        return new
