"""QoS profiles shared by every node of the stack.

Data topics keep a short history for late joiners (transient local): the recorder starts
before the nodes, but DDS discovery of a new publisher takes tens of milliseconds, and a
volatile publisher would drop what it published before the recorder matched. With this
history a recorder that subscribes transient-local loses nothing; ordinary subscribers stay
volatile and get only live data.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_HISTORY = 500  # messages: 5 s of mocap at 100 Hz, longer than any discovery delay

DATA_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=DATA_HISTORY,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Publishers of /swimmer/* data topics."""

SUBSCRIBER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Live subscribers (model, driver): compatible with DATA_QOS, no history replayed."""

HISTORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=DATA_HISTORY,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Subscribers that need every message since the publisher started (the model node): on
matching they receive DATA_QOS's history, so a late match loses nothing."""
