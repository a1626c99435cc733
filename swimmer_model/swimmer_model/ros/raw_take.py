"""Taking what DDS already holds for a raw subscription, in one callback.

One executor wake-up per message costs more than the message; taking the queue in one go is
what lets a Python node (the recorder, the live bridge) keep up with thousands of messages a
second.
"""

from collections.abc import Iterator

from rclpy.subscription import Subscription


def take_waiting(subscription: Subscription, limit: int) -> Iterator[tuple[bytes, dict]]:
    """Up to limit (CDR bytes, message info) pairs waiting on a raw subscription."""
    handle, msg_type = subscription.handle, subscription.msg_type
    with handle:
        for _ in range(limit):
            taken = handle.take_message(msg_type, True)
            if taken is None:
                return
            yield taken
