"""Which setpoints the servo driver follows: one setpoint source per session.

With a source set (a session's run id), a setpoint naming a gait moves the servos only if
the gait is that source's ('<source>/...'); an idle setpoint (no gait id) only while the
session's gait generator is the topic's one publisher. The node feeds the gate the
topic's publishers (node name, namespace) from time to time; every publisher that is not
the session's generator is noted as foreign. Without a source every setpoint passes. Pure.
"""

from __future__ import annotations

from collections.abc import Iterable

from swimmer_driver.servo.core import DropReason


class SourceGate:
    """`refusal` for each setpoint, `note_publishers` for each look at the topic."""

    def __init__(self, source: str, publisher: str, namespace: str) -> None:
        """source: the session's run id ('' = any); publisher, namespace: the node name and
        namespace of the session's gait generator."""
        self.source = source
        self.own = (publisher, namespace)
        self.foreign: set[str] = set()  # full names of the other publishers seen last

    def refusal(self, gait_id: str, publishers: int) -> DropReason | None:
        """Why a setpoint with `gait_id` is not the session's, or None when it is (or no
        source is set); `publishers`: the topic's matched publisher count now."""
        if not self.source:
            return None
        if gait_id:
            return None if gait_id.startswith(f'{self.source}/') else DropReason.FOREIGN_GAIT
        # An idle setpoint names no gait: only trusted while nobody else publishes. The count
        # of matched publishers is current before any outsider's message can arrive.
        alone = publishers <= 1 and not self.foreign
        return None if alone else DropReason.FOREIGN_PUBLISHER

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
