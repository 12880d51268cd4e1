"""Opponent presets in scripted situations in the physical world."""

from __future__ import annotations

import math
import statistics

import pytest

from csfd.model.geometry import Point, Pose2D
from csfd.sim.match import build_world, robot_names, run_match
from csfd.sim.match_config import Team
from csfd.sim.opponents import OpponentTeam
from csfd.sim.referee import RefereeState
from csfd.sim.world import World
from tests.sim.common import FIELD, MATCH, PHYSICS, R, physics_world

HL, HW = FIELD.half_length_m, FIELD.half_width_m
# Their goalkeeper first, then the field players, in their half, facing our goal.
STARTS = (
    Pose2D(HL - 0.35, 0.0, math.pi),
    Pose2D(2.5, -1.5, math.pi),
    Pose2D(3.0, 0.5, math.pi),
    Pose2D(1.5, 1.8, math.pi),
)


def them(preset: str, seed: int = 7) -> tuple[World, OpponentTeam]:
    w = physics_world()
    p = MATCH.preset(preset)
    for name, pose in zip(robot_names(Team.THEM, len(STARTS)), STARTS, strict=True):
        w.add_robot(name, pose, team="them", v_max_m_s=p.v_max_m_s)
    return w, OpponentTeam(p, Team.THEM, FIELD, PHYSICS.kicker, PHYSICS.robot.decel_m_s2, seed)


def play(w: World, team: OpponentTeam, seconds: float, *, closed: bool = False) -> float:
    """Let `team` play for `seconds`; the fastest forward speed any of its robots reached."""
    assert w.physics is not None
    fastest = 0.0
    for _ in range(round(seconds / MATCH.control_period_s)):
        for name, cmd in team.commands(w.snapshot(), circle_closed=closed).items():
            w.set_command(name, cmd.v_m_s, cmd.omega_rad_s)
            if cmd.kick:
                w.kick(name)
        w.step(MATCH.control_period_s)
        fastest = max(fastest, *(w.physics.robot_velocity(b.name)[0] for b in w.robots()))
    return fastest


def distances_to_ball(w: World) -> dict[str, float]:
    return {b.name: b.pose.point.distance_to(w.ball) for b in w.robots()}


def test_swarm_sends_every_field_player_to_the_ball() -> None:
    w, team = them("swarm")
    w.ball = Point(-0.5, 0.8)
    start = distances_to_ball(w)
    play(w, team, 1.5)  # before the first of them reaches it
    assert w.ball == Point(-0.5, 0.8)
    now = distances_to_ball(w)
    for name in ("them-2", "them-3", "them-4"):  # 1.5 s at up to 1 m/s, turning first
        assert now[name] < start[name] - 0.7, name
    play(w, team, 2.0)
    assert w.ball.x_m < -2.0  # the first one there sent it on toward our goal


def test_the_goalkeeper_follows_the_ball_y_on_its_goal_line() -> None:
    w, team = them("swarm")
    for name in ("them-2", "them-3", "them-4"):
        w.remove_robot(name)
    limit = FIELD.goal_width_m / 2.0 - 0.25  # the keeper's target stays inside the posts
    for ball_y, expected_y in ((0.5, 0.5), (-0.3, -0.3), (2.0, limit), (-2.0, -limit)):
        w.ball = Point(1.0, ball_y)
        play(w, team, 3.0)
        keeper = w.robot("them-1").pose
        assert keeper.y_m == pytest.approx(expected_y, abs=0.08)
        assert keeper.x_m == pytest.approx(HL - 0.35, abs=0.2)


def test_swarm_alone_on_the_field_scores_in_our_goal() -> None:
    result = run_match(MATCH, FIELD, lambda s, r: {}, 60.0, seed=4, opponents="swarm", our_size=0)
    assert result.referee.score.them >= 1
    assert result.referee.score.us == 0
    assert all(g.scorer is not None and g.scorer.startswith("them-") for g in result.stats.goals)


def test_zonal_has_one_attacker_one_defender_between_ball_and_goal_and_a_shifting_midfielder() -> (
    None
):
    w, team = them("zonal")
    w.ball = Point(-0.5, 1.2)
    play(w, team, 4.0)
    near = sorted(distances_to_ball(w).items(), key=lambda kv: kv[1])
    attacker = near[0][0]
    assert near[0][1] < R + 0.35  # on the ball
    assert near[1][1] > 1.0  # and nobody else
    ball = w.ball
    field = [w.robot(n) for n in ("them-2", "them-3", "them-4") if n != attacker]
    goal = Point(HL, 0.0)

    def off_line(p: Point) -> float:  # distance from the line between the ball and their goal
        ux, uy = ball.x_m - goal.x_m, ball.y_m - goal.y_m
        n = math.hypot(ux, uy)
        return abs((p.x_m - goal.x_m) * uy - (p.y_m - goal.y_m) * ux) / n

    defender = min(field, key=lambda b: off_line(b.pose.point))
    midfielder = next(b for b in field if b is not defender)
    assert off_line(defender.pose.point) < 0.3
    assert defender.pose.x_m > ball.x_m + 1.0  # between the ball and their goal, near the goal
    assert HL - defender.pose.x_m < 1.8
    assert midfielder.pose.y_m > 0.2  # the zone shifted toward the ball's side ...
    w.ball = Point(ball.x_m, -1.2)
    play(w, team, 4.0)
    assert w.robot(midfielder.name).pose.y_m < -0.2  # ... and follows it to the other side


def test_reactive_is_faster_and_reacts_sooner_than_zonal() -> None:
    w, reactive = them("reactive")
    w.ball = Point(-3.5, -1.5)
    assert play(w, reactive, 4.0) > 1.8  # its robots reach 2 m/s ...
    w, zonal = them("zonal")
    w.ball = Point(-3.5, -1.5)
    assert play(w, zonal, 4.0) < MATCH.preset("zonal").v_max_m_s + 0.1  # ... zonal's 1.5 m/s

    def ages(team: OpponentTeam) -> list[float]:
        w = build_world(MATCH, FIELD, "none")
        out = []
        for _ in range(200):
            team.commands(w.snapshot(), circle_closed=False)
            out.append(team.last_reaction_s)
            w.step(MATCH.control_period_s)
        return out

    fast = ages(
        OpponentTeam(
            MATCH.preset("reactive"), Team.THEM, FIELD, PHYSICS.kicker, PHYSICS.robot.decel_m_s2, 3
        )
    )
    slow = ages(
        OpponentTeam(
            MATCH.preset("zonal"), Team.THEM, FIELD, PHYSICS.kicker, PHYSICS.robot.decel_m_s2, 3
        )
    )
    assert max(fast) <= MATCH.preset("reactive").reaction_delay_max_s + 1e-9
    assert max(slow) == pytest.approx(MATCH.preset("zonal").reaction_delay_max_s)
    assert statistics.mean(slow) > statistics.mean(fast) + 0.05


@pytest.mark.parametrize("preset", ["swarm", "zonal"])
def test_opponents_keep_out_of_the_centre_circle_at_our_kickoff(preset: str) -> None:
    keep_out = FIELD.centre_circle_radius_m + R
    closest: list[float] = []

    def watch(world: World, referee: RefereeState) -> RefereeState:
        if referee.circle_closed_to is Team.THEM and referee.playing:
            closest.append(
                min(math.hypot(b.pose.x_m, b.pose.y_m) for b in world.snapshot().team("them"))
            )
        return referee

    # Our robots never move: the kick-off is never taken, the circle stays closed to them
    # until the referee drops the ball (after 10 s).
    run_match(
        MATCH,
        FIELD,
        lambda s, r: {},
        30.0,
        seed=1,
        opponents=preset,
        first_kickoff=Team.US,
        on_cycle=watch,
    )
    assert len(closest) > 80
    assert min(closest) > keep_out - 0.02
    assert min(closest) < keep_out + 0.4  # they came right up to it


def test_none_puts_no_opponent_on_the_field() -> None:
    w = build_world(MATCH, FIELD, "none")
    assert w.snapshot().team("them") == ()
    assert [b.name for b in w.snapshot().team("us")] == list(robot_names(Team.US, MATCH.team_size))
