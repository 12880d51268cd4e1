"""A device simulator on an in-process line, `memory://NAME`.

drivers.transport opens the name: bytes go each way on the next event-loop turn, the client's
line speed reaches the simulator at once, and no kernel or thread is involved, so a virtual
clock drives client and simulator together (a fast simulated match). `unplug()` drops the
client and the name, as a pty's.
"""

from __future__ import annotations

import asyncio
import itertools
import os
from typing import Any

from csfd.sim.device_hosts.one_client import OneClientHost
from drivers.simlink import DeviceSim
from drivers.transport import LineTransport, register_memory_device, unregister_memory_device

_MEMORY_NAMES = itertools.count(1)


class _MemoryLine(LineTransport):
    """The client's end of a MemoryHost line."""

    def __init__(self, host: MemoryHost, protocol: asyncio.Protocol) -> None:
        super().__init__()
        self._host = host
        self.protocol = protocol
        self._closing = False
        self._loop = asyncio.get_running_loop()

    def write(self, data: bytes | bytearray | memoryview) -> None:
        if self._closing or not data:
            return
        self._loop.call_soon(self._host._client_data, self, bytes(data))

    def set_baudrate(self, baudrate: int) -> None:
        self._host._client_baud(self, baudrate)

    def is_closing(self) -> bool:
        return self._closing

    def close(self) -> None:
        self._lose(None)

    def abort(self) -> None:
        self._lose(None)

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        return default

    def _lose(self, exc: Exception | None) -> None:
        if self._closing:
            return
        self._closing = True
        self._host._client_left(self)
        self._loop.call_soon(self.protocol.connection_lost, exc)


class MemoryHost(OneClientHost[_MemoryLine]):
    """Hosts a DeviceSim on an in-process line `memory://NAME` (see the module doc)."""

    def __init__(self, sim: DeviceSim, name: str | None = None) -> None:
        super().__init__(sim)
        self.name = name if name is not None else f"sim-{os.getpid()}-{next(_MEMORY_NAMES)}"
        self._baud: int | None = None
        self._plugged = False
        sim.attach(self)

    @property
    def port_url(self) -> str:
        return f"memory://{self.name}"

    @property
    def connected(self) -> bool:
        return self._plugged

    def line_baud(self) -> int | None:
        return self._baud

    def start(self) -> None:
        self.replug()

    def replug(self) -> None:
        if not self._plugged:
            register_memory_device(self.name, self._connect)
            self._plugged = True

    def unplug(self) -> None:
        if not self._plugged:
            return
        unregister_memory_device(self.name)
        self._plugged = False
        if self._client is not None:
            self._client._lose(DeviceGone(f"{self.port_url} unplugged"))
        self._client = None

    def close(self) -> None:
        self.unplug()

    def _connect(self, protocol: asyncio.Protocol) -> LineTransport:
        line = _MemoryLine(self, protocol)
        if self._client is not None:
            # One client at a time, as a serial port opened exclusively.
            self.clients_refused += 1
            line._lose(DeviceGone(f"{self.port_url} is busy"))
            return line
        self._client = line
        return line

    def _client_baud(self, line: _MemoryLine, baud: int) -> None:
        if line is self._client and baud != self._baud:
            self._baud = baud
            self._sim.line_settings_changed(baud)

    def write(self, data: bytes) -> None:
        c = self._client
        if c is None or c.is_closing() or not data:
            return
        self.bytes_out += len(data)
        c._loop.call_soon(c.protocol.data_received, bytes(data))


class DeviceGone(ConnectionError):
    """Why an in-memory line was lost (the client sees it as DeviceUnavailable)."""
