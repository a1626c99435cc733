"""The swimmer's coordinate frames for viewers: the TF tree, odometry twists, path and walls.

The tree (frame ids; NS is the robot's namespace without slashes, e.g. ``swimmer``):

    pool                          z up, origin at a corner of the water, x along the long side
    +-- mocap                     static: the tracker's own frame (Motive's Y-up: +90 deg about x)
    +-- NS/body                   measured: the base link's centre, x along its major axis
    |   +-- NS/<link>             measured: each link's frame from the mocap (the base: identity)
    +-- NS/predicted/body         the model's predicted body pose (re-anchored each cycle)
        +-- NS/predicted/<link>   the measured shape (joint angles) placed on the predicted body

/tf and /tf_static are global topics, so the namespace prefix keeps two robots apart. Values
here are planar (x, y, yaw) [m, m, rad]; the node turns them into TransformStamped.
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses

POOL_FRAME = 'pool'
MOCAP_FRAME = 'mocap'
BODY = 'body'
PREDICTED = 'predicted'
# Motive Y-up -> pool z-up, pool (x, y, z) = Motive (x, -z, y): a +90 deg turn about x.
TRACKER_ROTATION = {
    'y': (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)),
    'z': (0.0, 0.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class Frame:
    """One transform: child's pose in parent [m, m, rad], or a full quaternion (qx, qy, qz, qw)."""

    parent: str
    child: str
    x: float
    y: float
    yaw: float = 0.0
    quaternion: tuple[float, float, float, float] | None = None

    def rotation(self) -> tuple[float, float, float, float]:
        """(qx, qy, qz, qw) of the child's orientation in the parent."""
        if self.quaternion is not None:
            return self.quaternion
        return 0.0, 0.0, math.sin(self.yaw / 2.0), math.cos(self.yaw / 2.0)


def frame_prefix(namespace: str) -> str:
    """The frame id prefix of a robot namespace: '/swimmer' -> 'swimmer/', '/' -> ''."""
    name = namespace.strip('/')
    return f'{name}/' if name else ''


class SwimmerFrames:
    """Frame ids and transforms of one robot, from its links' names and geometry."""

    def __init__(self, swimmer: Swimmer, namespace: str) -> None:
        prefix = frame_prefix(namespace)
        names = [link.name for link in swimmer.links]
        self.swimmer = swimmer
        self.body = f'{prefix}{BODY}'
        self.links = tuple(f'{prefix}{name}' for name in names)
        self.predicted_body = f'{prefix}{PREDICTED}/{BODY}'
        self.predicted_links = tuple(f'{prefix}{PREDICTED}/{name}' for name in names)

    @staticmethod
    def static(up_axis: str) -> list[Frame]:
        """pool -> mocap: where the tracker's frame sits in the pool frame (its up axis)."""
        return [Frame(POOL_FRAME, MOCAP_FRAME, 0.0, 0.0, quaternion=TRACKER_ROTATION[up_axis])]

    def measured(
        self, body: Sequence[float], links: np.ndarray, valid: Sequence[bool]
    ) -> list[Frame]:
        """pool -> body and body -> each tracked link, from the measured poses (N, 3) in the
        pool frame; an untracked link gets no transform (TF keeps its last one)."""
        relative = se2.compose(se2.inverse(np.asarray(body, dtype=float)), np.asarray(links))
        return [Frame(POOL_FRAME, self.body, *map(float, body))] + [
            Frame(self.body, child, *map(float, pose))
            for child, pose, ok in zip(self.links, relative, valid, strict=True)
            if ok
        ]

    def predicted(self, body: Sequence[float], theta: Sequence[float]) -> list[Frame]:
        """pool -> predicted body and predicted body -> each link at joint angles theta."""
        local = link_poses(self.swimmer, np.asarray(theta, dtype=float))
        return [Frame(POOL_FRAME, self.predicted_body, *map(float, body))] + [
            Frame(self.predicted_body, child, *map(float, pose))
            for child, pose in zip(self.predicted_links, local, strict=True)
        ]


class TwistEstimator:
    """Body-frame velocity (vx, vy, wz) [m/s, m/s, rad/s] from successive poses.

    The displacement between two poses, in the frame of the first, over their time apart: a
    first-order estimate, exact for straight motion, good to O(wz dt) otherwise. Unchanged by
    a constant re-anchoring of the poses (it is left-invariant), so the open-loop prediction
    gives the re-anchored prediction's twist without the jumps at cycle starts.
    """

    def __init__(self) -> None:
        self._last: tuple[float, np.ndarray] | None = None

    def update(self, t: float, pose: Sequence[float]) -> tuple[float, float, float]:
        """The twist from the previous pose to this one at time t [s]; zeros for the first."""
        pose = np.asarray(pose, dtype=float)
        last, self._last = self._last, (t, pose)
        if last is None or t <= last[0]:
            return 0.0, 0.0, 0.0
        step = se2.compose(se2.inverse(last[1]), pose)
        step[2] = se2.wrap(step[2])
        return tuple(float(v) for v in step / (t - last[0]))


class PathHistory:
    """The last `length` poses, one at most every `period` seconds: a path to draw."""

    def __init__(self, period: float, length: int) -> None:
        if not (period > 0 and length > 1):
            raise ValueError(f'path needs a period > 0 s and length > 1, got {period}, {length}')
        self.period = period
        self.poses: deque[tuple[float, float, float, float]] = deque(maxlen=length)

    def add(self, t: float, pose: Sequence[float]) -> bool:
        """Keep (t, x, y, yaw) if period has passed since the last kept pose; True if kept."""
        if self.poses and t - self.poses[-1][0] < self.period:
            return False
        self.poses.append((t, *map(float, pose[:3])))
        return True


def wall_outline(length: float, width: float) -> list[tuple[float, float]]:
    """The pool's inner outline as a closed polyline in the pool frame [m]."""
    return [(0.0, 0.0), (length, 0.0), (length, width), (0.0, width), (0.0, 0.0)]


class StampJoin:
    """Pairs each prediction with the joint angles of the state of the same stamp, in
    whichever order the two arrive (they come from two publishers); keeps the newest
    `memory` of each side unpaired."""

    def __init__(self, memory: int) -> None:
        self.memory = memory
        self._thetas: OrderedDict[object, list[float]] = OrderedDict()
        self._waiting: OrderedDict[object, object] = OrderedDict()

    def add_state(self, stamp: object, theta: list[float]) -> object | None:
        """Keep a state's joint angles; return the prediction that waited for them, if any."""
        self._keep(self._thetas, stamp, theta)
        return self._waiting.pop(stamp, None)

    def add_prediction(self, stamp: object, prediction: object) -> list[float] | None:
        """The joint angles of the prediction's state, or None: then it waits for them."""
        theta = self._thetas.get(stamp)
        if theta is None:
            self._keep(self._waiting, stamp, prediction)
        return theta

    def _keep(self, table: OrderedDict, stamp: object, value: object) -> None:
        table[stamp] = value
        while len(table) > self.memory:
            table.popitem(last=False)
