"""`csfd bench gamelog`: the A/B arithmetic on known runs, the one-robot team, and one short
interleaved pair of one robot end to end (the runs play the same cycles, the recorded one
writes its log)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import pytest

from csfd.bench.gamelog import Run, add_arguments, compare, paired_median_ms, run, team_of_first
from csfd.config import load_team
from csfd.errors import CsfdError
from tests.conftest import ETC

_RUN = Run(
    recorded=False, repeat=0, cycles=3, world_s=1.0, wall_s=1.0, step_median_ms=4.0,
    step_mean_ms=5.0, step_p99_ms=9.0, step_wall_median_ms=6.0, loop_cpu_ms_per_cycle=7.0,
    gc_loop_ms_per_cycle=0.1, gc_loop_collections=(3, 0, 0), gc_other_ms_per_cycle=0.0,
    sink_median_ms=0.0, health_ms_per_cycle=0.0, writer_ms_per_cycle=0.0,
    world_recording_ms_per_cycle=0.0, queue_max=0,
)  # fmt: skip


def _recorded(repeat: int, step_median_ms: float, loop_ms: float) -> Run:
    return dataclasses.replace(
        _RUN, recorded=True, repeat=repeat, step_median_ms=step_median_ms,
        loop_cpu_ms_per_cycle=loop_ms, sink_median_ms=0.05, health_ms_per_cycle=0.1 * repeat,
        world_recording_ms_per_cycle=0.02,
    )  # fmt: skip


def test_compare_takes_each_pairs_difference_then_their_median_and_range() -> None:
    plain = [dataclasses.replace(_RUN, repeat=k) for k in range(3)]
    recorded = [_recorded(0, 4.5, 7.0), _recorded(1, 3.0, 7.2), _recorded(2, 4.1, 8.0)]
    cycles = {("alpha", i): 1e-3 * (i + 1) for i in range(3)}
    slower = {k: v + 2e-4 for k, v in cycles.items()}
    steps = {(False, k): cycles for k in range(3)} | {(True, k): slower for k in range(3)}

    result = compare([*plain, *recorded], steps)

    median = result["difference_ms"]["step_median_ms"]
    assert median["median"] == pytest.approx(0.1)
    assert (median["min"], median["max"]) == pytest.approx((-1.0, 0.5))
    loop = result["difference_ms"]["loop_cpu_ms_per_cycle"]
    assert (loop["median"], loop["min"], loop["max"]) == pytest.approx((0.2, 0.0, 1.0))
    daemons = result["difference_ms"]["daemons_loop_cpu_ms_per_cycle"]
    assert daemons["median"] == pytest.approx(0.2 - 0.02)
    assert result["difference_ms"]["step_paired_median_ms"]["median"] == pytest.approx(0.2)
    assert result["difference_ms"]["gc_loop_ms_per_cycle"]["max"] == pytest.approx(0.0)
    own = result["recording_loop_ms_per_cycle"]
    assert (own["median"], own["min"], own["max"]) == pytest.approx((0.15, 0.05, 0.25))
    assert result["step_median_ratio"] == pytest.approx(4.1 / 4.0)


def test_the_paired_median_takes_the_cycles_both_runs_played() -> None:
    plain = {("a", 0): 0.010, ("a", 1): 0.002, ("b", 0): 0.004}
    recorded = {("a", 0): 0.011, ("a", 1): 0.003, ("b", 0): 0.001, ("b", 1): 0.5}
    # Differences 1, 1, -3 ms over the three common cycles; ("b", 1) was not played twice.
    assert paired_median_ms(plain, recorded) == pytest.approx(1.0)


def test_the_first_robots_of_the_team(tmp_path: Path) -> None:
    members = list(load_team(ETC))
    etc = team_of_first(ETC, 1, tmp_path)
    assert list(load_team(etc)) == members[:1]
    with pytest.raises(
        CsfdError, match=f"--robots {len(members) + 1}: the team has {len(members)} members"
    ):
        team_of_first(ETC, len(members) + 1, tmp_path / "more")


def test_one_robot_recorded_and_not_plays_the_same_cycles(
    capsys: pytest.CaptureFixture[str],
) -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(["--robots", "1", "--seconds", "1", "--repeats", "1", "--json"])
    assert run(args) == 0
    result = json.loads(capsys.readouterr().out.splitlines()[-1])
    plain, recorded = result["runs"]
    assert (plain["recorded"], recorded["recorded"]) == (False, True)
    assert plain["cycles"] == recorded["cycles"] > 0
    assert recorded["files"] >= 1
    assert recorded["bytes_written"] > 0
    assert recorded["queue_max"] >= 1
    assert recorded["sink_median_ms"] > 0
    assert recorded["world_recording_ms_per_cycle"] > 0
    assert plain["bytes_written"] == 0
    assert plain["sink_median_ms"] == 0
    assert result["robots"] == 1
    assert set(result["difference_ms"]) >= {
        "step_median_ms",
        "step_paired_median_ms",
        "loop_cpu_ms_per_cycle",
        "gc_loop_ms_per_cycle",
    }
