"""`csfd status` shows our own ball and the team's with velocity, uncertainty and sources."""

from __future__ import annotations

import copy
import json
from pathlib import Path

from csfd.commands.status import format_status
from csfd.model.geometry import Point
from csfd.model.world import BallEstimate
from csfd.modeling.fusion import step as fuse
from csfd.modeling.world import TeamView

SNAPSHOT = Path(__file__).parent / "data" / "status-alpha-sim.json"


def test_the_ball_line_shows_both_estimates_and_who_was_outvoted() -> None:
    own = BallEstimate(Point(1.0, -0.5), 0.8, 0.0, 0.03, 9.9)
    mates = [("bravo", BallEstimate(Point(1.02, -0.5), 0.8, 0.0, 0.05, 9.95)),
             ("charlie", BallEstimate(Point(-2.0, 1.0), 0.0, 0.0, 0.03, 9.95))]  # fmt: skip
    view = TeamView(ball=fuse("alpha", own, mates, 10.0), own_ball=own, stamp_s=10.0)
    snap = copy.deepcopy(json.loads(SNAPSHOT.read_text()))
    snap["control"]["ball_model"] = json.loads(json.dumps(view.status()))
    text = format_status(snap)
    line = next(x for x in text.splitlines() if x.startswith("ball: "))
    assert "own (+1.00, -0.50) v (+0.80, +0.00) m/s +-3.0 cm, seen 0.10 s ago" in line
    assert "from alpha, bravo" in line
    assert "outvoted: charlie" in line
    blind = copy.deepcopy(snap)
    blind["control"]["ball_model"] = TeamView(stamp_s=10.0).status()
    assert "ball: own none; team: none; 0 opponents tracked" in format_status(blind)
