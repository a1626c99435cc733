"""A Foxglove WebSocket client for the tests and benchmarks, written from the protocol spec
(foxglove/ws-protocol, spec v1), not from the bridge's code, on the `websockets` library.

Text frames are JSON: the server sends serverInfo, advertise {channels: [{id, topic,
encoding, schemaName, schema, schemaEncoding}]} and unadvertise; the client sends subscribe
{subscriptions: [{id, channelId}]} and unsubscribe. Binary frames from the server: opcode
0x01 MessageData = uint32 subscription id, uint64 timestamp [ns], payload (little-endian).
The foxglove-sdk server names the subprotocol foxglove.sdk.v1 (the same messages as
foxglove.websocket.v1); the client offers both names. foxglove-sdk 0.30.3 can refuse a
subscription to a channel it advertised a moment before (status "Unknown channel ID: N", a
race inside the SDK when a channel is created while a client is connected): the client
subscribes again, as a client that reads status messages does.
"""

from __future__ import annotations

import asyncio
import json
import re
import struct
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass

import websockets

SUBPROTOCOLS = ('foxglove.websocket.v1', 'foxglove.sdk.v1')
MESSAGE_DATA = 0x01
MESSAGE_HEADER = struct.Struct('<BIQ')  # opcode, subscription id, timestamp [ns]
UNKNOWN_CHANNEL = re.compile(r'Unknown channel ID: (\d+)')
RETRY_DELAY = 0.1  # [s] before subscribing again to a channel the server did not know yet


@dataclass(frozen=True)
class Received:
    """One message as the client got it: the server's timestamp, its receipt, the bytes."""

    timestamp: int  # [ns]
    receipt: float  # time.monotonic() [s]
    payload: bytes


class WatchingClient:
    """Connects, subscribes to every advertised channel whose topic `wanted` accepts (as they
    are advertised), and keeps what arrives, on a thread of its own."""

    def __init__(self, url: str, wanted: Callable[[str], bool]) -> None:
        self.url = url
        self.wanted = wanted
        self.server_info: dict = {}
        self.subprotocol: str | None = None
        self.channels: dict[int, dict] = {}  # by channel id
        self.subscribed: dict[int, dict] = {}  # by subscription id: the channel
        self.received: dict[str, list[Received]] = defaultdict(list)
        self.error: BaseException | None = None
        self.closed_by_server = False
        self.retries = 0  # subscriptions sent again after an "Unknown channel ID" status
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> WatchingClient:
        self._thread.start()
        return self

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        self._thread.join(timeout)
        if self.error is not None:
            raise self.error

    def topics(self) -> set[str]:
        return {channel['topic'] for channel in self.channels.values()}

    def _run(self) -> None:
        try:
            asyncio.run(self._session())
        except BaseException as error:  # noqa: BLE001 handed to stop()
            self.error = error

    async def _session(self) -> None:
        async with websockets.connect(
            self.url, subprotocols=list(SUBPROTOCOLS), max_size=None
        ) as ws:
            self.subprotocol = ws.subprotocol
            while not self._stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.1)
                except TimeoutError:
                    continue
                except websockets.ConnectionClosedOK:
                    self.closed_by_server = True
                    return
                if isinstance(frame, bytes):
                    self._data(frame)
                else:
                    await self._control(ws, json.loads(frame))

    async def _control(self, ws, message: dict) -> None:
        op = message.get('op')
        if op == 'serverInfo':
            self.server_info = message
        elif op == 'advertise':
            for channel in message['channels']:
                self.channels[channel['id']] = channel
            await self._subscribe(ws, [c for c in message['channels'] if self.wanted(c['topic'])])
        elif op == 'status' and (unknown := UNKNOWN_CHANNEL.search(message['message'])):
            channel = self.channels.get(int(unknown.group(1)))
            if channel is not None:
                self.retries += 1
                await asyncio.sleep(RETRY_DELAY)
                await self._subscribe(ws, [channel])
        elif op == 'unadvertise':
            for channel_id in message['channelIds']:
                self.channels.pop(channel_id, None)

    async def _subscribe(self, ws, channels: list[dict]) -> None:
        subscriptions = []
        for channel in channels:
            subscription = len(self.subscribed) + 1
            self.subscribed[subscription] = channel
            subscriptions.append({'id': subscription, 'channelId': channel['id']})
        if subscriptions:
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))

    def _data(self, frame: bytes) -> None:
        if frame[0] != MESSAGE_DATA:
            return  # time and other binary messages
        _, subscription, timestamp = MESSAGE_HEADER.unpack_from(frame)
        channel = self.subscribed[subscription]
        self.received[channel['topic']].append(
            Received(timestamp, time.monotonic(), frame[MESSAGE_HEADER.size :])
        )
