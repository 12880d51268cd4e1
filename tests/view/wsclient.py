"""A Foxglove WebSocket client for the tests, on the `websockets` package: the protocol's
JSON control messages and binary message-data frames (the sdk's subprotocol)."""

from __future__ import annotations

import asyncio
import json
import struct
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Any, Final

import websockets
from websockets.asyncio.client import ClientConnection
from websockets.typing import Subprotocol

# The subprotocol foxglove-sdk 0.30's server speaks (it answers `foxglove.websocket.v1` with
# HTTP 400).
SUBPROTOCOL: Final = Subprotocol("foxglove.sdk.v1")
MESSAGE_DATA: Final = 0x01  # binary opcode: subscription id u32, log time u64 (ns), payload
# Every wait on the view in these tests is bounded by this (a loaded 2-core machine).
WAIT_S: Final = 60.0


@dataclass(slots=True)
class FoxgloveClient:
    ws: ClientConnection
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised
    server_info: dict[str, Any] = field(default_factory=dict)
    _subscriptions: dict[int, str] = field(default_factory=dict)  # subscription id -> topic

    async def _control(self, message: dict[str, Any]) -> None:
        if message.get("op") == "serverInfo":
            self.server_info = message
        elif message.get("op") == "advertise":
            for ch in message["channels"]:
                self.channels[ch["topic"]] = ch

    async def wait_for_topic(self, topic: str, bound_s: float = WAIT_S) -> dict[str, Any]:
        """The channel advertised for `topic` (reading control messages until it is)."""
        async with asyncio.timeout(bound_s):
            while topic not in self.channels:
                raw = await self.ws.recv()
                if isinstance(raw, str):
                    await self._control(json.loads(raw))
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
            yield self._subscriptions[sub_id], log_time_ns, raw[13:]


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
