"""`csfd status` says what the behaviour stage runs: the skill, its activation, haveBall."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from csfd.commands.status import format_status

SNAPSHOT = Path(__file__).parents[1] / "csfd" / "data" / "status-alpha-sim.json"


def test_the_skill_line() -> None:
    snap: dict[str, Any] = json.loads(SNAPSHOT.read_text())
    snap["control"]["kicks"] = 3
    snap["control"]["skill"] = {
        "mode": "skills", "have_ball": True, "name": "ShootGoal", "activation": 1.234,
        "executability": 0.9, "status": "running", "note": "",
    }  # fmt: skip
    line = next(x for x in format_status(snap).splitlines() if x.startswith("behaviour:"))
    assert line == (
        "behaviour: skills: ShootGoal (activation 1.23, executability 0.90, running); "
        "ball held; kicks 3"
    )
    snap["control"]["skill"] = {"mode": "positioning", "have_ball": False, "name": None}
    text = format_status(snap)
    assert "behaviour: positioning; no ball; kicks 3" in text.splitlines()
