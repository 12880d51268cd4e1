"""A device simulator on a TCP port of 127.0.0.1, one client at a time.

`TcpHost` is an asyncio server (a second client is refused by closing it). `port_url` is
`socket://127.0.0.1:PORT`. `unplug()` drops the client and stops listening; `replug()`
listens again on the same port. A TCP line has no rate: `line_baud()` is None and
`line_settings_changed` is never called.
"""

from __future__ import annotations

import asyncio
import logging
from types import TracebackType
from typing import Self

from csfd.sim.device_hosts.one_client import OneClientHost
from drivers.simlink import DeviceSim

_LOGGER = logging.getLogger(__name__)


class _TcpConn(asyncio.Protocol):
    def __init__(self, host: TcpHost) -> None:
        self._host = host
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        self._host._client_arrived(self)

    def data_received(self, data: bytes) -> None:
        self._host._client_data(self, data)

    def connection_lost(self, exc: Exception | None) -> None:
        self._host._client_left(self)


class TcpHost(OneClientHost[_TcpConn]):
    """Hosts a DeviceSim on a TCP port of 127.0.0.1 (or `host`), one client at a time."""

    def __init__(self, sim: DeviceSim, port: int = 0, host: str = "127.0.0.1") -> None:
        super().__init__(sim)
        self._host = host
        self._port = port
        self._server: asyncio.Server | None = None
        sim.attach(self)

    @property
    def port(self) -> int:
        return self._port

    @property
    def port_url(self) -> str:
        return f"socket://{self._host}:{self._port}"

    @property
    def connected(self) -> bool:
        return self._server is not None

    def line_baud(self) -> int | None:
        return None

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    async def start(self) -> None:
        await self.replug()

    async def replug(self) -> None:
        if self._server is not None:
            return
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(
            lambda: _TcpConn(self), self._host, self._port, reuse_address=True
        )
        self._port = self._server.sockets[0].getsockname()[1]
        _LOGGER.info("tcp device at %s", self.port_url)

    async def unplug(self) -> None:
        server, self._server = self._server, None
        if server is None:
            return
        server.close()
        if self._client is not None and self._client.transport is not None:
            self._client.transport.abort()
        self._client = None
        await server.wait_closed()

    async def close(self) -> None:
        await self.unplug()

    def _client_arrived(self, conn: _TcpConn) -> None:
        if self._client is not None or self._server is None:
            self.clients_refused += 1
            assert conn.transport is not None
            conn.transport.close()
            return
        self._client = conn

    def write(self, data: bytes) -> None:
        c = self._client
        if c is None or c.transport is None or c.transport.is_closing():
            return
        c.transport.write(data)
        self.bytes_out += len(data)
