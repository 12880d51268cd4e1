"""The garbage collector on the control loop's schedule.

CPython's full (generation-2) collection traverses every tracked object, in a daemon the whole
start-up heap (numpy, numba, zenoh, the configuration, the field maps), and it starts whenever
allocations happen to cross a threshold: inside a control cycle. In a real-time match each
daemon ran about one a minute after start-up, of 84-196 ms on the loaded 2-core machine, each
a cycle past its next deadline: the daemons' skipped ticks (docs/daemon.md, timing).

So, once the daemon runs: the start-up heap is frozen (`gc.freeze`: moved
to a permanent generation that no collection traverses), automatic full collections are off,
and a full collection of what was allocated since runs right after a cycle ends, when the next
deadline is far enough away. The young generations (0 and 1) stay automatic: they traverse
only recent objects and take well under a millisecond.
"""

from __future__ import annotations

import gc
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

_LOGGER = logging.getLogger(__name__)

# A full collection of what the running daemon allocated is due this often...
FULL_COLLECTION_PERIOD_S = 10.0
# ...and runs after a cycle only with at least this long to the next deadline (it takes a few
# ms once the start-up heap is frozen; a cycle computes 5-15 ms of a 100 ms period).
FULL_COLLECTION_MIN_SLACK_S = 0.05
# Past this long without one (cycles that never leave the slack) it runs after the next
# cycle anyway: cyclic garbage must not pile up.
FULL_COLLECTION_FORCE_S = 60.0
# Automatic full collections off: CPython starts one when generation 2's count passes this.
_NEVER = 2**31 - 1


@dataclass(frozen=True, slots=True)
class FullCollectionRule:
    """When a full collection runs after a cycle: a pure rule of the clock and the deadline."""

    period_s: float = FULL_COLLECTION_PERIOD_S
    min_slack_s: float = FULL_COLLECTION_MIN_SLACK_S
    force_after_s: float = FULL_COLLECTION_FORCE_S

    def due(self, now_s: float, last_s: float, next_deadline_s: float) -> bool:
        since_s = now_s - last_s
        if since_s >= self.force_after_s:
            return True
        return since_s >= self.period_s and next_deadline_s - now_s >= self.min_slack_s


class CycleCollector:
    """Owns the process's collector while a daemon runs: `start()` after the first cycle,
    `after_cycle()` after each, `stop()` at the end (the collector as it was)."""

    def __init__(self, rule: FullCollectionRule | None = None) -> None:
        self.rule = rule if rule is not None else FullCollectionRule()
        self._thresholds: tuple[int, int, int] | None = None
        self._last_s = -math.inf
        self.full_collections = 0
        self.frozen_objects = 0
        self.last_full_s = math.nan  # duration of the last full collection
        self.max_full_s = math.nan

    @property
    def active(self) -> bool:
        return self._thresholds is not None

    def start(self, now_s: float) -> None:
        if self.active:
            return
        if gc.get_threshold()[2] == _NEVER:
            return  # another daemon in this process owns the collector (tests)
        # No collection first: that would take the first cycle's slack and more (start-up
        # garbage in cycles stays frozen, a bounded one-off).
        gc.freeze()
        self.frozen_objects = gc.get_freeze_count()
        young, middle, _old = gc.get_threshold()
        self._thresholds = gc.get_threshold()
        gc.set_threshold(young, middle, _NEVER)
        self._last_s = now_s
        _LOGGER.info(
            "collector: %d start-up objects frozen; full collections after cycles",
            self.frozen_objects,
        )

    def after_cycle(self, now_s: float, next_deadline_s: float) -> None:
        if not self.active or not self.rule.due(now_s, self._last_s, next_deadline_s):
            return
        t0 = time.perf_counter()
        gc.collect(2)
        took_s = time.perf_counter() - t0
        self._last_s = now_s
        self.full_collections += 1
        self.last_full_s = took_s
        self.max_full_s = took_s if math.isnan(self.max_full_s) else max(self.max_full_s, took_s)

    def stop(self) -> None:
        if self._thresholds is None:
            return
        gc.set_threshold(*self._thresholds)
        gc.unfreeze()
        self._thresholds = None

    def status(self) -> dict[str, Any]:
        def ms(s: float) -> float | None:
            return None if math.isnan(s) else round(s * 1e3, 2)

        return {
            "active": self.active,
            "frozen_objects": self.frozen_objects,
            "full_collections": self.full_collections,
            "last_full_ms": ms(self.last_full_s),
            "max_full_ms": ms(self.max_full_s),
        }
