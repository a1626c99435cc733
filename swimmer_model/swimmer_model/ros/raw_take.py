"""Taking what DDS already holds for a subscription, in one go.

One executor wake-up per message costs more than the message; taking the queue in one go is
what lets a Python node (the recorder, the live bridge) keep up with thousands of messages a
second; a node that fell behind takes the rest this way before it exits.
"""

from collections.abc import Iterator
from typing import Any

from rclpy.subscription import Subscription


def take_waiting(subscription: Subscription, limit: int) -> Iterator[tuple[Any, dict]]:
    """Up to limit (message, message info) pairs waiting on a subscription: CDR bytes for a
    raw one, messages otherwise."""
    handle, msg_type = subscription.handle, subscription.msg_type
    with handle:
        for _ in range(limit):
            taken = handle.take_message(msg_type, subscription.raw)
            if taken is None:
                return
            yield taken
