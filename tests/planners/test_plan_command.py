"""`csfd plan` as a user runs it: a real subprocess on the shipped scenarios."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planners.geometry import polyline_clearance
from tests.conftest import ETC, run_csfd
from tests.planners.helpers import FIELD_9X5

SCENARIOS = ETC / "scenarios" / "planner"


def test_fig6b_wall_path_is_longer_but_faster_than_the_visibility_path(tmp_path: Path) -> None:
    png = tmp_path / "fig6b.png"
    r = run_csfd("plan", "--scenario", str(SCENARIOS / "fig6b.json"), "--json", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    pf, vg = doc["plans"]
    assert pf["algorithm"] == "potential_field"
    assert vg["algorithm"] == "visibility"
    assert pf["reached_target"]
    assert vg["length_m"] < pf["length_m"]
    assert pf["drive_time_s"] < vg["drive_time_s"]
    # Along the wall vs through the middle.
    assert max(y for _, y in pf["waypoints"]) > 1.2
    assert max(abs(y) for _, y in vg["waypoints"]) < 0.6
    # Both paths run from the robot to the target, clear of every player and wall, and the
    # clearance they report is the one of the waypoints they print.
    scenario = json.loads((SCENARIOS / "fig6b.json").read_text())
    for plan in (pf, vg):
        clearance = _clearance(plan["waypoints"], scenario)
        assert clearance > 0.0
        assert plan["min_clearance_m"] == pytest.approx(clearance, abs=2e-4)
        assert plan["waypoints"][0] == [scenario["robot"]["x_m"], scenario["robot"]["y_m"]]
        assert plan["waypoints"][-1] == [scenario["target"]["x_m"], scenario["target"]["y_m"]]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _clearance(waypoints: list[list[float]], scenario: dict[str, Any]) -> float:
    """The smallest clearance of a printed path from the scenario's players and walls."""
    field = replace(FIELD_9X5, **scenario["field"])
    r = field.robot_radius_m
    discs = np.array(
        [(o["x_m"], o["y_m"], o.get("radius_m", r) + r) for o in scenario["obstacles"]]
    )
    return float(polyline_clearance(np.array(waypoints), discs, field).min())


def test_json_lines_give_one_plan_per_line_and_survive_a_bad_line() -> None:
    lines = [
        json.dumps(json.loads((SCENARIOS / name).read_text()))
        for name in ("fig4a.json", "fig6a.json")
    ]
    lines.insert(1, "{not json")
    r = run_csfd("plan", "--scenario", "-", "--json", input="\n".join(lines) + "\n")
    assert r.returncode == 2
    first, *out = [json.loads(line) for line in r.stdout.splitlines()]
    assert set(first) == {"run"}  # the JSON-lines stream starts with the run metadata
    assert len(out) == 3
    assert out[0]["reached_target"]
    assert out[1]["error"]["type"] == "UsageError"
    assert out[2]["local_minima"] >= 1
    assert out[2]["wavefront_expansions"] > 0


def test_bad_scenario_is_one_error_line_with_exit_code_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"robot": {"x_m": 0.0}, "target": {"x_m": 1.0, "y_m": 0.0}}')
    r = run_csfd("plan", "--scenario", str(bad))
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0
    assert "robot.y_m" in r.stderr
    r = run_csfd("plan", "--scenario", str(tmp_path / "missing.json"))
    assert r.returncode == 2
    assert "cannot read" in r.stderr


def test_planner_failure_is_reported_with_its_type(tmp_path: Path) -> None:
    off = tmp_path / "off.json"
    off.write_text('{"robot": {"x_m": 0.0, "y_m": 0.0}, "target": {"x_m": 9.0, "y_m": 0.0}}')
    r = run_csfd("plan", "--scenario", str(off), "--json")
    assert r.returncode == 1
    assert json.loads(r.stdout)["error"]["type"] == "TargetOutsideField"


def test_bench_planner_reports_both_planners_the_ratio_and_fig6b() -> None:
    r = run_csfd(
        "bench", "planner", "--cases", "30", "--repeat", "1", "--flip-trials", "3", "--json"
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    names = [p["planner"] for p in doc["planners"]]
    assert len(names) == 3
    assert "baseline" in names[1]
    pf = doc["planners"][0]
    assert pf["cases"] == 30
    assert pf["collisions"] == 0
    assert pf["p99_ms"] >= pf["p50_ms"] > 0.0
    baseline = doc["planners"][1]
    ratio = doc["baseline_over_potential_field"]
    assert ratio["p50"] == pytest.approx(baseline["p50_ms"] / pf["p50_ms"])
    assert ratio["mean"] == pytest.approx(baseline["mean_ms"] / pf["mean_ms"])
    assert doc["solved_share"] == 1.0
    assert doc["hysteresis_flips"]["with shift"] == 0
    fig = doc["fig6b"]["fig6b"]
    assert fig["potential_field"]["drive_time_s"] < fig["visibility"]["drive_time_s"]
