"""Time for the daemon: a real monotonic clock in production, a virtual one in tests.

Nothing in csfd reads `time` directly; every stamp_s comes from a Clock, and the control loop
sleeps through it, so a VirtualClock runs the same code as fast as the CPU allows.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from typing import Protocol


class Clock(Protocol):
    def now_s(self) -> float:
        """Monotonic seconds since an arbitrary origin."""
        ...

    async def sleep_until(self, deadline_s: float) -> None:
        """Return once now_s() >= deadline_s (immediately if it already is)."""
        ...


# The event loop's selector rounds its timeout up to whole milliseconds, so a plain sleep
# wakes up to 1 ms late. Sleeping until this long before the deadline and then yielding to the
# loop until it is due keeps lateness well below 1 ms, for about 1 % of a core at 10 Hz.
SPIN_BEFORE_DEADLINE_S = 0.0012


class MonotonicClock:
    """The real clock: the event loop's monotonic time."""

    def __init__(self, spin_s: float = SPIN_BEFORE_DEADLINE_S) -> None:
        self.spin_s = spin_s

    def now_s(self) -> float:
        return time.monotonic()

    async def sleep_until(self, deadline_s: float) -> None:
        delay = deadline_s - time.monotonic() - self.spin_s
        if delay > 0:
            await asyncio.sleep(delay)
        # Other tasks still run while we yield; asyncio may also fire a timer early.
        while time.monotonic() < deadline_s:  # noqa: ASYNC110
            await asyncio.sleep(0)


class VirtualClock:
    """A clock that only moves when told to, or by jumping to the next sleeper's deadline.

    With `autojump=True`, one event-loop iteration after a task goes to sleep on it the clock
    jumps to the earliest pending deadline (a simple form of trio's MockClock autojump): the
    daemon's loop then runs as fast as it computes, and tests never wait on wall-clock time.
    Tasks that wait on real I/O meanwhile see virtual time race ahead; use it for pure code.
    """

    def __init__(self, start_s: float = 0.0, *, autojump: bool = False) -> None:
        self._now_s = start_s
        self._autojump = autojump
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._order = itertools.count()

    def now_s(self) -> float:
        return self._now_s

    def advance(self, delta_s: float) -> None:
        """Move time forward and wake every sleeper whose deadline has passed."""
        if delta_s < 0:
            raise ValueError("a monotonic clock cannot go back")
        self._now_s += delta_s
        self._wake()

    def _wake(self) -> None:
        while self._sleepers and self._sleepers[0][0] <= self._now_s:
            _, _, fut = heapq.heappop(self._sleepers)
            if not fut.done():
                fut.set_result(None)

    def _jump(self) -> None:
        live = [s for s in self._sleepers if not s[2].done()]
        if live:
            self._now_s = max(self._now_s, min(s[0] for s in live))
            self._wake()

    async def sleep_until(self, deadline_s: float) -> None:
        if deadline_s <= self._now_s:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (deadline_s, next(self._order), fut))
        if self._autojump:
            # Let every other ready task run first; then jump if we are still the earliest.
            asyncio.get_running_loop().call_soon(self._jump)
        await fut
