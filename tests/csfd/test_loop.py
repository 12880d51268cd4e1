"""The deadline-scheduled loop on a virtual clock: no drift, overruns counted, ticks skipped."""

from __future__ import annotations

import asyncio

import pytest

from csfd.clock import MonotonicClock, VirtualClock
from csfd.loop import ControlLoop, Cycle, LoopStats


async def test_deadlines_stay_on_the_grid_despite_compute_time() -> None:
    clock = VirtualClock(autojump=True)
    deadlines: list[float] = []

    async def cycle(c: Cycle) -> None:
        deadlines.append(c.deadline_s)
        clock.advance(0.037)  # every cycle computes 37 ms

    loop = ControlLoop(clock, 0.1, cycle)
    await loop.run(max_cycles=50)
    assert deadlines == pytest.approx([k * 0.1 for k in range(50)], abs=1e-9)
    figures = loop.stats.figures()
    assert figures.cycles == 50
    assert figures.overruns == 0
    assert figures.compute_p50_s == pytest.approx(0.037)
    assert figures.lateness_max_s == pytest.approx(0.0, abs=1e-9)


async def test_overrun_is_counted_and_missed_ticks_are_skipped() -> None:
    clock = VirtualClock(autojump=True)
    seen: list[tuple[int, float]] = []

    async def cycle(c: Cycle) -> None:
        seen.append((c.index, c.deadline_s))
        if c.index == 3:
            clock.advance(0.25)  # runs past the next two deadlines

    loop = ControlLoop(clock, 0.1, cycle, overrun_fraction=0.5)
    await loop.run(max_cycles=6)
    # Cycle 3 started at 0.3 and ended at 0.55: ticks 0.4 and 0.5 are skipped, 0.6 is next.
    assert [d for _, d in seen] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.6, 0.7])
    assert loop.stats.overruns == 1
    assert loop.stats.skipped_ticks == 2


async def test_budget_overrun_without_missing_a_deadline() -> None:
    clock = VirtualClock(autojump=True)

    async def cycle(_c: Cycle) -> None:
        clock.advance(0.06)

    loop = ControlLoop(clock, 0.1, cycle, overrun_fraction=0.5)
    await loop.run(max_cycles=4)
    assert loop.stats.overruns == 4
    assert loop.stats.skipped_ticks == 0


async def test_lateness_is_measured_from_the_deadline() -> None:
    clock = VirtualClock()
    lateness: list[float] = []

    async def cycle(c: Cycle) -> None:
        lateness.append(c.lateness_s)

    loop = ControlLoop(clock, 0.1, cycle)
    async with asyncio.TaskGroup() as tg:
        tg.create_task(loop.run(max_cycles=2))
        await asyncio.sleep(0)  # cycle 0 runs at once; the loop now sleeps until t = 0.1
        await asyncio.sleep(0)
        clock.advance(0.104)  # wake it 4 ms after its deadline
    assert lateness == pytest.approx([0.0, 0.004])
    assert loop.stats.figures().lateness_max_s == pytest.approx(0.004)


async def test_stop_ends_the_loop_after_the_current_cycle() -> None:
    clock = VirtualClock(autojump=True)
    loop: ControlLoop

    async def cycle(c: Cycle) -> None:
        if c.index == 2:
            loop.stop()

    loop = ControlLoop(clock, 0.1, cycle)
    await loop.run()
    assert loop.stats.cycles == 3


async def test_real_clock_wakes_at_the_deadline() -> None:
    clock = MonotonicClock()
    target = clock.now_s() + 0.02
    await clock.sleep_until(target)
    assert clock.now_s() >= target


def test_empty_stats_have_no_figures() -> None:
    f = LoopStats().figures()
    assert f.cycles == 0
    assert f.lateness_p99_s != f.lateness_p99_s  # NaN: no samples yet


async def test_virtual_clock_wakes_sleepers_in_deadline_order() -> None:
    clock = VirtualClock()
    woke: list[str] = []

    async def sleeper(name: str, at: float) -> None:
        await clock.sleep_until(at)
        woke.append(name)

    async with asyncio.TaskGroup() as tg:
        tg.create_task(sleeper("late", 2.0))
        tg.create_task(sleeper("early", 1.0))
        await asyncio.sleep(0)
        clock.advance(1.5)
        await asyncio.sleep(0)
        assert woke == ["early"]
        clock.advance(1.0)
    assert woke == ["early", "late"]
    with pytest.raises(ValueError, match="cannot go back"):
        clock.advance(-1.0)


async def test_a_skip_after_a_late_start_is_reported_as_lateness_not_a_negative_overrun(
    caplog: pytest.LogCaptureFixture,
) -> None:
    clock = VirtualClock(autojump=True)

    async def hog() -> None:  # another task holds the event loop past two deadlines
        await clock.sleep_until(0.09)
        clock.advance(0.26)  # the loop's cycle due at 0.1 can only start at 0.35

    async def cycle(c: Cycle) -> None:
        clock.advance(0.01)  # 10 ms of compute, well within the 100 ms period
        if c.index == 3:
            loop.stop()

    loop = ControlLoop(clock, 0.1, cycle)
    with caplog.at_level("WARNING", logger="csfd.loop"):
        async with asyncio.TaskGroup() as tg:
            tg.create_task(hog())
            await loop.run()
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 1, warnings
    # Cycle 1 was due at 0.1, started 250 ms late, ended at 0.36: past the tick due at 0.2 and
    # the one at 0.3, so two ticks are skipped; it did not compute for longer than its period.
    assert warnings[0] == (
        "cycle 1 ended 160.0 ms past the next deadline (started 250.0 ms late, "
        "computed 10.0 ms); skipped 2 tick(s)"
    )
    assert loop.stats.skipped_ticks == 2
    assert loop.stats.overruns == 0


def test_the_since_start_lateness_keeps_what_the_window_forgot() -> None:
    from csfd.loop import LATENESS_BIN_S, STATS_WINDOW_CYCLES, LoopStats

    stats = LoopStats()
    # A bad start (20 cycles 80 ms late), then 980 on time within a millisecond: the last
    # window sees only the good part; the whole run's p99 is the bad start's.
    for _ in range(20):
        stats.record(0.080, 0.001, False)
    for _ in range(980):
        stats.record(0.001, 0.001, False)
    f = stats.figures()
    assert STATS_WINDOW_CYCLES <= 980
    assert f.lateness_p99_s == pytest.approx(0.001)
    assert f.lateness_p99_since_start_s == pytest.approx(0.080, abs=LATENESS_BIN_S * 1.01)
    assert f.lateness_max_since_start_s == pytest.approx(0.080)
    # Negative lateness (a timer that fired early) and more than a second land in the
    # first and last bins; nothing is lost.
    stats.record(-0.002, 0.0, False)
    stats.record(5.0, 0.0, False)
    assert stats.figures().lateness_max_since_start_s == 5.0
