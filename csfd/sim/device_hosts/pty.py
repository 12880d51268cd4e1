"""A device simulator on a pseudo-terminal behind a stable symlink.

`PtyHost` opens a pty (os.openpty, raw mode). The client opens `host.port_url`, a stable
symlink to the slave side (`/dev/pts/N`), exactly as it would open `/dev/serial/by-id/...`
on a robot. `unplug()` closes the pty and removes the symlink: the client's reads fail at
once ("device disconnected"), as when the USB cable is pulled; `replug()` makes a new pty and
points the symlink at it, as udev would.

Line speed on a pty: a pty carries bytes at any rate, but the client's `tcsetattr` lands in
the pty's termios, which `termios.tcgetattr` on the master reads back (standard rates as
B-constants; a non-standard rate shows as BOTHER, reported here as None). Before every chunk
it hands to `feed`, the PtyHost compares the line speed with the last one and calls
`line_settings_changed(baud)` first if it changed. A new pty starts at the kernel's default
(B38400 on Linux) without a notification: `link.line_baud()` always gives the current rate.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import logging
import os
import tempfile
import termios
import tty
from pathlib import Path
from types import TracebackType
from typing import Self

from drivers.simlink import DeviceSim

_LOGGER = logging.getLogger(__name__)

# Bytes the simulator writes while the pty's buffer is full (no client reading) are dropped,
# as a real UART drops them with nobody listening. os.read chunk size on the master side:
READ_CHUNK = 4096


def _speed_table() -> dict[int, int]:
    table: dict[int, int] = {}
    for name in dir(termios):
        if name.startswith("B") and name[1:].isdigit():
            table[getattr(termios, name)] = int(name[1:])
    return table


_SPEEDS = _speed_table()


def termios_baud(fd: int) -> int | None:
    """The output speed set on a tty, in baud (None for a non-standard rate or an error)."""
    try:
        attrs = termios.tcgetattr(fd)
    except termios.error:
        return None
    return _SPEEDS.get(attrs[5])


# ---------------------------------------------------------------------------------------------
# Pseudo-terminal


class PtyHost:
    """Hosts a DeviceSim on a pseudo-terminal behind a stable symlink (see the module doc)."""

    def __init__(self, sim: DeviceSim, link_path: Path | None = None) -> None:
        self._sim = sim
        self._tmpdir: tempfile.TemporaryDirectory[str] | None = None
        if link_path is None:
            self._tmpdir = tempfile.TemporaryDirectory(prefix="csfd-pty-")
            link_path = Path(self._tmpdir.name) / "tty"
        self.link_path = link_path
        self._master: int | None = None
        self._slave: int | None = None
        self._baud: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.bytes_in = 0
        self.bytes_out = 0
        self.bytes_dropped_out = 0
        self.plug_count = 0
        sim.attach(self)

    @property
    def port_url(self) -> str:
        """What the client opens: the stable symlink to the current pty slave."""
        return str(self.link_path)

    @property
    def slave_path(self) -> str | None:
        return os.ttyname(self._slave) if self._slave is not None else None

    @property
    def connected(self) -> bool:
        return self._master is not None

    def line_baud(self) -> int | None:
        return self._baud

    async def __aenter__(self) -> Self:
        self.start()
        return self

    async def __aexit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def start(self) -> None:
        """Create the pty and the symlink (the device appears)."""
        self._loop = asyncio.get_running_loop()
        self.replug()

    def replug(self) -> None:
        if self._master is not None:
            return
        if self._loop is None:
            raise RuntimeError("PtyHost.start() first")
        master, slave = os.openpty()
        # Raw at once: otherwise the line discipline echoes our own output back to us.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._baud = termios_baud(master)
        tmp = self.link_path.with_name(self.link_path.name + ".new")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(slave))
        tmp.replace(self.link_path)  # atomic, as udev renames
        self._loop.add_reader(master, self._on_readable)
        self.plug_count += 1
        _LOGGER.info("pty device at %s -> %s", self.link_path, os.ttyname(slave))

    def unplug(self) -> None:
        """The device vanishes: symlink removed, pty closed; the client's reads fail."""
        if self._master is None:
            return
        with contextlib.suppress(FileNotFoundError):
            self.link_path.unlink()
        assert self._loop is not None
        self._loop.remove_reader(self._master)
        os.close(self._master)
        if self._slave is not None:
            os.close(self._slave)
        self._master = self._slave = None
        _LOGGER.info("pty device at %s unplugged", self.link_path)

    def close(self) -> None:
        self.unplug()
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None

    def _on_readable(self) -> None:
        master = self._master
        if master is None:
            return
        try:
            data = os.read(master, READ_CHUNK)
        except BlockingIOError:
            return
        except OSError as e:
            # EIO: no process has the slave open (we keep it open, so this is unexpected).
            _LOGGER.debug("pty read failed: %s", e)
            return
        if not data:
            return
        baud = termios_baud(master)
        if baud != self._baud:
            self._baud = baud
            self._sim.line_settings_changed(baud)
        self.bytes_in += len(data)
        self._sim.feed(data)

    def write(self, data: bytes) -> None:
        master = self._master
        if master is None or not data:
            return
        try:
            n = os.write(master, data)
        except BlockingIOError:
            n = 0
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            n = 0
        self.bytes_out += n
        self.bytes_dropped_out += len(data) - n
