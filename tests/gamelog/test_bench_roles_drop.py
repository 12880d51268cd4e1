"""`csfd bench roles --drop` on logs with a known, scripted history: a robot taken off is down
from the moment its daemon stopped, and its role's takeover is timed.

One match of 10 s (kick-off at 0, final whistle at 10 s), robots recording every 0.1 s:
`goalie` keeps the goal, `delta` supports throughout; `bravo` is active until its daemon
stops after its record at 3.9 s (taken off at 3.95 s) and is back at 7.0 s as strategic;
`charlie` is strategic, then active from 4.5 s on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from csfd.bench.roles import downtime, match_figures_and_takeovers
from csfd.gamelog.reader import read_match
from csfd.gamelog.report import match_figures
from csfd.model.roles import Role
from tests.gamelog.common import write_robot_log, write_world_log

CYCLE_S = 0.1
OFF_S, BACK_S = 3.95, 7.0  # the daemon's stop and the put-back, clock time
TAKEN_OVER_S = 4.5
NEEDED = (Role.ACTIVE, Role.STRATEGIC)
TARGET = {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0}


def _role(robot: str, t_s: float) -> str | None:
    """The scripted role of `robot` at `t_s`; None: it records nothing (taken off)."""
    if robot == "goalie":
        return "goalkeeper"
    if robot == "delta":
        return "support"
    if robot == "bravo":
        return "active" if t_s < OFF_S else None if t_s < BACK_S else "strategic"
    return "strategic" if t_s < TAKEN_OVER_S else "active"


@pytest.fixture
def dropped(tmp_path: Path) -> Path:
    for robot in ("goalie", "bravo", "charlie", "delta"):
        records: list[tuple[str, dict[str, Any]]] = []
        for k in range(-1, 105):
            t = round(k * CYCLE_S, 6)
            role = _role(robot, t)
            if role is not None:
                records.append(("role", {"t_s": t, "cycle": k, "role": role, "target": TARGET}))
        write_robot_log(tmp_path, robot, records)
    robots = [{"name": r, "team": "us", "x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0}
              for r in ("goalie", "bravo", "charlie", "delta")]  # fmt: skip
    world = []
    for k in range(-5, 106):
        t = round(k * CYCLE_S, 6)
        phase = "waiting" if t < 0 else "finished" if t > 10.0 else "playing"
        world.append(("truth", {"t_s": t, "world_s": t, "played_s": max(0.0, t), "phase": phase,
                                "ball": {"x_m": 0.0, "y_m": 0.0}, "robots": robots}))  # fmt: skip
    write_world_log(tmp_path, world)
    return tmp_path


def test_downtime_pairs_each_take_off_with_its_put_back() -> None:
    changes = [
        {"robot": "bravo", "event": "taken_off", "t_s": 4.0, "clock_s": 10.0},
        {"robot": "alpha", "event": "taken_off", "t_s": 5.0, "clock_s": 11.0},
        {"robot": "bravo", "event": "put_back", "t_s": 7.0, "clock_s": 13.0},
    ]
    assert downtime(changes) == {"bravo": [(10.0, 13.0)], "alpha": [(11.0, float("inf"))]}


def test_a_dropped_robot_is_down_at_once_and_its_role_taken_over(dropped: Path) -> None:
    log = read_match(dropped)
    figures, taken = match_figures_and_takeovers(log, {"bravo": [(OFF_S, BACK_S)]}, NEEDED)
    assert taken == [{"robot": "bravo", "role": "active", "needed": True,
                      "after_s": pytest.approx(TAKEN_OVER_S - OFF_S, abs=0.06)}]  # fmt: skip
    active = figures.stats.role(Role.ACTIVE)
    # bravo 0.0-3.9 (40 grid points), nobody 4.0-4.4, charlie 4.5 to the end (55).
    assert active.not_unique_share == 0.0
    assert active.kept_mean_s == pytest.approx((4.0 + 5.5) / 2)
    assert active.nobody_share == 0.0  # counted only while all three field players are up
    # Read plainly, the report holds bravo's last role for ROLE_STALE_S after its last
    # record: a double role from charlie's takeover on, which the bench must not count.
    plain = match_figures(log).stats.role(Role.ACTIVE)
    assert plain.not_unique_share > 0.1


def test_a_role_never_taken_over_is_said_so(dropped: Path) -> None:
    log = read_match(dropped)
    _, taken = match_figures_and_takeovers(log, {"charlie": [(9.55, float("inf"))]}, NEEDED)
    # charlie's daemon "stopped" at 9.55 s: nobody else took active before the whistle.
    assert taken == [{"robot": "charlie", "role": "active", "needed": True, "after_s": None}]
