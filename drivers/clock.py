"""The one clock the drivers and the device simulators wait on.

Every stamp and every deadline in drivers/ comes from a `Clock`: a driver client, a device
simulator, a host and the fault injector are given the same clock object as the daemon's
control loop, so that the same code runs on real time and, in a fast simulated match, on a
virtual clock that jumps from deadline to deadline. drivers/ imports nothing of csfd, so the
clock is a structural Protocol here; csfd.clock's MonotonicClock and VirtualClock satisfy it.

    await clock.sleep_until(clock.now_s() + 0.1)
    async with clock.timeout_at(clock.now_s() + 0.5):   # TimeoutError when it passes
        data = await stream.read()
    # or, relative:  async with timeout(clock, 0.5): ...

`SystemClock` is the default when no clock is given: time.monotonic (the standard event
loop's own time), with asyncio's timers for sleeps and timeouts (no extra task per wait).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator
from contextlib import AbstractAsyncContextManager
from typing import Protocol


class Clock(Protocol):
    def now_s(self) -> float:
        """Monotonic seconds since an arbitrary origin."""
        ...

    async def sleep_until(self, deadline_s: float) -> None:
        """Return once now_s() >= deadline_s (immediately if it already is)."""
        ...

    def timeout_at(self, deadline_s: float) -> AbstractAsyncContextManager[object]:
        """A context that cancels its body and raises TimeoutError once now_s() >= deadline_s."""
        ...

    def alarm(self, deadline_s: float) -> asyncio.Future[None]:
        """A future resolved once now_s() >= deadline_s (cancel it to give it up): for a
        wait that something else may end first, without a timeout's cancellation."""
        ...


async def sleep(clock: Clock, delay_s: float) -> None:
    """Sleep `delay_s` seconds of `clock` time (a delay <= 0 only yields to the loop)."""
    await clock.sleep_until(clock.now_s() + delay_s)


def timeout(clock: Clock, delay_s: float | None) -> AbstractAsyncContextManager[object]:
    """`clock.timeout_at(now + delay_s)`; None: no limit."""
    if delay_s is None:
        return contextlib.nullcontext()
    return clock.timeout_at(clock.now_s() + delay_s)


@contextlib.asynccontextmanager
async def timeout_by_sleeping(clock: Clock, deadline_s: float) -> AsyncIterator[None]:
    """A timeout for a clock that has no timer of its own (a virtual clock): a watcher task
    sleeps on the clock until the deadline and then expires an asyncio timeout at once, so
    cancellation and the TimeoutError behave exactly as asyncio.timeout's."""
    async with asyncio.timeout(None) as cm:
        loop = asyncio.get_running_loop()

        async def expire() -> None:
            await clock.sleep_until(deadline_s)
            cm.reschedule(loop.time())

        watcher = loop.create_task(expire(), name="clock-timeout")
        try:
            yield
        finally:
            watcher.cancel()


class SystemClock:
    """The real monotonic clock, waiting through asyncio's timers."""

    def now_s(self) -> float:
        return time.monotonic()

    async def sleep_until(self, deadline_s: float) -> None:
        await asyncio.sleep(max(0.0, deadline_s - self.now_s()))

    def timeout_at(self, deadline_s: float) -> AbstractAsyncContextManager[object]:
        # Relative, so that it holds whatever the event loop's own time origin is.
        return asyncio.timeout(max(0.0, deadline_s - self.now_s()))

    def alarm(self, deadline_s: float) -> asyncio.Future[None]:
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()
        timer = loop.call_later(max(0.0, deadline_s - self.now_s()), _resolve, fut)
        fut.add_done_callback(lambda _: timer.cancel())  # given up: no timer left behind
        return fut


def _resolve(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)


class Wakeup:
    """A wait that ends when `clock` reaches its deadline or at `wake()`, whichever comes
    first, raising nothing either way: an asyncio.Event waited on under a timeout costs a
    cancellation and a TimeoutError per expired wait (three times a plain sleep), and the
    simulated LMS200 waits so twice a scan."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._waiter: asyncio.Future[None] | None = None

    def wake(self) -> None:
        """End the current wait; with none under way nothing happens (the next wait waits)."""
        w = self._waiter
        if w is not None and not w.done():
            w.set_result(None)

    async def wait_until(self, deadline_s: float) -> None:
        waiter: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        alarm = self._clock.alarm(deadline_s)
        alarm.add_done_callback(lambda _: _resolve(waiter))
        self._waiter = waiter
        try:
            await waiter
        finally:
            self._waiter = None
            alarm.cancel()


SYSTEM_CLOCK = SystemClock()
