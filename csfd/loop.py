"""The deadline-scheduled control loop and its timing figures.

Tick k is due at t0 + k * period: the next deadline is the previous deadline plus the period,
never "now plus the period", so the loop does not drift. A cycle whose compute time exceeds
its budget counts as an overrun; when a cycle runs past one or more later deadlines, those
ticks are skipped (and counted) so that the loop stays on its grid instead of bursting.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

import numpy as np

from csfd.clock import Clock

_LOGGER = logging.getLogger(__name__)

# Timing figures are kept for the last minute of cycles at 10 Hz (p99 over 600 samples).
STATS_WINDOW_CYCLES = 600


@dataclass(frozen=True, slots=True)
class Cycle:
    """What a cycle knows about itself when it starts."""

    index: int
    deadline_s: float
    start_s: float

    @property
    def lateness_s(self) -> float:
        return self.start_s - self.deadline_s


# The since-start lateness is counted in bins this wide, up to 1 s (later is the last bin).
LATENESS_BIN_S = 1e-4
LATENESS_BINS = 10_000


@dataclass(frozen=True, slots=True)
class LoopFigures:
    """Lateness and compute time over the recent window, and counters since start."""

    cycles: int
    overruns: int
    skipped_ticks: int
    lateness_p50_s: float
    lateness_p99_s: float
    lateness_max_s: float
    compute_p50_s: float
    compute_p99_s: float
    compute_max_s: float
    # Since the start, not the window (to LATENESS_BIN_S: a match's summary quotes these).
    lateness_p99_since_start_s: float = math.nan
    lateness_max_since_start_s: float = math.nan

    def as_dict(self) -> dict[str, float | int]:
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


class LoopStats:
    """Rolling timing figures of a control loop."""

    def __init__(self, window: int = STATS_WINDOW_CYCLES) -> None:
        self._lateness: deque[float] = deque(maxlen=window)
        self._compute: deque[float] = deque(maxlen=window)
        # Every cycle's lateness since the start, counted in bins (memory stays bounded).
        self._lateness_bins = np.zeros(LATENESS_BINS, dtype=np.int64)
        self._lateness_max_s = -math.inf
        self.cycles = 0
        self.overruns = 0
        self.skipped_ticks = 0

    def record(self, lateness_s: float, compute_s: float, overrun: bool) -> None:
        self._lateness.append(lateness_s)
        self._compute.append(compute_s)
        self._lateness_bins[min(max(int(lateness_s / LATENESS_BIN_S), 0), LATENESS_BINS - 1)] += 1
        self._lateness_max_s = max(self._lateness_max_s, lateness_s)
        self.cycles += 1
        self.overruns += overrun

    def _lateness_since_start(self, q: float) -> float:
        """The q-th percentile of every cycle's lateness, to the upper edge of its bin."""
        if self.cycles == 0:
            return math.nan
        rank = math.ceil(q / 100.0 * self.cycles)
        index = int(np.searchsorted(np.cumsum(self._lateness_bins), rank))
        return (index + 1) * LATENESS_BIN_S

    def figures(self) -> LoopFigures:
        def pct(values: deque[float], q: float) -> float:
            return float(np.percentile(np.fromiter(values, float), q)) if values else math.nan

        return LoopFigures(
            cycles=self.cycles,
            overruns=self.overruns,
            skipped_ticks=self.skipped_ticks,
            lateness_p50_s=pct(self._lateness, 50),
            lateness_p99_s=pct(self._lateness, 99),
            lateness_max_s=max(self._lateness, default=math.nan),
            compute_p50_s=pct(self._compute, 50),
            compute_p99_s=pct(self._compute, 99),
            compute_max_s=max(self._compute, default=math.nan),
            lateness_p99_since_start_s=self._lateness_since_start(99),
            lateness_max_since_start_s=self._lateness_max_s if self.cycles else math.nan,
        )


CycleFn = Callable[[Cycle], Awaitable[None]]
DoneFn = Callable[[Cycle, float, bool], None]


class ControlLoop:
    """Runs `cycle` once per period on a fixed deadline grid until `stop()` is called."""

    def __init__(
        self,
        clock: Clock,
        period_s: float,
        cycle: CycleFn,
        *,
        overrun_fraction: float = 1.0,
        on_cycle_done: DoneFn | None = None,
        stats: LoopStats | None = None,
    ) -> None:
        if period_s <= 0:
            raise ValueError("period_s must be positive")
        self._clock = clock
        self._period_s = period_s
        self._budget_s = period_s * overrun_fraction
        self._cycle = cycle
        self._on_cycle_done = on_cycle_done
        self.stats = stats if stats is not None else LoopStats()
        self._stopping = False

    @property
    def period_s(self) -> float:
        return self._period_s

    @property
    def stopping(self) -> bool:
        return self._stopping

    def stop(self) -> None:
        """Finish the current cycle, then return from run()."""
        self._stopping = True

    def _stop_requested(self) -> bool:
        # A call, not an attribute read: the flag changes while run() awaits.
        return self._stopping

    async def run(self, max_cycles: int | None = None) -> None:
        clock = self._clock
        deadline_s = clock.now_s()
        index = 0
        while not self._stop_requested() and (max_cycles is None or index < max_cycles):
            await clock.sleep_until(deadline_s)
            if self._stop_requested():  # stop() was called while we slept
                break
            cycle = Cycle(index, deadline_s, clock.now_s())
            await self._cycle(cycle)
            end_s = clock.now_s()
            compute_s = end_s - cycle.start_s
            overrun = compute_s > self._budget_s
            self.stats.record(cycle.lateness_s, compute_s, overrun)
            if self._on_cycle_done is not None:
                self._on_cycle_done(cycle, compute_s, overrun)
            index += 1
            deadline_s += self._period_s
            if end_s >= deadline_s:
                # Past the next deadline already: skip the ticks we missed, stay on the grid.
                missed = math.floor((end_s - deadline_s) / self._period_s) + 1
                self.stats.skipped_ticks += missed
                deadline_s += missed * self._period_s
                # Past the deadline by lateness + compute: say both, so that a skip caused
                # by a late start (a loaded machine) does not read as a negative overrun.
                _LOGGER.warning(
                    "cycle %d ended %.1f ms past the next deadline "
                    "(started %.1f ms late, computed %.1f ms); skipped %d tick(s)",
                    cycle.index,
                    (end_s - (cycle.deadline_s + self._period_s)) * 1e3,
                    cycle.lateness_s * 1e3,
                    compute_s * 1e3,
                    missed,
                )
