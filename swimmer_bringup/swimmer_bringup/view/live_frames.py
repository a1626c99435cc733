"""The frames node's core: each state and prediction turned into the transforms, odometry
and path poses to publish, as they arrive.

A prediction is drawn at the measured shape of its state (the joint angles of the state of
the same stamp), so it waits for that state (tf_tree.StampJoin). tf2 refuses a transform
repeated at one stamp (TF_REPEATED_DATA): a tree's transforms go out only for a stamp after
its last one, and a repeat is counted. Stamps are (sec, nanosec) pairs, handed back for the
messages; times [s] are the node's conversion of the same stamps. Pure Python.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from swimmer_bringup.view.tf_tree import (
    Frame,
    PathHistory,
    StampJoin,
    SwimmerFrames,
    TwistEstimator,
)
from swimmer_model.physics.geometry import Swimmer

Stamp = tuple[int, int]  # (sec, nanosec) of a header stamp
Pose = tuple[float, float, float]  # (x, y, yaw) [m, m, rad]
# States (and predictions) waiting for their other half: the model holds its first
# predictions until the gait's first setpoint, then sends them at once (60 s at 100 Hz).
JOIN_MEMORY = 6000
TREES = ('measured', 'predicted')


@dataclass(frozen=True)
class MeasuredState:
    """What a SwimmerState says for the viewers."""

    stamp: Stamp
    t: float  # [s] the stamp
    valid: bool
    body: Pose  # in the pool frame
    velocity: Pose  # (vx, vy, wz) in the body frame
    links: Sequence[Pose]  # in the pool frame
    link_valid: Sequence[bool]
    joint_angles: Sequence[float]


@dataclass(frozen=True)
class PredictedState:
    """What a ModelPrediction says for the viewers."""

    stamp: Stamp
    t: float  # [s] the stamp
    predicted: Pose  # re-anchored at each cycle start, in the pool frame
    open_loop: Pose  # from the trial's start


@dataclass(frozen=True)
class ViewUpdate:
    """What to publish for one state or prediction: transforms (none for a repeated stamp)
    and the odometry of `child` (pose in the pool frame, twist in the child frame)."""

    tree: str  # 'measured' or 'predicted'
    stamp: Stamp
    transforms: list[Frame]
    child: str
    pose: Pose
    twist: Pose


class LiveFrames:
    """One robot's frames, paths and counts, from its states and predictions."""

    def __init__(
        self,
        swimmer: Swimmer,
        namespace: str,
        path_sample: float,
        path_length: int,
        join_memory: int = JOIN_MEMORY,
    ) -> None:
        self.frames = SwimmerFrames(swimmer, namespace)
        self.paths = {tree: PathHistory(path_sample, path_length) for tree in TREES}
        self.counts = {'states': 0, 'predictions': 0, 'repeated stamps': 0}
        self._join = StampJoin(join_memory)
        self._predicted_twist = TwistEstimator()
        self._latest: dict[str, Stamp] = {tree: (-1, 0) for tree in TREES}

    def refusal(self, n_links: int) -> str | None:
        """Why a state with n_links links cannot be drawn; None if it can."""
        if n_links != len(self.frames.links):
            return f'state with {n_links} links, the robot has {len(self.frames.links)}: ignored'
        return None

    def add_state(self, state: MeasuredState) -> list[ViewUpdate]:
        """The prediction that waited for this state, then the state's own update (none if
        it measured no link)."""
        waiting = self._join.add_state(state.stamp, list(state.joint_angles))
        updates = [] if waiting is None else self.add_prediction(waiting)
        if not state.valid and not any(state.link_valid):
            return updates
        transforms = []
        if self._newer('measured', state.stamp):
            transforms = self.frames.measured(state.body, state.links, state.link_valid)
        self.paths['measured'].add(state.t, state.body)
        self.counts['states'] += 1
        return [
            *updates,
            ViewUpdate(
                'measured', state.stamp, transforms, self.frames.body, state.body, state.velocity
            ),
        ]

    def add_prediction(self, prediction: PredictedState) -> list[ViewUpdate]:
        """The prediction's update; none while its state is not here (it waits) or when that
        state has the wrong number of joints."""
        theta = self._join.add_prediction(prediction.stamp, prediction)
        if theta is None or len(theta) != self.frames.swimmer.n_joints:
            return []
        transforms = []
        if self._newer('predicted', prediction.stamp):
            transforms = self.frames.predicted(prediction.predicted, theta)
        twist = self._predicted_twist.update(prediction.t, prediction.open_loop)
        self.paths['predicted'].add(prediction.t, prediction.open_loop)
        self.counts['predictions'] += 1
        child = self.frames.predicted_body
        return [
            ViewUpdate(
                'predicted', prediction.stamp, transforms, child, prediction.predicted, twist
            )
        ]

    def summary(self) -> str:
        """The shutdown report's counts."""
        c = self.counts
        return (
            f'{c["states"]} states and {c["predictions"]} predictions, '
            f'{c["repeated stamps"]} with a repeated stamp (no /tf)'
        )

    def _newer(self, tree: str, stamp: Stamp) -> bool:
        """Whether stamp is after the last one of this tree's transforms (else counted)."""
        if stamp <= self._latest[tree]:
            self.counts['repeated stamps'] += 1
            return False
        self._latest[tree] = stamp
        return True
