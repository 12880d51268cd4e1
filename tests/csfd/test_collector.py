"""The garbage collector on the control loop's schedule: full collections only right after a
cycle with slack before the next deadline, the start-up heap frozen, all restored at the end."""

from __future__ import annotations

import gc
import weakref
from pathlib import Path

from csfd.clock import VirtualClock
from csfd.collector import CycleCollector, FullCollectionRule
from csfd.compose import build_daemon
from csfd.config import load_config
from csfd.loop import Cycle

RULE = FullCollectionRule(period_s=10.0, min_slack_s=0.05, force_after_s=60.0)


def test_a_full_collection_waits_for_its_period() -> None:
    assert not RULE.due(now_s=9.9, last_s=0.0, next_deadline_s=10.0)
    assert RULE.due(now_s=10.0, last_s=0.0, next_deadline_s=10.09)


def test_a_full_collection_never_runs_into_the_next_deadline() -> None:
    # Due, but the cycle ended 40 ms before the next deadline: not now.
    assert not RULE.due(now_s=20.06, last_s=0.0, next_deadline_s=20.1)
    assert RULE.due(now_s=20.05, last_s=0.0, next_deadline_s=20.1)


def test_a_full_collection_is_forced_once_it_is_long_overdue() -> None:
    assert not RULE.due(now_s=59.99, last_s=0.0, next_deadline_s=60.0)
    assert RULE.due(now_s=60.0, last_s=0.0, next_deadline_s=60.0)


class _Node:
    def __init__(self) -> None:
        self.other: _Node = self


def test_the_collector_frees_cyclic_garbage_only_when_due_and_restores_itself() -> None:
    before = gc.get_threshold()
    collector = CycleCollector(RULE)
    collector.start(now_s=0.0)
    try:
        assert gc.get_freeze_count() > 0
        assert gc.get_threshold()[:2] == before[:2]
        assert gc.get_threshold()[2] > 10**9  # no automatic full collection
        node = _Node()
        gone = weakref.ref(node)
        gc.collect(1)  # the young collections go on: it ends up in the old generation
        del node
        collector.after_cycle(now_s=5.0, next_deadline_s=5.09)  # not due yet
        assert collector.full_collections == 0
        assert gone() is not None  # garbage, but only a full collection frees it
        collector.after_cycle(now_s=10.01, next_deadline_s=10.09)
        assert collector.full_collections == 1
        assert gone() is None
        assert collector.status()["last_full_ms"] is not None
    finally:
        collector.stop()
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == 0


def test_a_second_collector_in_the_process_leaves_the_first_one_in_charge() -> None:
    before = gc.get_threshold()
    first, second = CycleCollector(RULE), CycleCollector(RULE)
    first.start(now_s=0.0)
    try:
        second.start(now_s=0.0)
        assert not second.active
        second.stop()
        assert gc.get_threshold()[2] > 10**9  # still the first one's
        assert gc.get_freeze_count() > 0
    finally:
        first.stop()
    assert gc.get_threshold() == before


async def test_the_daemon_hands_the_collector_back_when_it_stops(etc_copy: Path) -> None:
    before = gc.get_threshold()
    config = load_config(etc_copy, "alpha")
    clock = VirtualClock(autojump=True)
    daemon = build_daemon(config, clock, sim=True, config_dir=etc_copy, devices=False,
                          duration_s=25.0)  # fmt: skip
    seen: list[bool] = []

    async def look(cycle: Cycle) -> None:
        seen.append(bool(daemon.board.snapshot()["collector"]["active"]))

    daemon.add_step(look)
    assert await daemon.run() == 0
    assert seen[0] is False  # from the end of the first cycle on
    assert seen[-1] is True
    assert daemon.collector is not None
    assert daemon.collector.full_collections >= 2  # every 10 s of 25 (an idle loop: slack)
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == 0
