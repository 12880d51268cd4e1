"""csfd.sim.play_record's analysis on a record written by hand: what was near a robot when
it started Unstick, who touched the ball after an escape at it, the ball's time at a wall,
the active player's time per skill, a goal's last touch."""

from __future__ import annotations

import json
from typing import Any

from csfd.sim.play_record import ROW_PERIOD_S, analyse, main, read
from tests.sim.common import FIELD

HL = FIELD.half_length_m


def row(
    t: float,
    robots: dict[str, list[Any]],
    ours: dict[str, tuple[str, str]],
    ball: tuple[float, float] = (0.0, 0.0),
    last_touch: str | None = None,
    phase: str = "playing",
) -> dict[str, Any]:
    return {
        "t": t, "played": t, "phase": phase, "ball": [ball[0], ball[1], 0.0, 0.0],
        "robots": robots, "last_touch": last_touch,
        "ours": {n: {"role": r, "skill": s, "status": "running", "note": "",
                     "have_ball": False, "stalled": False} for n, (r, s) in ours.items()},
    }  # fmt: skip


def test_the_analysis_names_what_was_near_an_escape_and_who_got_the_ball_next() -> None:
    # alpha (ours, active) 0.62 m from them-2's centre: a 0.12 m gap, the flippers' reach;
    # the ball 0.4 m ahead of it; bravo (support) against the side wall.
    robots = {
        "alpha": [0.0, 0.0, 0.0, "us"],
        "bravo": [1.0, FIELD.half_width_m - FIELD.robot_radius_m - 0.02, 1.57, "us"],
        "them-2": [0.62, 0.0, 3.14, "them"],
    }
    go = {"alpha": ("active", "GoToBall"), "bravo": ("support", "GoToPos")}
    stuck = {"alpha": ("active", "Unstick"), "bravo": ("support", "Unstick")}
    rows = [
        row(0.0, robots, go, ball=(0.4, 0.0), last_touch="alpha"),
        row(0.1, robots, stuck, ball=(0.4, 0.0), last_touch="alpha"),
        row(0.2, robots, stuck, ball=(0.4, 0.0), last_touch="them-2"),
        row(0.3, robots, stuck, ball=(HL - 0.15, 1.0), last_touch="them-2"),  # at the end wall
        row(0.4, robots, stuck, ball=(HL - 0.15, 1.0), last_touch="them-2", phase="goal"),
    ]
    events = [{"event": "goal", "t": 0.4, "team": "them", "detail": ""}]
    out = analyse(rows, events, [], FIELD)
    assert out["unstick_starts"] == 2
    assert out["unstick_near"] == {"flippers' reach (them)": 1, "wall": 1}
    assert out["unstick_from"] == {"active GoToBall": 1, "support GoToPos": 1}
    assert out["active_escapes_near_ball_next_touch"] == {"us -> them": 1}
    assert out["ball_at_wall_s"] == round(ROW_PERIOD_S, 1)  # one playing row
    assert out["active_share"] == {"Unstick": 0.75, "GoToBall": 0.25}
    assert out["active_at_wall_s"] == {"Unstick": round(ROW_PERIOD_S, 1)}
    (goal,) = out["goals"]
    assert goal["team"] == "them"
    assert goal["last_touch"] == "them-2"
    assert goal["touched_t"] == 0.2


def test_analyse_reads_a_record_file_and_a_bad_one_is_one_error_line(
    tmp_path: Any, capsys: Any
) -> None:
    robots = {"alpha": [0.0, 0.0, 0.0, "us"]}
    lines = [
        json.dumps(row(0.0, robots, {"alpha": ("active", "GoToBall")})),
        json.dumps(
            {
                "shot": "alpha",
                "team": "us",
                "t": 0.0,
                "speed": 4.0,
                "on_target": True,
                "origin": [2.0, 0.0],
            }
        ),  # fmt: skip
        json.dumps({"summary": {"score": {"us": 1, "them": 0}}}),
    ]
    rows, events, shots, summary = read(lines)
    assert len(rows) == 1
    assert not events
    assert len(shots) == 1
    assert summary["score"]["us"] == 1
    good = tmp_path / "r.jsonl"
    good.write_text("\n".join(lines) + "\n")
    assert main(["analyse", str(good)]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["summary"]["score"] == {"us": 1, "them": 0}
    assert printed["shots"][0]["origin"] == [2.0, 0.0]
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{not json\n")
    assert main(["analyse", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("play_record: error:")
