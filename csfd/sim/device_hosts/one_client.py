"""What the memory and TCP hosts share: one client at a time (as a serial port opened
exclusively; a second is refused and counted), the bytes counted each way, and the current
client's bytes fed to the simulator. Each host keeps its own line and how it refuses."""

from __future__ import annotations

from typing import Generic, TypeVar

from drivers.simlink import DeviceSim

ClientT = TypeVar("ClientT")


class OneClientHost(Generic[ClientT]):
    def __init__(self, sim: DeviceSim) -> None:
        self._sim = sim
        self._client: ClientT | None = None
        self.bytes_in = 0
        self.bytes_out = 0
        self.clients_refused = 0

    def _client_data(self, client: ClientT, data: bytes) -> None:
        if client is self._client:
            self.bytes_in += len(data)
            self._sim.feed(data)

    def _client_left(self, client: ClientT) -> None:
        if client is self._client:
            self._client = None
