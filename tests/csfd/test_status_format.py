"""`csfd status` for a person: a short summary of a real daemon's snapshot.

The input is a snapshot recorded from `csfd run --sim --robot alpha` (`csfd status --json`),
kept as data so the format is checked on exactly what a daemon sends."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from csfd.commands.status import format_status

SNAPSHOT = Path(__file__).parent / "data" / "status-alpha-sim.json"


@pytest.fixture
def snap() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(SNAPSHOT.read_text())
    return data


def test_the_summary_is_short_and_says_what_an_operator_checks_first(
    snap: dict[str, Any],
) -> None:
    text = format_status(snap)
    lines = text.splitlines()
    assert len(lines) <= 4 + len(snap["devices"]) + 3
    assert all(len(line) <= 140 for line in lines), max(lines, key=len)
    assert "{'" not in text  # no Python reprs
    assert lines[0].startswith("alpha: running")
    control = snap["control"]
    assert f"control: {control['role']}" in text
    assert "scans/s" in text  # the laser's rate
    assert "motors on" in text
    assert "teammates present: none, absent: bravo, charlie, goalie" in text
    assert f"all {len(snap['tasks'])} running" in text


def test_what_is_wrong_stands_out(snap: dict[str, Any]) -> None:
    broken = copy.deepcopy(snap)
    broken["tasks"]["lms200"] = "failed"
    broken["devices"]["pioneer"]["motors_enabled"] = False
    broken["devices"]["pioneer"]["stalled"] = True
    broken["devices"]["teamnet"]["teammates"]["bravo"]["present"] = True
    text = format_status(broken)
    assert "tasks: lms200 failed" in text
    assert "motors off" in text
    assert "STALLED" in text
    assert "teammates present: bravo, absent: charlie, goalie" in text


def test_a_daemon_without_devices_or_control_says_so(snap: dict[str, Any]) -> None:
    bare = {k: v for k, v in snap.items() if k != "control"} | {"devices": {}}
    text = format_status(bare)
    assert "devices: none" in text
    assert "control:" not in text
