"""sd_notify over the notify socket, without libsystemd.

One datagram per notification to the AF_UNIX socket named by $NOTIFY_SOCKET (a leading "@"
names the abstract namespace). Outside systemd (no NOTIFY_SOCKET) every call is a no-op.
A notification never raises into the daemon: a failed send is logged once and counted.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Mapping

_LOGGER = logging.getLogger(__name__)


class Notifier:
    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        address = env.get("NOTIFY_SOCKET", "")
        self._address = "\0" + address[1:] if address.startswith("@") else address
        self._socket: socket.socket | None = None
        self.failures = 0
        # WATCHDOG_USEC is systemd's timeout; WATCHDOG_PID, when set, must be us.
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        mine = not pid or pid == str(os.getpid())
        self.watchdog_timeout_s = int(usec) / 1e6 if usec.isdigit() and mine else None

    @property
    def enabled(self) -> bool:
        return bool(self._address)

    def send(self, *assignments: str) -> bool:
        if not self._address:
            return False
        try:
            if self._socket is None:
                self._socket = socket.socket(
                    socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC | socket.SOCK_NONBLOCK
                )
            self._socket.sendto("\n".join(assignments).encode(), self._address)
        except OSError as e:
            self.failures += 1
            if self.failures == 1:
                _LOGGER.warning("sd_notify to %r failed: %s", self._address, e)
            return False
        return True

    def ready(self, status: str = "") -> bool:
        return self.send("READY=1", *([f"STATUS={status}"] if status else []))

    def watchdog(self) -> bool:
        return self.send("WATCHDOG=1")

    def extend_timeout(self, seconds: float, status: str = "") -> bool:
        """Ask systemd (236 or later) for `seconds` more from now before the next message:
        the start timeout while a long start-up step runs."""
        usec = f"EXTEND_TIMEOUT_USEC={round(seconds * 1e6)}"
        return self.send(usec, *([f"STATUS={status}"] if status else []))

    def stopping(self) -> bool:
        return self.send("STOPPING=1")

    def status(self, text: str) -> bool:
        return self.send(f"STATUS={text}")

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
