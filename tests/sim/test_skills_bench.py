"""The skill team's measurement and figure (csfd.sim.skills_bench) on short matches."""

from __future__ import annotations

from pathlib import Path

from csfd.sim.skills_bench import goal_figure, keeper_shots, measure
from tests.conftest import ETC


def test_measure_totals_the_matches_per_mode_and_the_baseline_never_scores() -> None:
    records = measure(ETC, 30.0, [1], ["none"], ["skills", "positioning"])
    totals = {r["mode"]: r["total"] for r in records if "total" in r}
    assert set(totals) == {"skills", "positioning"}
    skills, baseline = totals["skills"], totals["positioning"]
    assert isinstance(skills, dict)
    assert isinstance(baseline, dict)
    assert skills["for"] >= 1
    assert skills["wins"] == 1
    assert baseline["for"] == 0  # positioning only: nobody takes the ball
    matches = [r for r in records if "total" not in r]
    assert [m["mode"] for m in matches] == ["skills", "positioning"]
    assert all(m["finished"] for m in matches)


def test_the_goal_figure_plots_a_goal_of_ours(tmp_path: Path) -> None:
    out = tmp_path / "goal.png"
    played_s = goal_figure(ETC, out, "none", 1, seconds=30.0)
    assert 0.0 < played_s < 30.0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_goalkeeper_stops_more_random_shots_than_a_still_keeper_and_stays_in_its_area() -> None:
    result = keeper_shots(ETC, 12, seed=2)
    assert result.shots == 12
    assert result.saved > result.still_saved
    assert result.left_area == 0
