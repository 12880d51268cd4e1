"""A Foxglove WebSocket client for the tests, on the `websockets` package: the protocol's
JSON control messages and binary message-data frames (the sdk's subprotocol)."""

from __future__ import annotations

import asyncio
import json
import struct
from collections import Counter
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Any, Final

import websockets
from websockets.asyncio.client import ClientConnection
from websockets.typing import Subprotocol

from csfd.view.server import SCENE_TOPIC
from tests.view.protowire import Fields, entities

# The subprotocol foxglove-sdk 0.30's server speaks (it answers `foxglove.websocket.v1` with
# HTTP 400).
SUBPROTOCOL: Final = Subprotocol("foxglove.sdk.v1")
STATUS_ERROR: Final = 2  # a status message's level: 0 info, 1 warning, 2 error
MESSAGE_DATA: Final = 0x01  # binary opcode: subscription id u32, log time u64 (ns), payload
# Every wait on the view in these tests is bounded by this (a loaded 2-core machine).
WAIT_S: Final = 60.0


@dataclass(slots=True)
class FoxgloveClient:
    ws: ClientConnection
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised
    server_info: dict[str, Any] = field(default_factory=dict)
    _subscriptions: dict[int, str] = field(default_factory=dict)  # subscription id -> topic
    # What came, for a failing test's message: control ops in order, data messages by topic.
    control_seen: list[str] = field(default_factory=list)
    data_seen: Counter[str] = field(default_factory=Counter)

    async def _control(self, message: dict[str, Any]) -> None:
        op = message.get("op")
        topics = [ch.get("topic") for ch in message.get("channels", [])]
        self.control_seen.append(
            f"{op} {topics}" if topics else f"{op} {message.get('channelIds', '')}"
        )
        if op == "serverInfo":
            self.server_info = message
        elif op == "advertise":
            for ch in message["channels"]:
                self.channels[ch["topic"]] = ch
        elif op == "status" and message.get("level") == STATUS_ERROR:
            # E.g. "Unknown channel ID": a subscription the server refused; fail now.
            raise AssertionError(f"the view answered: {message.get('message')!r}")

    async def first_advertised(self, bound_s: float = WAIT_S) -> frozenset[str]:
        """The topics of the server's first advertisement (the channels there are when a
        client connects)."""
        async with asyncio.timeout(bound_s):
            while True:
                raw = await self.ws.recv()
                if isinstance(raw, str):
                    message = json.loads(raw)
                    await self._control(message)
                    if message.get("op") == "advertise":
                        return frozenset(ch["topic"] for ch in message["channels"])

    def describe(self) -> str:
        """What this client was told and received (for a test's failure message)."""
        subscribed = sorted(self._subscriptions.values())
        return (f"control messages {self.control_seen[-20:]}; subscribed {subscribed}; "
                f"data messages by topic {dict(self.data_seen)}")  # fmt: skip

    async def wait_for_topic(self, topic: str, bound_s: float = WAIT_S) -> dict[str, Any]:
        """The channel advertised for `topic` (reading control messages until it is)."""
        try:
            async with asyncio.timeout(bound_s):
                while topic not in self.channels:
                    raw = await self.ws.recv()
                    if isinstance(raw, str):
                        await self._control(json.loads(raw))
        except TimeoutError:
            raise AssertionError(
                f"{topic} not advertised in {bound_s:.0f} s: {self.describe()}"
            ) from None
        return self.channels[topic]

    async def subscribe(self, topic: str, bound_s: float = WAIT_S) -> None:
        ch = await self.wait_for_topic(topic, bound_s)
        sub_id = len(self._subscriptions) + 1
        self._subscriptions[sub_id] = topic
        request = {"op": "subscribe", "subscriptions": [{"id": sub_id, "channelId": ch["id"]}]}
        await self.ws.send(json.dumps(request))

    async def messages(self) -> AsyncIterator[tuple[str, int, bytes]]:
        """(topic, log time ns, payload) of every message of the subscriptions."""
        while True:
            raw = await self.ws.recv()
            if isinstance(raw, str):
                await self._control(json.loads(raw))
                continue
            if raw[0] != MESSAGE_DATA:
                continue
            sub_id, log_time_ns = struct.unpack_from("<IQ", raw, 1)
            topic = self._subscriptions[sub_id]
            self.data_seen[topic] += 1
            yield topic, log_time_ns, raw[13:]


# Between tries to reach a server that is not up yet.
RETRY_S: Final = 0.2


async def _connect(url: str) -> ClientConnection:
    while True:
        try:
            return await websockets.connect(url, subprotocols=[SUBPROTOCOL])
        except OSError:  # not listening yet
            await asyncio.sleep(RETRY_S)


@asynccontextmanager
async def connected(
    port: int, host: str = "127.0.0.1", bound_s: float = WAIT_S
) -> AsyncIterator[FoxgloveClient]:
    """A client of the server on (host, port), waiting up to `bound_s` for it to listen."""
    async with asyncio.timeout(bound_s):
        ws = await _connect(f"ws://{host}:{port}")
    try:
        yield FoxgloveClient(ws)
    finally:
        await ws.close()


@dataclass(slots=True)
class Gathered:
    """What a client gathered: the scene's entities by id, and each JSON topic's last record
    with its log time."""

    entities: dict[str, Fields] = field(default_factory=dict)
    records: dict[str, Any] = field(default_factory=dict)
    log_times_ns: dict[str, int] = field(default_factory=dict)

    def has(self, ids: set[str], topics: frozenset[str] = frozenset()) -> bool:
        """Whether every entity of `ids` and a record of every topic of `topics` came."""
        return ids <= set(self.entities) and topics <= set(self.records)


async def gather(
    client: FoxgloveClient, until: Callable[[Gathered], bool], bound_s: float = WAIT_S
) -> Gathered:
    """Read the subscriptions (the scene's SceneUpdates, the other topics as JSON) until
    `until` holds of what was gathered."""
    got = Gathered()
    try:
        async with asyncio.timeout(bound_s):
            async for topic, log_time_ns, payload in client.messages():
                if topic == SCENE_TOPIC:
                    got.entities.update(entities(payload))
                else:
                    got.records[topic] = json.loads(payload)
                    got.log_times_ns[topic] = log_time_ns
                if until(got):
                    return got
    except TimeoutError:
        raise AssertionError(
            f"not gathered in {bound_s:.0f} s: entities {sorted(got.entities)}, records of "
            f"{sorted(got.records)}; {client.describe()}"
        ) from None
    raise AssertionError("unreachable: the messages never end")
