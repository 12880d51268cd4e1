"""`csfd match --fast`: the four daemons and the match on one virtual clock (csfd.sim.fast).

In-process: a short match against zonal in which our daemons drive, the ball moves, a goal is
scripted (the ball put rolling into their goal once play is on) and the referee restarts
after it; and one in which the daemons hear the referee on the in-memory bus and drive to
their kick-off poses themselves (the world never moves them by hand). As processes: two
`--fast --seed 5` matches at once (they must not collide) give the same score, goals and
per-robot figures; `csfd bench match` prints its JSON.
Simulated durations are kept short: the suite runs on two busy cores.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import math
import os
import signal
from pathlib import Path
from typing import Any

from csfd.model.geometry import Point, Pose2D
from csfd.sim.fast import FastMatch, FastOptions, play_fast
from csfd.sim.host import MatchPlay
from csfd.sim.match_config import Team
from csfd.sim.referee import EventKind, Phase, kickoff_poses
from tests.conftest import ETC, csfd_spawned

ROBOTS = {"goalie", "alpha", "bravo", "charlie"}
# Bounds against hangs, not time limits: a 60 s fast match takes ~30 s of wall time on an
# idle 2-core machine, several times that on a loaded one.
MATCH_BOUND_S = 1200.0
# The scripted shot: from this far before their goal line and this far beside the middle
# (past their goalkeeper, who stands in front of the goal's middle), straight in.
SHOT_FROM_M = 0.15
SHOT_Y_M = 0.3
SHOT_SPEED_M_S = 1.0
# Farther than a robot drives in one 10 ms step of the world (about 1 m/s at most): a move by
# the referee's hands, not by the robot's wheels.
PLACED_BY_HAND_M = 0.1


class ScriptedGoal:
    """Once play has run `after_s`, the ball is put rolling into their goal (at +x); then the
    ball's positions after the restart are recorded."""

    def __init__(self, after_s: float) -> None:
        self.after_s = after_s
        self.shot_at_s: float | None = None  # world time of the shot
        self.after_restart: list[Point] = []

    @property
    def shot_time(self) -> float:
        return math.inf if self.shot_at_s is None else self.shot_at_s

    def __call__(self, play: MatchPlay) -> None:
        ref = play.referee
        if ref is None:
            return
        if self.shot_at_s is None and ref.phase is Phase.PLAYING and ref.played_s >= self.after_s:
            world, physics = play.world, play.world.physics
            assert physics is not None
            self.shot_at_s = world.time_s
            world.ball = Point(play.geometry.half_length_m - SHOT_FROM_M, SHOT_Y_M)
            physics.ball.velocity = (SHOT_SPEED_M_S, 0.0)
        goals = [e for e in ref.events if e.kind is EventKind.GOAL and e.t_s >= self.shot_time]
        restarted = goals and any(
            e.kind is EventKind.KICKOFF and e.t_s > goals[0].t_s for e in ref.events
        )
        if restarted and ref.phase is Phase.PLAYING:
            self.after_restart.append(play.world.ball)


async def test_the_daemons_play_and_the_referee_restarts_after_a_goal() -> None:
    match = FastMatch(FastOptions(ETC, opponents="zonal", duration_s=16.0, seed=2))
    script = ScriptedGoal(after_s=3.0)
    match.on_step = script
    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await match.run()
    assert summary["finished"]
    assert summary["duration_s"] >= 16.0
    events = match.play.referee.events if match.play.referee is not None else ()
    assert script.shot_at_s is not None
    # The first goal after the shot is ours (it went in at once: nobody stood in its way).
    goal = next(e for e in events if e.kind is EventKind.GOAL and e.t_s >= script.shot_at_s)
    assert goal.team is Team.US
    assert goal.t_s - script.shot_at_s < 1.0
    assert summary["score"]["us"] >= 1
    assert "us" in [g["team"] for g in summary["goals"]]
    after = [e for e in events if e.t_s > goal.t_s]
    assert after[0].kind is EventKind.KICKOFF_POSITIONS
    assert after[0].team is Team.THEM  # who conceded
    assert any(e.kind is EventKind.KICKOFF for e in after)
    # Play went on after the restart: the ball left the centre spot (their kick-off).
    assert script.after_restart
    assert max(p.distance_to(Point(0.0, 0.0)) for p in script.after_restart) > 0.1
    robots = summary["robots"]
    assert set(robots) == ROBOTS
    assert all(r["exit_code"] == 0 for r in robots.values())
    assert all(r["roles_s"] for r in robots.values())  # every daemon took a role
    assert sum(r["distance_m"] for r in robots.values()) > 1.0  # their Pioneers drove them
    assert all(r["cycles"] > 100 for r in robots.values())  # 10 Hz over the match
    assert summary["speedup"] > 0.0
    assert summary["match_cpu_s"] > 0.0
    assert summary["cpu_speedup"] > 0.0
    costs = summary["costs"]
    assert costs["robot_cycles"] == sum(r["cycles"] for r in robots.values())
    assert {"localization", "coordination", "planner", "teamnet"} <= set(costs["stages_ms"])


async def test_sigint_ends_a_fast_match_early_with_its_summary() -> None:
    """Ctrl-C: the process's SIGINT, sent once play has run 2 s of a 10-minute match."""
    sent: list[float] = []

    def ctrl_c(play: MatchPlay) -> None:
        if not sent and play.referee is not None and play.referee.played_s >= 2.0:
            sent.append(play.referee.played_s)
            os.kill(os.getpid(), signal.SIGINT)

    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await play_fast(FastOptions(ETC, duration_s=600.0, seed=3), on_step=ctrl_c)
    assert sent
    assert not summary["finished"]
    assert 2.0 <= summary["duration_s"] < 10.0
    assert all(r["exit_code"] == 0 for r in summary["robots"].values())
    assert set(summary["robots"]) == ROBOTS


def _same_match(summary: dict[str, Any]) -> dict[str, Any]:
    """What the seed decides: the score, the goals, the statistics, each robot's way."""
    return {
        "score": summary["score"],
        "goals": summary["goals"],
        "possession_share": summary["possession_share"],
        "shots": summary["shots"],
        "ball_distance_m": summary["ball_distance_m"],
        "robots": {
            name: {"distance_m": r["distance_m"], "roles_s": r["roles_s"], "cycles": r["cycles"]}
            for name, r in summary["robots"].items()
        },
        "opponent_distance_m": summary["opponent_distance_m"],
    }


async def _fast_summary(*args: str) -> tuple[int, dict[str, Any], str]:
    async with csfd_spawned(
        "match", "--fast", "--config-dir", str(ETC), "--json", *args, grace_s=30.0
    ) as proc:  # fmt: skip
        async with asyncio.timeout(MATCH_BOUND_S):
            out, err = await proc.communicate()
    assert proc.returncode is not None
    lines = out.decode().strip().splitlines()
    assert lines, err.decode()
    return proc.returncode, json.loads(lines[-1]), err.decode()


async def test_two_fast_matches_at_once_with_one_seed_play_the_same_match() -> None:
    first, second = await asyncio.gather(
        _fast_summary("--seed", "5", "--duration", "30"),
        _fast_summary("--seed", "5", "--duration", "30"),
    )
    for code, summary, err in (first, second):
        assert code == 0, err
        assert summary["finished"]
        assert summary["mode"] == "fast"
        assert set(summary["robots"]) == ROBOTS
    assert first[1]["ball_distance_m"] > 0.0
    assert _same_match(first[1]) == _same_match(second[1])


async def test_bench_match_prints_its_figures_as_json(tmp_path: Path) -> None:
    async with csfd_spawned(
        "bench", "match", "--config-dir", str(ETC), "--duration", "8", "--json",
        grace_s=30.0,
    ) as proc:  # fmt: skip
        async with asyncio.timeout(MATCH_BOUND_S):
            out, err = await proc.communicate()
    assert proc.returncode == 0, err.decode()
    figures = json.loads(out.decode().strip().splitlines()[-1])
    assert figures["speedup"] > 0.0
    assert figures["cpu_speedup"] > 0.0
    assert figures["baseline_cpu_speedup"] > 0.0
    assert figures["matches"] == 1
    assert figures["duration_s"] == 8.0
    assert {"localization", "coordination", "planner", "teamnet"} <= set(figures["stages_ms"])
    assert "device_simulators" in figures["components_ms"]
    assert figures["world_ms"] > 0.0
    for side in ("presets", "baseline"):
        zonal = figures[side]["zonal"]
        for key in ("for", "against", "wins", "draws", "losses", "possession_share"):
            assert key in zonal
        assert zonal["wins"] + zonal["draws"] + zonal["losses"] == 1
        assert set(zonal["shots"]) == {"us", "them"}
        assert set(zonal["shots_on_target"]) == {"us", "them"}
    for key in ("commit", "seed", "config_digest", "load_avg", "baseline_mode"):
        assert key in figures


class KickoffWatch:
    """Every step: what our daemons hear of the referee, how far each of our robots moved
    since the last step (by the world's truth), and where they stand when the first
    kick-off's play starts."""

    def __init__(self, match: FastMatch) -> None:
        self.match = match
        self.heard: dict[str, set[str]] = {r: set() for r in match.robots}
        self.last: dict[str, Pose2D] = {}
        self.largest_step_m = 0.0
        self.at_play: dict[str, Pose2D] | None = None

    def __call__(self, play: MatchPlay) -> None:
        for r, d in self.match.daemons.items():
            phase = d.robot.status()["referee"]["phase"]
            if phase is not None:
                self.heard[r].add(phase)
        ours = {b.name: b.pose for b in play.world.snapshot().team(Team.US.value)}
        for name, pose in ours.items():
            if (before := self.last.get(name)) is not None:
                step = before.point.distance_to(pose.point)
                self.largest_step_m = max(self.largest_step_m, step)
        self.last = ours
        ref = play.referee
        if self.at_play is None and ref is not None and ref.phase is Phase.PLAYING:
            self.at_play = ours


async def test_the_daemons_hear_the_referee_and_place_themselves_for_the_kickoff() -> None:
    match = FastMatch(FastOptions(ETC, opponents="zonal", duration_s=4.0, seed=4))
    watch = KickoffWatch(match)
    match.on_step = watch
    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await match.run()
    assert summary["finished"]
    assert all(r["exit_code"] == 0 for r in summary["robots"].values())
    # Every daemon heard the referee over its team link (its control status' referee phase):
    # the kick-off's preparation, the whistle (READY: the localizer's kick-off hint), play,
    # the half-time break.
    for heard in watch.heard.values():
        assert {"kickoff_prepare", "ready", "playing", "half_time"} <= heard, heard
    # The world never carried one of ours: every move was its wheels'.
    assert watch.largest_step_m < PLACED_BY_HAND_M
    ref = match.play.referee
    assert ref is not None
    positions = next(e for e in ref.events if e.kind is EventKind.KICKOFF_POSITIONS)
    placed = next(e for e in ref.events if e.kind is EventKind.PLACED)
    assert positions.team is not None
    assert "not placed" not in placed.detail  # placed, not the prepare time limit
    assert placed.t_s - positions.t_s < match.match.referee.prepare_max_s
    # When play started, each kick-off pose of ours had one of our robots on it (a robot to
    # a pose, as the referee counts), by the world's truth.
    poses = kickoff_poses(match.match.kickoff, Team.US, kicking=positions.team is Team.US)
    assert watch.at_play is not None
    placed_m = match.match.referee.placed_m
    standing = list(watch.at_play.values())
    assert any(
        all(p.point.distance_to(s.point) <= placed_m for p, s in zip(poses, order, strict=False))
        for order in itertools.permutations(standing)
    ), (poses, standing)
