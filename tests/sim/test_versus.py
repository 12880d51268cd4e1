"""csfd vs csfd (`csfd match --fast --opponents csfd`, csfd.sim.versus): the other side's four
bodies driven by four more of our daemons, in a field frame of their own (ours turned by 180°).

One short in-process match carries the match's checks (the suite runs on two busy cores):
both teams' daemons take roles and drive, the other team's daemons know their teammates where
their bodies are and see our robots as opponents (both through their own frame), and a
scripted goal for each side is scored for that side and restarted with the conceding side's
kick-off. The derivation of the other team's configuration, the referee's word in its frame
and the referee box on two networks (each team its own key, its own side) are checked
without a match; the real-time `--opponents csfd` is one line and exit 2.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
from collections import Counter
from pathlib import Path

from csfd.clock import VirtualClock
from csfd.config import load_team
from csfd.model.geometry import Point, Pose2D
from csfd.model.referee import Side
from csfd.robot import CycleRecord, RecordSink
from csfd.sim.fast import FastMatch, FastOptions
from csfd.sim.host import MatchPlay
from csfd.sim.match_config import Team, load_match_config
from csfd.sim.percept_camera import PerceptCamera
from csfd.sim.referee import (
    EventKind,
    Phase,
    Score,
    kickoff_poses,
    referee_decision,
    start_match,
)
from csfd.sim.referee_link import RefereeBox
from csfd.sim.versus import mirror_pose, mirror_team, mirrored_decision
from teamnet.keys import referee_key
from teamnet.membus import MemoryNetwork
from teamnet.referee import RefereeReader
from tests.conftest import ETC, csfd_spawned

# The scripted shots and the bound against hangs as the fast match's tests have them.
from tests.sim.test_fast_match import MATCH_BOUND_S, SHOT_FROM_M, SHOT_SPEED_M_S, SHOT_Y_M

OURS = ("goalie", "alpha", "bravo", "charlie")
THEIRS = tuple(f"{r}-b" for r in OURS)
ROLES = {"goalkeeper", "active", "support", "strategic"}
# A robot the other team knows of (teammate's pose, opponent's disc) is where a body is if
# within this of it: localization, the obstacle fit and the link's age together.
KNOWN_WITHIN_M = 0.5


def _pose_close(a: Pose2D, b: Pose2D) -> bool:
    turn = math.remainder(a.theta_rad - b.theta_rad, math.tau)
    return a.point.distance_to(b.point) < 1e-9 and abs(turn) < 1e-9


def test_the_other_team_is_ours_with_its_own_names_and_the_other_colours() -> None:
    ours = load_team(ETC)
    theirs = mirror_team(ours)
    assert tuple(theirs) == THEIRS
    for (name, c), (their_name, t) in zip(ours.items(), theirs.items(), strict=True):
        assert t.robot.name == their_name == f"{name}-b"
        assert t.team.name == f"{c.team.name}-b"
        assert t.team.members == THEIRS
        assert {c.vision.opponent_goal, t.vision.opponent_goal} == {"yellow", "blue"}
        assert {c.vision.team_marker, t.vision.team_marker} == {"cyan", "magenta"}
        assert t.robot.sim_start == c.robot.sim_start  # in its own frame
        assert t.field == c.field
        assert t.behaviour == c.behaviour


def test_the_other_team_hears_its_kickoff_poses_in_its_own_frame() -> None:
    kickoff = load_match_config(ETC).kickoff
    p = Pose2D(1.2, -0.4, 0.3)
    assert _pose_close(mirror_pose(mirror_pose(p)), p)
    assert _pose_close(mirror_pose(p), Pose2D(-1.2, 0.4, 0.3 - math.pi))
    for kicking in Team:
        state = start_match(kicking, 0.0, frozenset(Team))
        heard = mirrored_decision(referee_decision(state, Team.THEM, kickoff))
        # Their poses in their frame are ours in ours: they kick off where we would.
        ours = kickoff_poses(kickoff, Team.US, kicking=kicking is Team.THEM)
        assert len(heard.kickoff_poses) == len(ours)
        assert all(_pose_close(a, b) for a, b in zip(heard.kickoff_poses, ours, strict=True))


async def test_the_referee_box_tells_each_team_from_its_side_on_its_own_network() -> None:
    """Two teams, each on a network of its own (as in csfd vs csfd): each hears only its
    referee key, whose kick-off it is from its side, its own score first, and its kick-off
    poses in its own frame."""
    kickoff = load_match_config(ETC).kickoff
    clock = VirtualClock(autojump=True)
    ours, theirs = MemoryNetwork(clock, 1), MemoryNetwork(clock, 2)
    box_bus, their_box_bus = ours.bus(4096), theirs.bus(4096)
    listeners = {"csf": ours.bus(4096), "csf-b": theirs.bus(4096)}
    for bus in (box_bus, their_box_bus, *listeners.values()):
        await bus.open()
    queues = {team: bus.subscribe("csf/**", 16, True) for team, bus in listeners.items()}
    box = RefereeBox(box_bus, {"csf": Team.US, "csf-b": Team.THEM}, kickoff,
                     buses={"csf-b": their_box_bus}, mirrored=("csf-b",))  # fmt: skip
    state = dataclasses.replace(start_match(Team.US, 0.0, frozenset(Team)), score=Score(2, 1))
    box.offer(state, clock.now_s())
    await clock.sleep_until(clock.now_s() + 1.0)  # past the link's latency
    heard = {}
    for team, queue in queues.items():
        reader = RefereeReader(team)
        items = queue.take()
        assert [key for key, _, _ in items] == [referee_key(team)]
        assert all(reader.receive(*item) is not None for item in items)
        latest = reader.latest(clock.now_s())
        assert latest is not None
        heard[team] = latest.decision
    assert heard["csf"].kickoff is Side.US
    assert heard["csf-b"].kickoff is Side.THEM
    assert (heard["csf"].score_us, heard["csf"].score_them) == (2, 1)
    assert (heard["csf-b"].score_us, heard["csf-b"].score_them) == (1, 2)
    ours_poses = kickoff_poses(kickoff, Team.US, kicking=True)
    their_poses = kickoff_poses(kickoff, Team.US, kicking=False)  # in its frame as ours in ours
    assert heard["csf"].kickoff_poses == ours_poses
    assert all(
        _pose_close(a, b) for a, b in zip(heard["csf-b"].kickoff_poses, their_poses, strict=True)
    )


class VersusScript:
    """Once play has run `first_after_s`, the ball is put rolling into their goal (+x); once
    play has run `second_after_s`, into ours (−x). Every step while play is on: each team's
    roles (from its daemons), and how the other team's last world models place their
    teammates and opponents against the bodies. Once the kick-off after the second goal is
    taken, the match is stopped (what follows would only cost time)."""

    def __init__(self, match: FastMatch, first_after_s: float, second_after_s: float) -> None:
        self.match = match
        self.shots: list[tuple[Team, float]] = []  # (for whom, world time)
        self.after = (first_after_s, second_after_s)
        self.role_sets: dict[str, Counter[bool]] = {"us": Counter(), "them": Counter()}
        self.records: dict[str, CycleRecord] = {}
        self.teammates_known = Counter[bool]()
        self.opponents_near: Counter[str] = Counter()
        for name in THEIRS:
            match.daemons[name].robot.record = self._keep(name)

    def _keep(self, name: str) -> RecordSink:
        def sink(record: CycleRecord) -> None:
            self.records[name] = record

        return sink

    def _shoot(self, play: MatchPlay, sign: float, team: Team) -> None:
        world, physics = play.world, play.world.physics
        assert physics is not None
        self.shots.append((team, world.time_s))
        world.ball = Point(sign * (play.geometry.half_length_m - SHOT_FROM_M), SHOT_Y_M)
        physics.ball.velocity = (sign * SHOT_SPEED_M_S, 0.0)

    def __call__(self, play: MatchPlay) -> None:
        ref = play.referee
        if ref is None or ref.phase is not Phase.PLAYING:
            return
        if len(self.shots) == 2:
            goals = [
                e for e in ref.events if e.kind is EventKind.GOAL and e.t_s >= self.shots[1][1]
            ]
            if goals and any(
                e.kind is EventKind.KICKOFF and e.t_s > goals[0].t_s for e in ref.events
            ):
                self.match.stop.set()
        if len(self.shots) < 2 and ref.played_s >= self.after[len(self.shots)]:
            if not self.shots:
                self._shoot(play, 1.0, Team.US)
            else:
                self._shoot(play, -1.0, Team.THEM)
        for side, names in (("us", OURS), ("them", THEIRS)):
            roles = [self.match.daemons[r].robot.last.role for r in names]
            self.role_sets[side][sorted(map(str, roles)) == sorted(ROLES)] += 1
        bodies = {b.name: b.pose.point for b in play.world.robots()}
        for record in self.records.values():
            model = record.model
            if model is None:
                continue
            for mate in model.teammates:
                seen = mirror_pose(mate.pose.pose).point  # their frame -> the world's
                self.teammates_known[seen.distance_to(bodies[mate.name]) < KNOWN_WITHIN_M] += 1
            for o in model.opponents:
                if o.teammate is not None:
                    continue
                seen = mirror_pose(Pose2D(o.position.x_m, o.position.y_m, 0.0)).point
                near = min(bodies, key=lambda n: seen.distance_to(bodies[n]))
                if seen.distance_to(bodies[near]) < KNOWN_WITHIN_M:
                    self.opponents_near["us" if near in OURS else "them"] += 1


async def test_csfd_against_csfd_both_teams_play_and_each_goal_counts_for_its_side() -> None:
    match = FastMatch(FastOptions(ETC, opponents="csfd", duration_s=6.0, seed=3))
    script = VersusScript(match, first_after_s=1.0, second_after_s=2.0)
    match.on_step = script
    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await match.run()
    assert match.stop.is_set()  # by the script, after the last kick-off
    assert summary["opponents"] == "csfd"
    # Both teams' daemons ran, took roles and drove their bodies.
    assert set(summary["robots"]) == set(OURS)
    assert set(summary["opponent_robots"]) == set(THEIRS)
    for side in ("robots", "opponent_robots"):
        robots = summary[side]
        assert all(r["exit_code"] == 0 for r in robots.values())
        assert all(set(r["roles_s"]) <= ROLES and r["roles_s"] for r in robots.values())
        assert sum(r["distance_m"] for r in robots.values()) > 1.0
        # One goalkeeper a team, the one who is its roster's first.
        keepers = [n for n, r in robots.items() if "goalkeeper" in r["roles_s"]]
        assert keepers == [next(iter(robots))]
    # Within each team the four roles are a permutation (bar a short handover).
    for side, counts in script.role_sets.items():
        assert counts[True] >= 0.9 * sum(counts.values()), (side, counts)
    # The other team's daemons place their teammates where the bodies are (their frame
    # turned back into the world's), and the players they see as opponents are ours.
    assert script.teammates_known[True] >= 0.9 * script.teammates_known.total()
    assert script.opponents_near["us"] > 0
    assert script.opponents_near["them"] <= 0.1 * script.opponents_near.total()
    # Each scripted goal counts for its side, and the side that conceded kicks off.
    ref = match.play.referee
    assert ref is not None
    assert [team for team, _ in script.shots] == [Team.US, Team.THEM]
    for team, shot_s in script.shots:
        goal = next(e for e in ref.events if e.kind is EventKind.GOAL and e.t_s >= shot_s)
        assert goal.team is team
        assert goal.t_s - shot_s < 1.0
        after = [e for e in ref.events if e.t_s > goal.t_s]
        assert after[0].kind is EventKind.KICKOFF_POSITIONS
        assert after[0].team is team.other
        assert any(e.kind is EventKind.KICKOFF and e.team is team.other for e in after)
    # Each side placed itself in time for every kick-off (the referee did not go on
    # without it): the other side drove to the poses it heard, in its own frame.
    placed = [e for e in ref.events if e.kind is EventKind.PLACED]
    assert len(placed) >= 3
    assert all("not placed" not in e.detail for e in placed), placed
    assert summary["score"]["us"] >= 1
    assert summary["score"]["them"] >= 1
    assert {"us", "them"} <= {g["team"] for g in summary["goals"]}
    _their_camera_sees_our_goal_to_attack_and_our_robots_as_opponents(match)


def _their_camera_sees_our_goal_to_attack_and_our_robots_as_opponents(match: FastMatch) -> None:
    """After the match, in its world: one of the other side's robots facing our goal (−x),
    one of ours and one of its teammates before it. Its camera (the daemon's own, as built)
    reports the goal it attacks, our robot as "them" and its teammate as "us"."""
    world = match.play.world
    me = Pose2D(-0.5, 0.0, math.pi)
    world.set_robot_pose("alpha-b", me)
    world.set_robot_pose("alpha", Pose2D(-1.5, 0.45, 0.0))
    world.set_robot_pose("bravo-b", Pose2D(-1.5, -0.45, 0.0))
    components = match.daemons["alpha-b"].daemon.components
    camera = next(c for c in components if isinstance(c, PerceptCamera))
    snap = world.snapshot()
    seen = camera.model.percepts(snap, "alpha-b", camera=camera.camera, frame_index=0, stamp_s=0.0)
    assert [g.kind for g in seen.goals] == ["opponent_goal"]
    marked: dict[str, str | None] = {}
    for robot in seen.robots:
        assert robot.position is not None
        at = me.to_field(robot.position)
        nearest = min(snap.robots, key=lambda b: b.pose.point.distance_to(at))
        marked[nearest.name] = robot.team
    assert marked.get("alpha") == "them", marked
    assert marked.get("bravo-b") == "us", marked


async def test_a_real_time_match_against_csfd_is_refused_with_one_line(tmp_path: Path) -> None:
    async with csfd_spawned(
        "match", "--config-dir", str(ETC), "--opponents", "csfd", "--out", str(tmp_path)
    ) as proc:  # fmt: skip
        async with asyncio.timeout(MATCH_BOUND_S):
            out, err = await proc.communicate()
    assert proc.returncode == 2
    lines = err.decode().strip().splitlines()
    assert len(lines) == 1, lines
    assert "--fast" in lines[0], lines
    assert not out.strip()
