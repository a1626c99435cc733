"""Mocap input from per-link pose topics, without ROS: each link's 3-D pose (z up) in,
complete frames out.

Each pose becomes a planar pose (planar.planar_pose; None if it holds an unusable number)
and poses are grouped into frames by stamp (pose_sync.PoseFrameAssembler); a frame keeps
the driver's stamp, which is already ROS time. The node subscribes the topics.
"""

from __future__ import annotations

from swimmer_driver.mocap.diagnostics import InputCounters
from swimmer_driver.mocap.planar import planar_pose
from swimmer_driver.mocap.pose_sync import PoseFrameAssembler
from swimmer_driver.mocap.tracker import SampleSink

UP_AXIS = 'z'


def topic_names(pattern: str, names: tuple[str, ...]) -> tuple[str, ...]:
    """Each rigid body's topic; ValueError if the pattern substitutes more than {name}."""
    try:
        pattern.format(name='')
    except (KeyError, IndexError, ValueError):
        raise ValueError(
            f'pose_topic_pattern {pattern!r}: only {{name}} may be substituted'
        ) from None
    return tuple(pattern.format(name=name) for name in names)


class PoseTopics:
    """Hands each complete frame of link poses to `sink`; counts what it could not use."""

    def __init__(self, topics: tuple[str, ...], assembler: PoseFrameAssembler, sink: SampleSink):
        self.topics = topics
        self._assembler = assembler
        self._sink = sink
        self.unusable = 0  # poses with a NaN, infinite or out-of-range number

    def add(
        self,
        link: int,
        stamp_ns: int,
        position: tuple[float, float, float],
        orientation: tuple[float, float, float, float],
    ) -> None:
        """One link's pose (position, quaternion (x, y, z, w)) at stamp_ns [ns]."""
        pose = planar_pose(position, orientation, UP_AXIS)
        self.unusable += pose is None
        for sample, frame_stamp_ns in self._assembler.add(link, stamp_ns, pose):
            self._sink(sample, frame_stamp_ns)

    def status(self) -> dict[str, str]:
        """Input counters for diagnostics."""
        stats = self._assembler.stats
        return {
            'input': 'pose_topics',
            'topics': ' '.join(self.topics),
            'incomplete frames': str(stats.incomplete),
            'late poses': str(stats.late),
            'unusable poses': str(self.unusable),
        }

    def counters(self) -> InputCounters:
        """Totals for the bridge's health report: poses that held no usable number."""
        return InputCounters(rejected=self.unusable)
