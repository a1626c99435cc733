"""A Foxglove WebSocket server of ROS 2 topics, as they are recorded: ros2msg schemas, CDR.

Wraps the foxglove-sdk server (protocol foxglove.websocket.v1) for the live bridge and for
replay: a channel per topic whose schema is the complete ros2msg definition that the
recordings carry (swimmer_model.recording.message_schemas), and messages passed through as the CDR
bytes received, never decoded. The server tells which topics a client watches, so the
bridge subscribes to a ROS topic only while someone looks at it. A slow client loses its
oldest messages (the SDK's per-client backlog); nothing here ever waits for a client.
No rclpy.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable

import foxglove
from foxglove.websocket import Capability, ChannelView, Client

from swimmer_model.recording.message_schemas import ROS2MSG, MessageDefinitions

CDR = 'cdr'
BACKLOG = 4096  # messages buffered per client before its oldest are dropped (~4 s of all)

Watch = Callable[[str, bool], None]
"""Called with (topic, True) when the first client subscribes to it, (topic, False) when
the last one leaves; on the server's thread, so it must only hand over, never block."""


class LiveServerError(RuntimeError):
    """The server cannot start (for example an unusable host): one line."""


class LiveServer:
    """One WebSocket server and its channels, by topic."""

    def __init__(
        self,
        port: int,
        host: str = '127.0.0.1',
        name: str = 'swimmer',
        on_watch: Watch | None = None,
        playback: bool = False,
        definitions: MessageDefinitions | None = None,
    ) -> None:
        self._context = foxglove.Context()
        self._definitions = definitions or MessageDefinitions()
        self._channels: dict[str, foxglove.Channel] = {}
        self._watchers: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._on_watch = on_watch
        self.sent: Counter[str] = Counter()
        self.note = ''  # what the server had to do differently from what was asked
        options = {
            'name': name,
            'host': host,
            'context': self._context,
            'server_listener': _Listener(self),
            'capabilities': [Capability.Time] if playback else [],
            'message_backlog_size': BACKLOG,
        }
        try:
            self._server = foxglove.start_server(port=port, **options)
        except RuntimeError as error:
            if port == 0 or 'in use' not in str(error):
                raise LiveServerError(f'cannot serve on {host}:{port}: {error}') from None
            self._server = foxglove.start_server(port=0, **options)
            self.note = f'port {port} is in use: serving on {self._server.port} instead'
        self.host = host

    @property
    def port(self) -> int:
        return self._server.port

    @property
    def url(self) -> str:
        """The address a Foxglove client connects to."""
        return f'ws://{self.host}:{self.port}'

    def advertise(self, topic: str, type_name: str, definition: str | None = None) -> None:
        """Offer a topic to clients, with the ros2msg definition of its type (looked up in the
        installed interfaces when not given; DefinitionNotFound if there is none)."""
        if topic in self._channels:
            return
        text = definition if definition is not None else self._definitions.get(type_name).text
        schema = foxglove.Schema(name=type_name, encoding=ROS2MSG, data=text.encode())
        self._channels[topic] = foxglove.Channel(
            topic, schema=schema, message_encoding=CDR, context=self._context
        )

    @property
    def topics(self) -> list[str]:
        return sorted(self._channels)

    def log(self, topic: str, data: bytes, log_time: int) -> None:
        """Send one CDR message to the clients subscribed to topic; log_time [ns]."""
        self._channels[topic].log(data, log_time=log_time)
        self.sent[topic] += 1

    def watched(self) -> list[str]:
        """Topics at least one client subscribes to."""
        with self._lock:
            return sorted(topic for topic, count in self._watchers.items() if count > 0)

    def broadcast_time(self, time_ns: int) -> None:
        """Tell clients the data's current time (replay: the recording's time)."""
        self._server.broadcast_time(time_ns)

    def stop(self) -> None:
        self._server.stop()

    def _watch(self, topic: str, delta: int) -> None:
        with self._lock:
            before = self._watchers[topic]
            self._watchers[topic] = max(0, before + delta)
            changed = (before == 0) != (self._watchers[topic] == 0)
        if changed and self._on_watch is not None:
            self._on_watch(topic, self._watchers[topic] > 0)


class _Listener:
    """The server's events (foxglove.websocket.ServerListener), as per-topic watcher counts."""

    def __init__(self, server: LiveServer) -> None:
        self._server = server

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._server._watch(channel.topic, +1)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self._server._watch(channel.topic, -1)
