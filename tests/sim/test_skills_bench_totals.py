"""`csfd bench match`'s per-preset totals of the skills' figures: the save shares pooled over
the matches' far shots, the skills' starts summed and their mean durations weighted."""

from __future__ import annotations

from typing import Any

from csfd.bench.match import totals


def summary(us: int, them: int, saves: float | None, still: float | None, far: int,
            skills: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    return {
        "score": {"us": us, "them": them}, "possession_share": 0.5,
        "shots": {"us": 1, "them": 1}, "shots_on_target": {"us": 1, "them": 1},
        "speedup": 1.0, "finished": True, "saves_share": saves,
        "still_keeper_saves_share": still, "far_shots_on_target": far, "skills": skills,
    }  # fmt: skip


def test_the_shares_are_pooled_and_the_skill_means_weighted() -> None:
    a = summary(2, 1, 1.0, 0.5, 2, {"GetBall": {"starts": 1, "mean_s": 1.0}})
    b = summary(0, 0, 0.5, 0.0, 6, {"GetBall": {"starts": 3, "mean_s": 2.0}})
    c = summary(1, 1, None, None, 0, {"ShootGoal": {"starts": 2, "mean_s": 0.5}})
    t = totals([a, b, c])
    assert (t["for"], t["against"], t["wins"], t["draws"]) == (3, 2, 1, 2)
    assert t["saves_share"] == (2 * 1.0 + 6 * 0.5) / 8
    assert t["still_keeper_saves_share"] == (2 * 0.5) / 8
    assert t["skills"] == {
        "GetBall": {"starts": 4, "mean_s": 1.75},
        "ShootGoal": {"starts": 2, "mean_s": 0.5},
    }
