"""Clocks for driver and simulator tests: real clocks with another origin, and a virtual clock
a test sets by hand (both are full drivers.clock.Clock implementations)."""

from __future__ import annotations

import time

from csfd.clock import VirtualClock
from drivers.clock import SystemClock


class ManualClock(VirtualClock):
    """A VirtualClock whose time a sans-IO test sets directly: `clock.t += 0.1`."""

    @property
    def t(self) -> float:
        return self.now_s()

    @t.setter
    def t(self, value: float) -> None:
        self.advance(value - self.now_s())


class OffsetClock(SystemClock):
    """Real monotonic time from another origin (so that stamps show which clock made them)."""

    def __init__(self, offset_s: float) -> None:
        self.offset_s = offset_s

    def now_s(self) -> float:
        return time.monotonic() + self.offset_s
