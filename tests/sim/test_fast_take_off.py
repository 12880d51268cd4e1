"""A robot taken off and put back in a fast match (`FastOptions.changes`, `csfd bench roles
--drop`): its daemon stops, the world carries it off the field, the others cover for it; put
back, a fresh daemon of it starts where it was placed and takes a role again, and its game
log goes on in a file of its own."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from csfd.gamelog.reader import read_match
from csfd.model.geometry import Point
from csfd.sim.fast import FastMatch, FastOptions
from csfd.sim.host import MatchPlay
from csfd.sim.launcher import RobotChange
from csfd.sim.referee import on_field
from csfd.sim.versus import world_start
from tests.conftest import ETC, run_csfd

# A bound against hangs, not a time limit: a short fast match on a loaded 2-core machine.
MATCH_BOUND_S = 1200.0
OFF_S, BACK_S = 1.5, 3.5


def _off_and_back(summary: dict[str, Any], robot: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """The finished match's two changes, `robot` taken off and put back at their times."""
    assert summary["finished"]
    off, back = summary["robot_changes"]
    assert (off["robot"], off["event"], back["robot"], back["event"]) == (
        robot, "taken_off", robot, "put_back",
    )  # fmt: skip
    assert OFF_S <= off["t_s"] < BACK_S <= back["t_s"]
    return off, back


async def test_a_robot_taken_off_and_put_back_in_a_fast_match(tmp_path: Path) -> None:
    changes = (RobotChange("alpha", OFF_S, False), RobotChange("alpha", BACK_S, True))
    options = FastOptions(ETC, duration_s=6.0, seed=3, cameras=False,
                          mcap_dir=tmp_path / "mcap", changes=changes)  # fmt: skip
    match = FastMatch(options)
    seen: list[tuple[float, bool, dict[str, str | None]]] = []  # (clock s, on field, roles)

    def watch(play: MatchPlay) -> None:
        on_field = abs(play.world.robot("alpha").pose.y_m) < play.geometry.half_width_m
        roles = {r: d.robot.last.role for r, d in match.daemons.items()}
        seen.append((match.clock.now_s(), on_field, roles))

    match.on_step = watch
    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await match.run()
    off, back = _off_and_back(summary, "alpha")
    # Both of alpha's daemons, and the others, ended cleanly.
    assert summary["robots"]["alpha"]["exit_code"] == 0
    assert match.retired_exit_codes == {"alpha": [0]}
    while_off = [(on, roles) for t, on, roles in seen if off["clock_s"] < t < back["clock_s"]]
    assert while_off
    assert not any(on for on, _ in while_off)  # parked beside the field
    # The others cover: a goalkeeper and an active player among them, no role twice.
    held = [role for r, role in while_off[-1][1].items() if r != "alpha" and role is not None]
    assert {"goalkeeper", "active"} <= set(held), while_off[-1]
    assert len(held) == len(set(held)), while_off[-1]
    after = [(on, roles["alpha"]) for t, on, roles in seen if t > back["clock_s"]]
    assert all(on for on, _ in after)
    assert any(role is not None for _, role in after)
    # Two lives, two files; the reader takes them as one robot's log with a gap between.
    assert sorted(p.name for p in (tmp_path / "mcap").glob("alpha-*.mcap")) == [
        "alpha-000.mcap", "alpha-001.mcap",
    ]  # fmt: skip
    roles = read_match(tmp_path / "mcap").robots["alpha"].roles
    assert not [s for s in roles if off["clock_s"] + 0.5 < s.t_s < back["clock_s"]]
    assert any(s.t_s > back["clock_s"] for s in roles)


def test_csfd_match_fast_takes_the_changes_and_checks_them() -> None:
    # An unknown robot is one line and exit 2, before the match builds anything.
    done = run_csfd("match", "--fast", "--duration", "5", "--take-off", "zulu@1")
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert "'zulu' is not one of the team's robots" in line


async def test_one_of_the_other_sides_daemons_taken_off_and_put_back_in_csfd_vs_csfd() -> None:
    # csfd vs csfd: the other side's robots are our daemons too, and can be carried off.
    changes = (RobotChange("alpha-b", OFF_S, False), RobotChange("alpha-b", BACK_S, True))
    options = FastOptions(ETC, opponents="csfd", duration_s=5.0, seed=3, cameras=False,
                          changes=changes)  # fmt: skip
    match = FastMatch(options)
    start = world_start(match._configs["alpha-b"][1], mirrored=True)  # in the world frame
    # (clock s, on the field, roles, where alpha-b stands)
    seen: list[tuple[float, dict[str, bool], dict[str, str | None], Point]] = []

    def watch(play: MatchPlay) -> None:
        on = {r: on_field(play.world.robot(r).pose.point, play.geometry) for r in match.daemons}
        roles = {r: d.robot.last.role for r, d in match.daemons.items()}
        seen.append((match.clock.now_s(), on, roles, play.world.robot("alpha-b").pose.point))

    match.on_step = watch
    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await match.run()
    off, back = _off_and_back(summary, "alpha-b")
    assert match.retired_exit_codes == {"alpha-b": [0]}
    assert summary["opponent_robots"]["alpha-b"]["exit_code"] == 0
    assert all(r["exit_code"] == 0 for r in summary["robots"].values())
    while_off = [(on, roles) for t, on, roles, _ in seen if off["clock_s"] < t < back["clock_s"]]
    assert while_off
    assert not any(on["alpha-b"] for on, _ in while_off)  # parked beside the field
    assert all(on[r] for on, _ in while_off for r in match.robots)  # ours stay on
    # Its side covers: a goalkeeper and an active player among its three, no role twice.
    held = [while_off[-1][1][r] for r in match.their_robots if r != "alpha-b"]
    assert {"goalkeeper", "active"} <= {h for h in held if h is not None}, while_off[-1]
    assert None not in held, while_off[-1]
    assert len(held) == len(set(held)), while_off[-1]
    # Put back at its own start pose turned into the world frame (its half, not ours), and
    # it plays again.
    after = [(on["alpha-b"], roles["alpha-b"], p) for t, on, roles, p in seen
             if t >= back["clock_s"]]  # fmt: skip
    assert after
    assert all(on for on, _, _ in after)
    assert after[0][2].distance_to(start.point) <= 1.2  # beside it if that spot was taken
    assert any(role is not None for _, role, _ in after)
