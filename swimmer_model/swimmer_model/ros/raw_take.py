"""Taking what DDS already holds for a subscription, in one go.

One executor wake-up per message costs more than the message; taking the queue in one go is
what lets a Python node (the recorder, the live bridge) keep up with thousands of messages a
second; a node that fell behind takes the rest this way before it exits.
"""

from collections.abc import Callable, Iterator, Sequence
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


def drain(
    inputs: Sequence[tuple[Subscription, Callable[[Any], None]]],
    limit: int = 1000,
    rounds: int = 10,
) -> int:
    """Hand what DDS holds for each subscription to its callback, round after round until a
    round takes nothing (at most `rounds` of up to `limit` messages each): what a node behind
    on a loaded machine still has to handle when it stops. The count taken."""
    total = 0
    for _ in range(rounds):
        taken = 0
        for subscription, callback in inputs:
            for msg, _ in take_waiting(subscription, limit):
                callback(msg)
                taken += 1
        total += taken
        if not taken:
            break
    return total
