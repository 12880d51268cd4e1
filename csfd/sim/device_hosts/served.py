"""One async face for a served device simulator: its host, its faults, its unplug drill."""

from __future__ import annotations

from pathlib import Path

from csfd.sim.device_hosts.faults import Faults, FaultySim
from csfd.sim.device_hosts.memory import MemoryHost
from csfd.sim.device_hosts.pty import PtyHost
from csfd.sim.device_hosts.tcp import TcpHost
from drivers.clock import SYSTEM_CLOCK, Clock, sleep
from drivers.simlink import DeviceSim


class ServedDevice:
    """What every simulated device shares: its simulator served on a pty (on TCP when
    `tcp_port` is given, in memory when `memory` is set), optionally behind FaultySim, with
    an unplug/replug drill timed on `clock`.

    PtyHost and MemoryHost work synchronously and TcpHost needs the loop for its server; this
    class gives them one async face, so that composing code needs no `isinstance` of its own.
    """

    def __init__(
        self,
        sim: DeviceSim,
        *,
        faults: Faults | None = None,
        tcp_port: int | None = None,
        link_path: Path | None = None,
        memory: bool = False,
        clock: Clock = SYSTEM_CLOCK,
    ) -> None:
        self.clock = clock
        self.faulty = FaultySim(sim, faults, clock) if faults is not None else None
        device: DeviceSim = self.faulty if self.faulty is not None else sim
        self.host: PtyHost | TcpHost | MemoryHost
        if memory:
            self.host = MemoryHost(device)
        elif tcp_port is not None:
            self.host = TcpHost(device, tcp_port)
        else:
            self.host = PtyHost(device, link_path)
        self.vanished = 0
        self._started = False

    @property
    def port_url(self) -> str:
        return self.host.port_url

    @property
    def connected(self) -> bool:
        return self.host.connected

    async def start(self) -> None:
        """Make the device appear (the pty and its symlink, the TCP listener, the memory
        name). Idempotent. OSError if the TCP port cannot be bound."""
        if self._started:
            return
        if isinstance(self.host, TcpHost):
            await self.host.start()
        else:
            self.host.start()
        self._started = True

    async def close(self) -> None:
        if self.faulty is not None:
            await self.faulty.close()
        if isinstance(self.host, TcpHost):
            await self.host.close()
        else:
            self.host.close()

    async def unplug(self) -> None:
        if isinstance(self.host, TcpHost):
            await self.host.unplug()
        else:
            self.host.unplug()
        self.vanished += 1

    async def replug(self) -> None:
        if isinstance(self.host, TcpHost):
            await self.host.replug()
        else:
            self.host.replug()

    async def vanish_every(self, every_s: float, for_s: float) -> None:
        """The device disappears every `every_s` seconds of presence for `for_s` seconds
        (the USB cable pulled and plugged back in), until cancelled."""
        while True:
            await sleep(self.clock, every_s)
            await self.unplug()
            await sleep(self.clock, for_s)
            await self.replug()


class ServedSimDevice:
    """Base of a simulated device a daemon supervises: it serves its simulator through
    `self.served` (a ServedDevice, set by the subclass) and forwards what supervisors use."""

    served: ServedDevice

    @property
    def host(self) -> PtyHost | TcpHost | MemoryHost:
        return self.served.host

    @property
    def faulty(self) -> FaultySim | None:
        return self.served.faulty

    @property
    def port_url(self) -> str:
        """Known at once: a stable symlink, or socket://127.0.0.1:PORT once started (TCP)."""
        return self.served.port_url

    @property
    def vanished(self) -> int:
        return self.served.vanished

    async def start(self) -> None:
        """Make the device appear (the pty and its symlink, or the TCP listener). Idempotent;
        `run()` calls it. OSError if the TCP port cannot be bound."""
        await self.served.start()
