"""Time for the daemon: a real monotonic clock in production, a virtual one in tests.

Nothing in csfd reads `time` directly; every stamp_s comes from a Clock, and the control loop
sleeps through it, so a VirtualClock runs the same code as fast as the CPU allows. The drivers
and the device simulators wait on the same object (drivers.clock.Clock is the same protocol,
declared there because drivers/ imports nothing of csfd).
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from contextlib import AbstractAsyncContextManager
from types import TracebackType

from drivers.clock import Clock, SystemClock

__all__ = ["Clock", "MonotonicClock", "VirtualClock"]


# The event loop's selector rounds its timeout up to whole milliseconds, so a plain sleep
# wakes up to 1 ms late. Sleeping until this long before the deadline and then yielding to the
# loop until it is due keeps lateness well below 1 ms, for about 1 % of a core at 10 Hz.
SPIN_BEFORE_DEADLINE_S = 0.0012


class MonotonicClock(SystemClock):
    """The real clock: the event loop's monotonic time; sleeps end within a fraction of a ms."""

    def __init__(self, spin_s: float = SPIN_BEFORE_DEADLINE_S) -> None:
        self.spin_s = spin_s

    async def sleep_until(self, deadline_s: float) -> None:
        delay = deadline_s - time.monotonic() - self.spin_s
        if delay > 0:
            await asyncio.sleep(delay)
        # Other tasks still run while we yield; asyncio may also fire a timer early.
        while time.monotonic() < deadline_s:  # noqa: ASYNC110
            await asyncio.sleep(0)


class VirtualClock:
    """A clock that only moves when told to, or by jumping to the next sleeper's deadline.

    With `autojump=True`, once the event loop has nothing else ready to run the clock jumps to
    the earliest pending deadline (trio's MockClock autojump): the daemon's loop, the drivers
    and the device simulators over in-memory links then run as fast as they compute, and tests
    never wait on wall-clock time. Tasks that wait on real I/O (a pty, a socket) meanwhile see
    virtual time race ahead: use it with pure code and in-memory byte streams.
    """

    def __init__(self, start_s: float = 0.0, *, autojump: bool = False) -> None:
        self._now_s = start_s
        self._autojump = autojump
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._order = itertools.count()
        self._jump_scheduled = False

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
        loop = asyncio.get_running_loop()
        # Other callbacks ready (a task woken by bytes, a future resolved): time must not move
        # before they have run, or a reply already on its way would look late. The standard
        # loop's ready queue is private; without it, jump after one iteration as before.
        ready = getattr(loop, "_ready", ())
        if ready:
            loop.call_soon(self._jump)
            return
        sleepers = self._sleepers
        while sleepers and sleepers[0][2].done():  # cancelled (a timeout that did not fire)
            heapq.heappop(sleepers)
        if not sleepers:
            self._jump_scheduled = False
            return
        self._now_s = max(self._now_s, sleepers[0][0])
        self._wake()
        # Whoever sleeps on past this deadline must not depend on a woken task sleeping again.
        loop.call_soon(self._jump)

    def timeout_at(self, deadline_s: float) -> AbstractAsyncContextManager[object]:
        return _VirtualTimeout(self, deadline_s)

    def _sleeper(self, deadline_s: float) -> asyncio.Future[None]:
        """A future that the clock resolves once it reaches `deadline_s`."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()
        heapq.heappush(self._sleepers, (deadline_s, next(self._order), fut))
        if self._autojump and not self._jump_scheduled:
            # Let every other ready task run first; then jump to the earliest deadline.
            self._jump_scheduled = True
            loop.call_soon(self._jump)
        return fut

    async def sleep_until(self, deadline_s: float) -> None:
        if deadline_s <= self._now_s:
            await asyncio.sleep(0)
            return
        await self._sleeper(deadline_s)

    def alarm(self, deadline_s: float) -> asyncio.Future[None]:
        if deadline_s > self._now_s:
            return self._sleeper(deadline_s)  # a cancelled one is dropped from the heap later
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        fut.set_result(None)
        return fut


class _VirtualTimeout:
    """`VirtualClock.timeout_at`: an asyncio timeout that the clock expires when it reaches
    the deadline, through a sleeper's done callback (no watcher task per timeout: the drivers
    open one around every read, a dozen per robot and control cycle in a fast match)."""

    __slots__ = ("_clock", "_deadline_s", "_timeout", "_sleeper")

    def __init__(self, clock: VirtualClock, deadline_s: float) -> None:
        self._clock = clock
        self._deadline_s = deadline_s
        self._timeout = asyncio.timeout(None)
        self._sleeper: asyncio.Future[None] | None = None

    async def __aenter__(self) -> asyncio.Timeout:
        await self._timeout.__aenter__()
        if self._deadline_s <= self._clock.now_s():
            self._timeout.reschedule(asyncio.get_running_loop().time())
        else:
            self._sleeper = self._clock._sleeper(self._deadline_s)
            self._sleeper.add_done_callback(self._expire)
        return self._timeout

    def _expire(self, sleeper: asyncio.Future[None]) -> None:
        if not sleeper.cancelled():
            self._timeout.reschedule(asyncio.get_running_loop().time())

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._sleeper is not None:
            # Given up: no call of _expire (it would do nothing) queued on the loop.
            self._sleeper.remove_done_callback(self._expire)
            self._sleeper.cancel()
        await self._timeout.__aexit__(exc_type, exc, tb)
