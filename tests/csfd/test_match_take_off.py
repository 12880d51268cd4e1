"""A robot taken off and put back mid-match (`csfd match --take-off/--put-back`): its daemon
process stops and starts again, the world carries it off and puts it back, and the team
covers for it (the roles re-assign among the others)."""

from __future__ import annotations

from pathlib import Path

import pytest

from csfd.errors import UsageError
from csfd.sim.launcher import RobotChange, check_changes
from tests.csfd.test_match_run import _match, _processes_naming, _summary

ROBOTS = ("goalie", "alpha", "bravo", "charlie")


def test_the_changes_are_checked_and_put_in_time_order() -> None:
    off = RobotChange.parse("alpha@30", put_back=False)
    back = RobotChange.parse("alpha@45.5", put_back=True)
    assert (off.robot, off.t_s, off.put_back) == ("alpha", 30.0, False)
    assert check_changes([back, off], ROBOTS) == [off, back]
    for bad in ("alpha", "alpha@", "@3", "alpha@-1", "alpha@soon", "alpha@nan"):
        with pytest.raises(UsageError, match="NAME@SECONDS"):
            RobotChange.parse(bad, put_back=False)
    with pytest.raises(UsageError, match="not one of the team"):
        check_changes([RobotChange("delta", 1.0, False)], ROBOTS)
    with pytest.raises(UsageError, match="put back while on the field"):
        check_changes([back], ROBOTS)
    with pytest.raises(UsageError, match="taken off twice"):
        check_changes([off, RobotChange("alpha", 40.0, False)], ROBOTS)


async def test_a_robot_taken_off_and_put_back_mid_match_is_covered_for(tmp_path: Path) -> None:
    args = ("--duration", "30", "--opponents", "zonal", "--no-cameras",
            "--take-off", "alpha@5", "--put-back", "alpha@15")  # fmt: skip
    async with _match(tmp_path, *args) as proc:
        code, summary, err = await _summary(proc)
    assert code == 0, err
    assert summary["finished"]
    off, back = summary["robot_changes"]
    assert (off["robot"], off["event"], back["robot"], back["event"]) == (
        "alpha", "taken_off", "alpha", "put_back",
    )  # fmt: skip
    assert 5.0 <= off["t_s"] < back["t_s"]
    assert back["t_s"] >= 15.0
    changes = summary["role_changes"]
    while_off = [c["roles"] for c in changes if off["t_s"] <= c["t_s"] < back["t_s"]]
    assert while_off, changes
    assert all(roles["alpha"] is None for roles in while_off)
    # The others cover: a goalkeeper and one active player among them, no role twice.
    covered = while_off[-1]
    held = [role for r, role in covered.items() if r != "alpha" and role is not None]
    assert {"goalkeeper", "active"} <= set(held), changes
    assert len(held) == len(set(held)), changes
    # Put back, alpha takes a role again.
    after = [c["roles"]["alpha"] for c in changes if c["t_s"] >= back["t_s"]]
    assert any(role is not None for role in after), changes
    assert _processes_naming(str(tmp_path / "out")) == []
