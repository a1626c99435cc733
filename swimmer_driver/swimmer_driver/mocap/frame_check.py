"""Wire values checked before any of them is used: a decoded NatNet frame is accepted or
dropped with a reason, so that no NaN, infinity, absurd number or stray frame reaches the
clock-offset filter, the tracker or the smoothing windows.

A decoder only proves that a datagram has the right shape; corrupt bytes still decode into
NaN timestamps, infinite quaternions or frame numbers from nowhere. `FrameCheck` refuses:

- a timestamp that is not finite or outside [0, MAX_TIMESTAMP] s;
- a frame out of sequence: Motive's frame numbers and times advance together (time step =
  frame step x frame period, within PERIOD_TOLERANCE; Motive's agree to 1e-13 s), so a
  frame whose number or time does not continue the stream is dropped. A real restart (a new
  take, Motive restarted, the rate changed) is a new sequence that RESTART_FRAMES frames in
  a row continue (numbers and times advancing together) with no frame of the old stream
  among them: its frames are dropped until then, so corrupt or replayed frames that happen
  to continue each other are never taken for a new stream;
- a tracked rigid body whose position is not finite or beyond MAX_POSITION m from the
  origin, whose orientation is not finite or not a unit quaternion (within
  QUATERNION_NORM_RANGE), or whose mean marker error is not finite or outside
  [0, MAX_MEAN_ERROR] m;
- two rigid bodies with the same id.

Untracked rigid bodies (Motive streams zeros for them) are not checked: nothing uses them.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from swimmer_driver.natnet.client import MAX_FRAME_GAP, RESTART_FRAMES
from swimmer_driver.natnet.frame import Frame

MAX_TIMESTAMP = 1e7  # [s] Motive's time since start: 115 days
MAX_POSITION = 1e3  # [m] from the tracker's origin
QUATERNION_NORM_RANGE = (0.5, 1.5)  # a stream of float32 unit quaternions is within 1e-6 of 1
MAX_MEAN_ERROR = 1.0  # [m] mean marker residual
MAX_FRAME_STEP = MAX_FRAME_GAP  # frames a stream may skip and still continue (278 s at 360 Hz)
MAX_PERIOD = 1.0  # [s] the longest frame period of a stream (1 Hz)
MAX_POSITION_SQUARED = MAX_POSITION * MAX_POSITION
NORM_SQUARED_RANGE = tuple(norm * norm for norm in QUATERNION_NORM_RANGE)
PERIOD_TOLERANCE = 0.02  # a time step may differ from frames x period by this many periods

TIMESTAMP_NOT_FINITE = 'timestamp not finite'
TIMESTAMP_OUT_OF_RANGE = 'timestamp out of range'
OUT_OF_SEQUENCE = 'frame number or time out of sequence'
POSITION_BAD = 'position not finite or out of range'
ORIENTATION_BAD = 'orientation not finite or not a unit quaternion'
MEAN_ERROR_BAD = 'mean marker error not finite or out of range'
DUPLICATE_ID = 'rigid body id repeated'
REASONS = (
    TIMESTAMP_NOT_FINITE,
    TIMESTAMP_OUT_OF_RANGE,
    OUT_OF_SEQUENCE,
    POSITION_BAD,
    ORIENTATION_BAD,
    MEAN_ERROR_BAD,
    DUPLICATE_ID,
)


@dataclass
class _Point:
    frame_number: int
    time: float


class FrameCheck:
    """Accepts or drops frames; `dropped` counts the drops by reason.

    The stream's timing is its first accepted frame (the anchor) and the period from the
    anchor to the last accepted frame: a frame must fall where that line predicts, so one
    accepted frame with a slightly corrupt time moves the prediction by a fraction of its
    error divided by the frames since the anchor, not by the whole error.
    """

    def __init__(self) -> None:
        self.dropped: Counter[str] = Counter()
        self.restarts = 0  # streams restarted (a new sequence continued RESTART_FRAMES times)
        self._anchor: _Point | None = None
        self._last: _Point | None = None
        self._candidate: list[_Point] = []  # a new sequence under way, oldest first
        self._misses = 0  # frames in a row that continued neither stream (0 or 1)

    def check(self, frame: Frame) -> str:
        """'' if the frame may be used, else why not (and it is counted)."""
        reason = _value_problem(frame) or self._sequence_problem(frame)
        if reason:
            self.dropped[reason] += 1
        return reason

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def _sequence_problem(self, frame: Frame) -> str:
        point = _Point(frame.frame_number, frame.timestamp)
        if self._anchor is None or _continues(self._anchor, self._last, point):
            self._anchor = self._anchor or point
            self._last, self._candidate, self._misses = point, [], 0
            return ''
        candidate = self._candidate
        if candidate and _continues(candidate[0], candidate[-1], point):
            candidate.append(point)
            self._misses = 0
        elif self._misses or len(candidate) < 2:  # one stray does not end a new sequence
            self._candidate, self._misses = [point], 0
        else:
            self._misses = 1
        if len(self._candidate) <= RESTART_FRAMES:
            return OUT_OF_SEQUENCE
        self.restarts += 1
        self._anchor, self._last, self._candidate = self._candidate[0], point, []
        return ''


def _continues(anchor: _Point, last: _Point, point: _Point) -> bool:
    """Whether `point` continues the sequence from `anchor` to `last`: it follows `last`
    and falls where the line from the anchor through `last` predicts."""
    if not _follows(last, point):
        return False
    if last.frame_number == anchor.frame_number:
        return True  # the second frame: no period yet
    period = (last.time - anchor.time) / (last.frame_number - anchor.frame_number)
    predicted = anchor.time + (point.frame_number - anchor.frame_number) * period
    return abs(point.time - predicted) <= PERIOD_TOLERANCE * period


def _follows(previous: _Point, point: _Point) -> bool:
    """Whether `point` can come after `previous` in one stream: later in number and time,
    by no more than MAX_FRAME_STEP frames and MAX_PERIOD per frame."""
    frames = point.frame_number - previous.frame_number
    step = point.time - previous.time
    return 1 <= frames <= MAX_FRAME_STEP and 0.0 < step <= frames * MAX_PERIOD


def _value_problem(frame: Frame) -> str:
    """Each range test is written so that NaN fails it (every comparison with NaN is false)
    and an infinity falls outside it: one comparison per value, on the hot path."""
    timestamp = frame.timestamp
    if not 0.0 <= timestamp <= MAX_TIMESTAMP:
        return TIMESTAMP_OUT_OF_RANGE if math.isfinite(timestamp) else TIMESTAMP_NOT_FINITE
    bodies = frame.rigid_bodies
    if len({body.id for body in bodies}) != len(bodies):
        return DUPLICATE_ID
    for body in bodies:
        if not body.tracking_valid:
            continue
        x, y, z = body.position
        if not x * x + y * y + z * z <= MAX_POSITION_SQUARED:
            return POSITION_BAD
        qx, qy, qz, qw = body.orientation
        if (
            not NORM_SQUARED_RANGE[0]
            <= qx * qx + qy * qy + qz * qz + qw * qw
            <= NORM_SQUARED_RANGE[1]
        ):
            return ORIENTATION_BAD
        if not 0.0 <= body.mean_error <= MAX_MEAN_ERROR:
            return MEAN_ERROR_BAD
    return ''
