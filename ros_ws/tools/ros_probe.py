"""The probe node that tests and benchmarks put on the ROS graph beside the nodes they check.

A RosProbe has its own rclpy Context (so it never shares the global one with code under
test), one node and a single-threaded executor spinning on a daemon thread, so callbacks
run while the caller waits, sleeps or publishes. It collects a topic's messages into a list,
calls a service with a timeout, and waits for a condition with a timeout; close() (or the
ros_probe fixture in swimmer_pytest, or a with block) stops the thread and shuts the context
down. ros_ws/swimmer test and ros_ws/swimmer exec put this folder on PYTHONPATH.
wait_until needs no ROS: rclpy is imported only when a probe is made, so tests of the pure
modules can wait with it too.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

TIMEOUT = 30.0  # [s] default wait: discovery and delivery on a loaded 2-core machine
POLL = 0.01  # [s] between two looks at a condition
STOP_TIMEOUT = 5.0  # [s] for the executor thread to end at close()

T = TypeVar('T')


def wait_until(
    condition: Callable[[], T], what: str, timeout: float = TIMEOUT, poll: float = POLL
) -> T:
    """Poll `condition` until it returns something truthy and return that; after `timeout`
    seconds raise TimeoutError naming `what` was awaited."""
    deadline = time.monotonic() + timeout
    while not (result := condition()):
        if time.monotonic() > deadline:
            raise TimeoutError(f'timed out after {timeout:g} s waiting for {what}')
        time.sleep(poll)
    return result


class RosProbe:
    """A node in its own context, spun on its own thread, for looking at a running graph."""

    def __init__(self, name: str | None = None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name or f'probe_{os.getpid()}', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[tuple[type, str], Any] = {}
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def collect(
        self, msg_type: type, topic: str, qos: QoSProfile | int = 10, *, stamped: bool = False
    ) -> list:
        """The list that every message arriving on `topic` is appended to, from now on.

        With stamped, each entry is (receipt time [ns, the node's clock, i.e. system time
        unless use_sim_time], message)."""
        received: list = []
        if stamped:
            clock = self.node.get_clock()
            self.node.create_subscription(
                msg_type, topic, lambda msg: received.append((clock.now().nanoseconds, msg)), qos
            )
        else:
            self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def matched_publishers(self, topic: str) -> int:
        """Publishers matched to this probe's subscriptions on `topic` (QoS compatible, not
        merely on the graph)."""
        return sum(
            s.get_publisher_count() for s in self.node.subscriptions if s.topic_name == topic
        )

    def call(self, srv_type: type, service: str, request: Any, timeout: float = TIMEOUT) -> Any:
        """Call `service` (waiting up to `timeout` for it to appear) and return the response;
        TimeoutError if it never appears or never answers."""
        key = (srv_type, service)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, service)
        client = self._clients[key]
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'service {service} did not appear within {timeout:g} s')
        future = client.call_async(request)
        wait_until(future.done, f'the response of {service}', timeout)
        return future.result()

    @staticmethod
    def wait_until(
        condition: Callable[[], T], what: str, timeout: float = TIMEOUT, poll: float = POLL
    ) -> T:
        """The module's wait_until: callbacks keep running on the probe's thread meanwhile."""
        return wait_until(condition, what, timeout, poll)

    def close(self) -> None:
        """Stop spinning, destroy the node and shut the context down (idempotent)."""
        if not self.context.ok():
            return
        self.executor.shutdown()
        self._thread.join(STOP_TIMEOUT)
        self.node.destroy_node()
        self.context.shutdown()

    def __enter__(self) -> RosProbe:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
