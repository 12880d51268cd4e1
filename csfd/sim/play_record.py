"""Why our team loses, from evidence: a fast match of the daemons recorded every control
period, and the figures docs/skills.md quotes, read from such a record (issue 15).

    python -m csfd.sim.play_record record --opponents reactive --seed 1 --duration 300 --out R
    python -m csfd.sim.play_record analyse R

`record` plays `csfd match --fast` (csfd.sim.fast.FastMatch) and writes one JSON line per
control period: the ground truth (ball and its velocity, every robot's pose and team, the
last toucher, the phase) and, per robot of ours, what its daemon did (role, skill, its
status and note, the ball sensor, the base's stall flags); lines for the referee's events
and the statistics' shots as they happen; the match summary last. `analyse` prints one JSON
object: the score, each goal with who touched the ball last and where its run began, the
shots, the active player's share of time per skill, the Unstick starts by what was near the
robot, the seconds the ball lay at a wall and what our active player ran then, and the
escapes of the active player near the ball with who touched the ball next.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO, Any

from csfd.cliargs import positive_float
from csfd.config import load_config
from csfd.model.field import FieldGeometry
from csfd.paths import default_config_dir
from csfd.sim.fast import FastMatch, FastOptions, fast_loop, match_logging
from csfd.sim.host import MatchPlay

# Rows are written once per control period (the hook runs every physics step).
ROW_PERIOD_S = 0.099
# What counts as touching a body or a wall at an Unstick start: the flippers' reach beyond
# the body (etc/match.toml [physics.flippers] reach_m) and a little play.
CONTACT_GAP_M = 0.05
FLIPPER_REACH_M = 0.15
# The ball "at a wall": its centre this near one; "near" the active player: this near it.
AT_WALL_M = 0.3
NEAR_BALL_M = 0.6
# After an escape near the ball: who touched it next within this long.
NEXT_TOUCH_S = 4.0
SUMMARY_KEYS = ("score", "goals", "shots", "shots_on_target", "possession_share", "skills")


def _r(x: float, digits: int = 2) -> float:
    return round(float(x), digits)


class Recorder:
    """The FastMatch hook: writes the rows described in the module's text to `out`."""

    def __init__(self, match: FastMatch, out: IO[str]) -> None:
        self.match, self.out = match, out
        self._last_row_s = -math.inf
        self._events = self._shots = 0

    def _write(self, record: dict[str, Any]) -> None:
        self.out.write(json.dumps(record) + "\n")

    def __call__(self, play: MatchPlay) -> None:
        ref = play.referee
        if ref is None:
            return
        for e in ref.events[self._events :]:
            team = None if e.team is None else e.team.value
            self._write({"event": e.kind.value, "t": _r(e.t_s), "team": team, "detail": e.detail})
        self._events = len(ref.events)
        for s in play.stats.shots[self._shots :]:
            self._write({
                "shot": s.robot, "team": s.team.value, "t": _r(s.t_s), "speed": _r(s.speed_m_s),
                "on_target": s.on_target, "origin": [_r(s.origin.x_m), _r(s.origin.y_m)],
            })  # fmt: skip
        self._shots = len(play.stats.shots)
        t = play.world.time_s
        if t - self._last_row_s < ROW_PERIOD_S:
            return
        self._last_row_s = t
        snap = play.world.snapshot()
        ours: dict[str, dict[str, Any]] = {}
        for name, d in self.match.daemons.items():
            robot, choice = d.robot, d.robot.choice
            sip = robot.pioneer.latest
            ours[name] = {
                "role": robot.last.role,
                "skill": None if choice is None else choice.skill.value,
                "status": None if choice is None else choice.output.status.value,
                "note": "" if choice is None else choice.output.note,
                "have_ball": robot.have_ball,
                "stalled": None if sip is None else sip.stalled,
            }
        v = snap.ball_velocity
        self._write({
            "t": _r(t), "played": _r(ref.played_s), "phase": ref.phase.value,
            "ball": [_r(snap.ball.x_m, 3), _r(snap.ball.y_m, 3), _r(v.x_m), _r(v.y_m)],
            "robots": {b.name: [_r(b.pose.x_m), _r(b.pose.y_m), _r(b.pose.theta_rad), b.team]
                       for b in snap.robots},
            "last_touch": play.stats.last_touch, "ours": ours,
        })  # fmt: skip


async def record(config_dir: Path, opponents: str, seed: int, duration_s: float, out: Path) -> Any:
    """Play one fast match, recording it to `out`; its summary."""
    match = FastMatch(
        FastOptions(config_dir, opponents=opponents, duration_s=duration_s, seed=seed)
    )
    with out.open("w") as f:
        match.on_step = Recorder(match, f)
        with match_logging(match.clock):
            summary = await match.run()
        f.write(json.dumps({"summary": {k: summary.get(k) for k in SUMMARY_KEYS}}) + "\n")
    return summary


# -- the analysis ---------------------------------------------------------------------------------


def read(lines: Iterable[str]) -> tuple[list[Any], list[Any], list[Any], Any]:
    """A record's rows, events, shots and summary (None if the match did not end)."""
    rows, events, shots, summary = [], [], [], None
    for line in lines:
        d = json.loads(line)
        if "summary" in d:
            summary = d["summary"]
        elif "event" in d:
            events.append(d)
        elif "shot" in d:
            shots.append(d)
        else:
            rows.append(d)
    return rows, events, shots, summary


def _ours(row: dict[str, Any], name: str) -> bool:
    return bool(row["robots"][name][3] == "us")


def _contact(row: dict[str, Any], name: str, field: FieldGeometry) -> str:
    """What was near robot `name`: a robot (ours or theirs) body to body, one within the
    flippers' reach, a wall (within the reach), the ball, or nothing."""
    x, y, _theta, _team = row["robots"][name]
    radius, half_length_m, half_width_m = (
        field.robot_radius_m,
        field.half_length_m,
        field.half_width_m,
    )
    gaps = [
        (math.hypot(v[0] - x, v[1] - y) - 2 * radius, "us" if v[3] == "us" else "them")
        for other, v in row["robots"].items()
        if other != name
    ]
    gap, team = min(gaps, default=(math.inf, ""))
    wall = min(half_length_m - abs(x), half_width_m - abs(y)) - radius
    if gap < CONTACT_GAP_M:
        return f"body to body ({team})"
    if gap < FLIPPER_REACH_M + CONTACT_GAP_M:
        return f"flippers' reach ({team})"
    if wall < FLIPPER_REACH_M + CONTACT_GAP_M:
        return "wall"
    if math.hypot(row["ball"][0] - x, row["ball"][1] - y) < NEAR_BALL_M:
        return "ball"
    return "nothing"


def analyse(
    rows: Sequence[dict[str, Any]],
    events: Sequence[dict[str, Any]],
    shots: Sequence[dict[str, Any]],
    field: FieldGeometry,
) -> dict[str, Any]:
    """The figures of the module's text."""
    half_length_m, half_width_m = field.half_length_m, field.half_width_m
    playing = [r for r in rows if r["phase"] == "playing"]
    active_time: collections.Counter[str] = collections.Counter()
    unstick: collections.Counter[str] = collections.Counter()
    unstick_from: collections.Counter[str] = collections.Counter()
    at_wall: collections.Counter[str] = collections.Counter()
    duel: collections.Counter[str] = collections.Counter()
    previous: dict[str, str | None] = {}
    wall_rows = 0
    for i, r in enumerate(playing):
        bx, by = r["ball"][0], r["ball"][1]
        wall_ball = min(half_length_m - abs(bx), half_width_m - abs(by)) < AT_WALL_M
        wall_rows += wall_ball
        for name, o in r["ours"].items():
            skill, before = o["skill"], previous.get(name)
            if o["role"] == "active" and skill is not None:
                active_time[skill] += 1
                if wall_ball:
                    at_wall[skill] += 1
            if skill == "Unstick" and before not in (None, "Unstick"):
                unstick[_contact(r, name, field)] += 1
                unstick_from[f"{o['role']} {before}"] += 1
                x, y = r["robots"][name][:2]
                if o["role"] == "active" and math.hypot(bx - x, by - y) < NEAR_BALL_M:
                    duel[_next_touch(playing, i)] += 1
            previous[name] = skill
    total = sum(active_time.values())
    return {
        "goals": [_goal(rows, e) for e in events if e["event"] == "goal"],
        "shots": [
            {k: s[k] for k in ("team", "shot", "t", "speed", "on_target", "origin")} for s in shots
        ],
        "active_share": {k: round(v / total, 3) for k, v in active_time.most_common()},
        "unstick_starts": sum(unstick.values()),
        "unstick_near": dict(unstick.most_common()),
        "unstick_from": dict(unstick_from.most_common()),
        "ball_at_wall_s": round(wall_rows * ROW_PERIOD_S, 1),
        "active_at_wall_s": {k: round(v * ROW_PERIOD_S, 1) for k, v in at_wall.most_common()},
        "active_escapes_near_ball_next_touch": dict(duel.most_common()),
        "playing_s": round(len(playing) * ROW_PERIOD_S, 1),
    }


def _side(row: dict[str, Any], robot: str | None) -> str:
    if robot is None or robot not in row["robots"]:
        return "none"
    return "us" if _ours(row, robot) else "them"


def _next_touch(playing: Sequence[dict[str, Any]], i: int) -> str:
    """'<last toucher's side> -> <next toucher's side>' within NEXT_TOUCH_S of row i."""
    start = playing[i]
    before = start["last_touch"]
    after = "none"
    for r in playing[i + 1 :]:
        if r["t"] - start["t"] > NEXT_TOUCH_S:
            break
        if r["last_touch"] != before and r["last_touch"] is not None:
            after = _side(r, r["last_touch"])
            break
    return f"{_side(start, before)} -> {after}"


def _goal(rows: Sequence[dict[str, Any]], event: dict[str, Any]) -> dict[str, Any]:
    """A goal: who scored, who touched the ball last and since when, where its run began."""
    i = next((k for k, r in enumerate(rows) if r["t"] >= event["t"]), len(rows) - 1)
    toucher = rows[i]["last_touch"]
    k = i
    while k > 0 and rows[k - 1]["last_touch"] == toucher and rows[k - 1]["phase"] == "playing":
        k -= 1
    j = i
    while j > 0 and rows[j]["phase"] == "playing" and math.hypot(*rows[j]["ball"][2:]) > 0.15:
        j -= 1
    return {
        "team": event["team"], "t": event["t"], "last_touch": toucher,
        "touched_at": rows[k]["ball"][:2], "touched_t": rows[k]["t"],
        "run_from": rows[j]["ball"][:2],
    }  # fmt: skip


def _emit(record: object) -> None:
    sys.stdout.write(json.dumps(record) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m csfd.sim.play_record", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="play one fast match and record it")
    rec.add_argument("--opponents", default="zonal")
    rec.add_argument("--seed", type=int, default=1)
    rec.add_argument("--duration", type=positive_float, default=300.0)
    rec.add_argument("--out", type=Path, required=True)
    rec.add_argument("--config-dir", type=Path, default=default_config_dir())
    ana = sub.add_parser("analyse", help="the figures of a record, as one JSON object")
    ana.add_argument("record", type=Path)
    ana.add_argument("--config-dir", type=Path, default=default_config_dir())
    args = p.parse_args(argv)
    if args.command == "record":
        coro = record(args.config_dir, args.opponents, args.seed, args.duration, args.out)
        summary = fast_loop().run_until_complete(coro)
        _emit({k: summary.get(k) for k in SUMMARY_KEYS})
        return 0
    try:
        with args.record.open() as f:
            rows, events, shots, summary = read(f)
    except (OSError, ValueError) as e:
        sys.stderr.write(f"play_record: error: {args.record}: {e}\n")
        return 2
    field = load_config(args.config_dir, "alpha").field
    _emit({"summary": summary} | analyse(rows, events, shots, field))
    return 0


if __name__ == "__main__":
    sys.exit(main())
