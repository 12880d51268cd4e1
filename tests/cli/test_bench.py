"""The benchmarks this package wires in, run as a user runs them (short runs)."""

from __future__ import annotations

import json

from tests.cli.helpers import csfd


async def test_bench_cli_times_each_case_against_the_interpreter() -> None:
    r = await csfd("bench", "cli", "--runs", "1", "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["interpreter_median_s"] > 0.0
    cases = {c["command"]: c for c in doc["cases"]}
    assert set(cases) >= {"csfd --help", "csfd run --robot nosuch"}
    for case in cases.values():
        # Each case ended as it must (0 for --help, 2 for bad input) and was timed.
        assert case["exit_code"] == case["expected_exit_code"], case
        assert case["ratio_to_interpreter"] == case["median_s"] / doc["interpreter_median_s"]


async def test_bench_world_times_eight_robots_against_an_empty_world() -> None:
    r = await csfd("bench", "world", "--steps", "5", "--json")
    assert r.code == 0, r.err
    figures = json.loads(r.out)
    assert figures["robots"] == 8
    assert figures["step_median_us"] > 0.0
    assert figures["empty_world_median_us"] > 0.0


async def test_bench_render_times_the_compiled_camera_against_the_reference() -> None:
    r = await csfd("bench", "render", "--frames", "5", "--json")
    assert r.code == 0, r.err
    figures = json.loads(r.out)
    assert figures["frame"] == "320x240"
    # The ratio is the reported medians' (rounding to 3 decimals of ms aside).
    ratio = figures["compiled_median_ms"] / figures["reference_median_ms"]
    assert abs(figures["ratio"] - ratio) <= 0.01 * ratio + 1e-3
