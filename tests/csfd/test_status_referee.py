"""`csfd status` says what the daemon heard from the referee and what it does about it."""

from __future__ import annotations

import copy
import json
from pathlib import Path

from csfd.commands.status import format_status

SNAPSHOT = Path(__file__).parent / "data" / "status-alpha-sim.json"


def test_the_referee_line_shows_the_phase_heard_and_the_order() -> None:
    snap = json.loads(SNAPSHOT.read_text())
    heard = copy.deepcopy(snap)
    heard["control"]["referee"] = {"phase": "kickoff_prepare", "order": "place",
                                   "note": "referee: kick-off pose 1"}  # fmt: skip
    assert "referee: kickoff_prepare; place: referee: kick-off pose 1" in format_status(heard)
    alone = copy.deepcopy(snap)
    alone["control"]["referee"] = {"phase": None, "order": "play", "note": "no referee"}
    assert "referee: none heard (playing on its own); play: no referee" in format_status(alone)
