"""The hosts that serve a device simulator to the real driver client, with fault injection.

A device simulator (the Pioneer's P2OS side, the LMS200's side: drivers/*/sim.py, built from
the same codecs as the clients) is plain sans-IO logic that implements drivers.simlink's
`DeviceSim`. A host connects it to the outside world so that the real driver client, through
its real pyserial-asyncio path, talks to it:

* `PtyHost` (pty.py): a pseudo-terminal behind a stable symlink; the client's line speed is
  read back from the pty's termios;
* `TcpHost` (tcp.py): an asyncio server on 127.0.0.1, `socket://127.0.0.1:PORT`;
* `MemoryHost` (memory.py): an in-process line, `memory://NAME`, for a virtual clock that
  drives client and simulator together (the fast match);
* `FaultySim` (faults.py): a DeviceSim wrapper applying `Faults` to the bytes both ways;
* `ServedDevice`, `ServedSimDevice` (served.py): one async face over the three hosts, the
  faults and the unplug drill, for the simulated devices a daemon or a match supervises.

The simulator's own timing (a SIP every 100 ms, a scan every 26.6 ms) is the simulator's
business: it runs its own `async def run()` task beside the host, on the same clock.
"""

from csfd.sim.device_hosts.faults import Faults, FaultySim
from csfd.sim.device_hosts.memory import DeviceGone, MemoryHost
from csfd.sim.device_hosts.pty import PtyHost, termios_baud
from csfd.sim.device_hosts.served import ServedDevice, ServedSimDevice
from csfd.sim.device_hosts.tcp import TcpHost

__all__ = [
    "DeviceGone",
    "Faults",
    "FaultySim",
    "MemoryHost",
    "PtyHost",
    "ServedDevice",
    "ServedSimDevice",
    "TcpHost",
    "termios_baud",
]
