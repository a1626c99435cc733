"""QoS profiles shared by every node of the stack.

Data topics are volatile: a subscriber gets live data only, from the moment it matched, so a
late joiner (a recorder, Foxglove, a console) never receives seconds of old messages in one
burst. The session starts its consumers (recorder, model, driver) before the gait, and the
gait generator waits for them to match, so nothing of the gait is lost to a late match.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,  # messages queued per subscriber while it is slow: 1 s of mocap
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Publishers of the data topics (setpoints, frames, states, predictions)."""

SUBSCRIBER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Live subscribers that want fresh data (driver, gait generator, steering): compatible with
DATA_QOS."""

BACKLOG_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,  # 10 s of mocap: a node stalled on a loaded machine catches up, loses nothing
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Subscribers whose every output is recorded (model, frames): with SUBSCRIBER_QOS a stall of
half a second dropped states (3-60 of 1500 in a demo on a saturated 2-core machine), and
their predictions and transforms with them. Compatible with DATA_QOS."""
