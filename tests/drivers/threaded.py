"""A device simulator on a pty served by its own event loop in another thread: it goes on
sending while the test's event loop is held, as a real device does on a loaded machine."""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Callable, Coroutine, Iterator
from pathlib import Path
from typing import Any, Protocol

from csfd.sim.device_hosts import PtyHost
from drivers.simlink import DeviceSim

# Bound on starting and joining the simulator's thread.
THREAD_WAIT_S = 10.0


class RunnableSim(DeviceSim, Protocol):
    def run(self) -> Coroutine[Any, Any, None]: ...


@contextlib.contextmanager
def device_in_another_thread(make: Callable[[], RunnableSim], link_path: Path) -> Iterator[None]:
    """Serve `make()` (built in the thread, on its loop) at `link_path` until the block ends."""
    ready, stop = threading.Event(), threading.Event()

    async def serve() -> None:
        sim = make()
        async with PtyHost(sim, link_path), asyncio.TaskGroup() as tg:
            task = tg.create_task(sim.run())
            ready.set()
            while not stop.is_set():  # noqa: ASYNC110 - a threading.Event, set from outside
                await asyncio.sleep(0.01)
            task.cancel()

    thread = threading.Thread(target=asyncio.run, args=(serve(),), name="device", daemon=True)
    thread.start()
    try:
        if not ready.wait(THREAD_WAIT_S):
            raise AssertionError("the simulator's thread did not start")
        yield
    finally:
        stop.set()
        thread.join(THREAD_WAIT_S)
