"""drivers.clock.Wakeup and the clocks' `alarm`: a wait that ends at a deadline or when woken,
on the virtual clock (exact times) and on the system clock."""

from __future__ import annotations

import asyncio

from csfd.clock import VirtualClock
from drivers.clock import SystemClock, Wakeup

# A bound against hangs on the system clock, not a time limit.
BOUND_S = 60.0


async def test_a_wait_ends_at_its_deadline_in_virtual_time() -> None:
    clock = VirtualClock(autojump=True)
    wake = Wakeup(clock)
    await wake.wait_until(0.25)
    assert clock.now_s() == 0.25
    await wake.wait_until(0.1)  # a deadline passed already: at once
    assert clock.now_s() == 0.25


async def test_wake_ends_the_wait_under_way_and_only_that_one() -> None:
    clock = VirtualClock(autojump=True)
    wake = Wakeup(clock)
    wake.wake()  # no wait under way: not remembered (an Event cleared before the wait)

    async def wake_at(t_s: float) -> None:
        await clock.sleep_until(t_s)
        wake.wake()

    waker = asyncio.create_task(wake_at(0.3))
    await wake.wait_until(10.0)
    assert clock.now_s() == 0.3
    await waker
    await wake.wait_until(0.5)  # the wake-up was used up: this one runs to its deadline
    assert clock.now_s() == 0.5


async def test_a_woken_or_cancelled_wait_leaves_no_alarm_behind() -> None:
    clock = VirtualClock(autojump=True)
    wake = Wakeup(clock)
    task = asyncio.create_task(wake.wait_until(5.0))
    await asyncio.sleep(0)
    task.cancel()
    await asyncio.gather(task, return_exceptions=True)
    assert task.cancelled()
    woken = asyncio.create_task(wake.wait_until(5.0))
    await asyncio.sleep(0)
    wake.wake()
    await woken
    # Neither given-up alarm is pending any more (a pending one would hold a timer or, on
    # the virtual clock, a deadline to jump to).
    assert all(alarm.done() for _, _, alarm in clock._sleepers)
    assert clock.now_s() == 0.0


async def test_on_the_system_clock_the_alarm_and_the_wake_up_work_too() -> None:
    clock = SystemClock()
    wake = Wakeup(clock)
    start = clock.now_s()
    async with asyncio.timeout(BOUND_S):
        await wake.wait_until(start + 0.02)
    assert clock.now_s() >= start + 0.02 - 1e-3  # the event loop's timers round to 1 ms
    asyncio.get_running_loop().call_soon(wake.wake)
    async with asyncio.timeout(BOUND_S):
        await wake.wait_until(start + 3600.0)  # woken long before
    alarm = clock.alarm(clock.now_s() + 3600.0)
    alarm.cancel()
    await asyncio.sleep(0)
    assert alarm.cancelled()
