"""The referee with self-placing teams (our daemons go to their kick-off positions), and the
decision each team hears on its referee key."""

from __future__ import annotations

import dataclasses

from csfd.model.geometry import Point, Pose2D
from csfd.model.referee import GamePhase, Side
from csfd.sim.match_config import RefereeConfig, Team
from csfd.sim.referee import (
    EventKind,
    Phase,
    RefereeState,
    kickoff_poses,
    referee_decision,
    referee_step,
    start_match,
    stop,
)
from csfd.sim.world import Body, WorldSnapshot
from tests.sim.common import BR, FIELD, MATCH, R

CFG: RefereeConfig = dataclasses.replace(MATCH.referee, half_s=30.0, prepare_max_s=5.0)
KICKOFF = MATCH.kickoff
DT = 0.1
US_POSES = kickoff_poses(KICKOFF, Team.US, kicking=True)


def ours(poses: tuple[Pose2D, ...], v_m_s: float = 0.0) -> tuple[Body, ...]:
    return tuple(Body(f"us-{i + 1}", p, R, Team.US.value, v_m_s) for i, p in enumerate(poses))


def step(state: RefereeState, t_s: float, robots: tuple[Body, ...]) -> RefereeState:
    snap = WorldSnapshot(robots, Point(0.0, 0.0), BR, t_s)
    return referee_step(state, snap, CFG, FIELD, KICKOFF)


def test_a_self_placing_team_is_waited_for_until_it_stands_at_its_poses() -> None:
    s = start_match(Team.US, 0.0, frozenset({Team.US}))
    assert s.phase is Phase.PREPARE
    away = ours(tuple(Pose2D(p.x_m + 1.0, p.y_m, 0.0) for p in US_POSES[:3]))
    for k in range(1, 20):
        s = step(s, k * DT, away)
        assert s.phase is Phase.PREPARE
    # Placed, but the kicker still rolls: not yet.
    rolling = (*ours(US_POSES[:3])[:2], dataclasses.replace(ours(US_POSES[:3])[2], v_m_s=0.3))
    s = step(s, 2.0, rolling)
    assert s.phase is Phase.PREPARE
    # Three robots (one is off the field) on three distinct poses, in any order, standing.
    swapped = ours((US_POSES[2], US_POSES[0], US_POSES[1]))
    s = step(s, 2.1, swapped)
    assert s.phase is Phase.KICKOFF
    assert [(e.kind, e.detail) for e in s.new_events] == [(EventKind.PLACED, "")]
    s = step(s, 2.1 + CFG.kickoff_wait_s + DT, swapped)
    assert s.phase is Phase.PLAYING


def test_two_robots_on_one_pose_are_not_both_placed() -> None:
    s = start_match(Team.US, 0.0, frozenset({Team.US}))
    s = step(s, 0.1, ours((US_POSES[1], Pose2D(US_POSES[1].x_m - 0.1, 0.0, 0.0))))
    assert s.phase is Phase.PREPARE


def test_the_kickoff_goes_on_after_the_longest_preparation_naming_who_was_late() -> None:
    s = start_match(Team.THEM, 0.0, frozenset({Team.US}))
    late = ours((Pose2D(0.0, 2.0, 0.0),))
    t = 0.0
    while s.phase is Phase.PREPARE:
        t = round(t + DT, 9)
        s = step(s, t, late)
        assert t <= CFG.prepare_max_s + DT
    assert s.phase is Phase.KICKOFF
    assert s.new_events[0].detail.startswith("not placed: us-1 (")
    assert t >= CFG.prepare_max_s


def test_without_self_placing_teams_the_kickoff_is_as_before() -> None:
    assert start_match(Team.US, 0.0).phase is Phase.KICKOFF


def test_each_team_hears_the_decision_from_its_own_side() -> None:
    s = start_match(Team.THEM, 0.0, frozenset({Team.US}))
    s = dataclasses.replace(s, score=dataclasses.replace(s.score, us=2, them=1))
    us, them = referee_decision(s, Team.US, KICKOFF), referee_decision(s, Team.THEM, KICKOFF)
    assert (us.phase, us.kickoff, us.score_us, us.score_them) == (
        GamePhase.KICKOFF_PREPARE, Side.THEM, 2, 1,
    )  # fmt: skip
    assert (them.phase, them.kickoff, them.score_us, them.score_them) == (
        GamePhase.KICKOFF_PREPARE, Side.US, 1, 2,
    )  # fmt: skip
    assert us.keep_out_of_circle
    assert not them.keep_out_of_circle
    assert us.kickoff_poses == kickoff_poses(KICKOFF, Team.US, kicking=False)
    assert them.kickoff_poses == kickoff_poses(KICKOFF, Team.THEM, kicking=True)


def test_the_phases_robots_hear() -> None:
    s = start_match(Team.US, 0.0, frozenset({Team.US}))
    s = step(s, 0.1, ours(US_POSES[:4]))
    assert referee_decision(s, Team.US, KICKOFF).phase is GamePhase.KICKOFF_PREPARE
    s = step(s, 0.1 + CFG.kickoff_wait_s + DT, ours(US_POSES[:4]))
    assert s.phase is Phase.PLAYING
    d = referee_decision(s, Team.US, KICKOFF)
    assert (d.phase, d.kickoff) == (GamePhase.READY, Side.US)  # the circle is still closed
    s = dataclasses.replace(s, circle_closed_to=None)
    d = referee_decision(s, Team.US, KICKOFF)
    assert (d.phase, d.kickoff) == (GamePhase.PLAYING, None)
    assert referee_decision(stop(s, 5.0), Team.US, KICKOFF).phase is GamePhase.STOPPED
    for phase, heard in (
        (Phase.GOAL, GamePhase.STOPPED),
        (Phase.DROPPED_BALL, GamePhase.STOPPED),
        (Phase.HALF_TIME, GamePhase.HALF_TIME),
        (Phase.FINISHED, GamePhase.FINISHED),
    ):
        d = referee_decision(dataclasses.replace(s, phase=phase), Team.US, KICKOFF)
        assert d.phase is heard


def test_a_robot_taken_off_the_field_is_not_waited_for() -> None:
    s = start_match(Team.US, 0.0, frozenset({Team.US}))
    parked = Body("us-4", Pose2D(-3.0, -(FIELD.half_width_m + 1.5), 0.0), R, Team.US.value)
    s = step(s, 0.1, (*ours(US_POSES[:3]), parked))
    assert s.phase is Phase.KICKOFF
    assert s.new_events[0].detail == ""
