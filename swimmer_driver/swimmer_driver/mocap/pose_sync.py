"""Frames out of per-link pose messages that arrive one by one (a ROS mocap driver publishes
one topic per rigid body): poses whose stamps agree within a tolerance form one frame.

A frame is handed over as soon as every link has arrived, or, incomplete (the missing links
untracked), once a pose `timeout` newer has been seen; frames always leave in stamp order,
and a pose older than a frame already handed over is dropped as late.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from swimmer_driver.mocap.planar import PlanarPose
from swimmer_driver.mocap.tracker import MocapSample
from swimmer_model.units import NS_PER_S


@dataclass
class _Pending:
    stamp_ns: int
    links: dict[int, PlanarPose | None] = field(default_factory=dict)


@dataclass
class SyncStats:
    """Totals since start."""

    frames: int = 0
    incomplete: int = 0  # frames handed over with links missing
    late: int = 0  # poses dropped: their frame had already been handed over


class PoseFrameAssembler:
    """Groups (link, stamp, pose) arrivals into MocapSamples numbered 0, 1, 2, ..."""

    def __init__(self, n_links: int, tolerance: float, timeout: float) -> None:
        self.n_links = n_links
        self.stats = SyncStats()
        self._tolerance_ns = round(tolerance * NS_PER_S)
        self._timeout_ns = round(timeout * NS_PER_S)
        self._pending: list[_Pending] = []  # in stamp order
        self._emitted_ns: int | None = None

    def add(
        self, link: int, stamp_ns: int, pose: PlanarPose | None
    ) -> list[tuple[MocapSample, int]]:
        """Take one link's pose (None: unusable) stamped `stamp_ns` [ns]; return the frames
        now complete or timed out, each with its stamp [ns], oldest first."""
        if self._emitted_ns is not None and stamp_ns <= self._emitted_ns + self._tolerance_ns:
            self.stats.late += 1
            return []
        frame = self._frame_at(stamp_ns)
        frame.links[link] = pose
        if len(frame.links) == self.n_links:
            ready = self._pending.index(frame) + 1
        else:
            newest = self._pending[-1].stamp_ns
            ready = sum(1 for f in self._pending if f.stamp_ns < newest - self._timeout_ns)
        return [self._emit(pending) for pending in self._take(ready)]

    def _frame_at(self, stamp_ns: int) -> _Pending:
        """The pending frame within tolerance of stamp_ns, or a new one in stamp order."""
        for index, pending in enumerate(self._pending):
            if abs(pending.stamp_ns - stamp_ns) <= self._tolerance_ns:
                return pending
            if pending.stamp_ns > stamp_ns:
                self._pending.insert(index, _Pending(stamp_ns))
                return self._pending[index]
        self._pending.append(_Pending(stamp_ns))
        return self._pending[-1]

    def _take(self, count: int) -> list[_Pending]:
        taken, self._pending = self._pending[:count], self._pending[count:]
        return taken

    def _emit(self, pending: _Pending) -> tuple[MocapSample, int]:
        links = tuple(pending.links.get(k) for k in range(self.n_links))
        if len(pending.links) < self.n_links:
            self.stats.incomplete += 1
        sample = MocapSample(self.stats.frames, pending.stamp_ns / NS_PER_S, links)
        self.stats.frames += 1
        self._emitted_ns = pending.stamp_ns
        return sample, pending.stamp_ns
