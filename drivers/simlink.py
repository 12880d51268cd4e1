"""What a device simulator and the host that serves it give each other: two small Protocols.

A device simulator (the Pioneer's P2OS side, drivers/p2os/sim.py; the LMS200's side,
drivers/lms200/sim.py) is plain sans-IO logic: it is given bytes and it writes bytes. A host
(csfd.sim.device_hosts: a pseudo-terminal, a TCP port, an in-memory line, and the
fault-injecting wrapper) connects it to the real driver client.

Line speed: `link.line_baud()` always gives the rate the client set on the line (None if the
line has none, as TCP, or a non-standard rate), and the host calls
`line_settings_changed(baud)` before the first chunk sent at a new rate. So a simulator that
must be talked to at a given rate (the LMS200 after a baud-change telegram) knows the rate
every chunk was "sent" at, and can drop bytes sent at the wrong rate; when it writes,
`link.line_baud()` tells it whether to garble or drop its own output.
"""

from __future__ import annotations

from typing import Protocol


class SimLink(Protocol):
    """The simulator's side of the link (implemented by the hosts and the fault wrapper)."""

    def write(self, data: bytes) -> None: ...

    def line_baud(self) -> int | None: ...

    @property
    def connected(self) -> bool: ...


class DeviceSim(Protocol):
    """A device simulator as the hosts see it."""

    def attach(self, link: SimLink) -> None: ...

    def feed(self, data: bytes) -> None: ...

    def line_settings_changed(self, baud: int | None) -> None: ...
