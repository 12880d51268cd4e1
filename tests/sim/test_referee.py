"""The referee: kick-off, goals, dropped balls, halves and the final whistle, STOP / START."""

from __future__ import annotations

import dataclasses
import math

import msgpack
import pytest

from csfd.model.geometry import Point, Pose2D
from csfd.sim.match import run_match
from csfd.sim.match_config import RefereeConfig, Team
from csfd.sim.opponents import Command
from csfd.sim.referee import (
    EventKind,
    Phase,
    RefereeState,
    kickoff_poses,
    referee_step,
    start,
    start_match,
    stop,
)
from csfd.sim.world import Body, World, WorldSnapshot
from tests.sim.common import BR, FIELD, MATCH, R

CFG: RefereeConfig = dataclasses.replace(MATCH.referee, half_s=30.0)
HL = FIELD.half_length_m
DT = 0.1


def snap(t_s: float, ball: Point, robots: tuple[Body, ...] = ()) -> WorldSnapshot:
    return WorldSnapshot(robots, ball, BR, t_s)


class Match:
    """A referee fed with hand-made snapshots on a 0.1 s clock."""

    def __init__(self, first: Team = Team.US, config: RefereeConfig = CFG) -> None:
        self.t = 0.0
        self.config = config
        self.state = start_match(first, 0.0)
        self.seen: list[EventKind] = [e.kind for e in self.state.new_events]

    def run(self, seconds: float, ball: Point, robots: tuple[Body, ...] = ()) -> RefereeState:
        """`seconds` of snapshots with the ball and the robots where given."""
        for _ in range(round(seconds / DT)):
            self.t = round(self.t + DT, 9)
            self.state = referee_step(self.state, snap(self.t, ball, robots), self.config, FIELD)
            self.seen += [e.kind for e in self.state.new_events]
        return self.state

    def phase(self) -> Phase:
        return self.state.phase

    def closed_to(self) -> Team | None:
        return self.state.circle_closed_to

    def keep_playing(self, seconds: float) -> None:
        """`seconds` with the ball moved every second (never stuck)."""
        for k in range(round(seconds)):
            self.run(1.0, Point(-1.0 + 0.5 * (k % 5), 0.4))

    def play(self) -> None:
        """Past the kick-off wait, the kick-off taken."""
        self.run(self.config.kickoff_wait_s + DT, Point(0.0, 0.0))
        assert self.state.phase is Phase.PLAYING
        self.run(DT, Point(0.3, 0.0))


def test_the_kickoff_waits_then_plays_and_the_circle_opens_once_the_ball_moved() -> None:
    m = Match(Team.THEM)
    assert m.phase() is Phase.KICKOFF
    assert m.closed_to() is Team.US  # THEM kick off: we keep out of the circle
    m.run(CFG.kickoff_wait_s - DT, Point(0.0, 0.0))
    assert m.phase() is Phase.KICKOFF
    m.run(2 * DT, Point(0.0, 0.0))
    assert m.phase() is Phase.PLAYING
    assert m.closed_to() is Team.US  # still closed: the kick-off is not taken
    m.run(1.0, Point(0.0, 0.0))
    assert m.closed_to() is Team.US
    m.run(DT, Point(-0.2, 0.1))
    assert m.closed_to() is None
    assert m.seen == [
        EventKind.KICKOFF_POSITIONS,
        EventKind.KICKOFF,
        EventKind.KICKOFF_TAKEN,
    ]


def test_kickoff_poses_keep_the_defenders_out_of_the_circle_and_mirror_for_them() -> None:
    us = kickoff_poses(MATCH.kickoff, Team.US, kicking=True)
    them = kickoff_poses(MATCH.kickoff, Team.THEM, kicking=False)
    assert all(p.x_m < 0.0 for p in us)
    assert all(p.x_m > 0.0 for p in them)
    limit = FIELD.centre_circle_radius_m + R
    assert all(math.hypot(p.x_m, p.y_m) >= limit for p in them)
    assert all(math.cos(p.theta_rad) < -0.99 for p in them)  # facing our goal


@pytest.mark.parametrize(
    ("ball", "scorer"),
    [(Point(HL + BR + 0.01, 0.5), Team.US), (Point(-HL - BR - 0.01, -0.9), Team.THEM)],
)
def test_a_goal_is_the_whole_ball_over_the_line_between_the_posts(
    ball: Point, scorer: Team
) -> None:
    m = Match()
    m.play()
    half_over = Point(math.copysign(HL + BR - 0.01, ball.x_m), ball.y_m)
    m.run(1.0, half_over)
    assert m.phase() is Phase.PLAYING  # part of the ball is still on the line
    m.run(DT, ball)
    assert m.phase() is Phase.GOAL
    goal = m.state.new_events[0]
    assert (goal.kind, goal.team, goal.t_s) == (EventKind.GOAL, scorer, m.t)
    assert m.state.score.us == (scorer is Team.US)
    assert m.state.score.them == (scorer is Team.THEM)
    # After the pause the team that conceded kicks off from the centre.
    m.run(CFG.goal_pause_s, Point(0.0, 0.0))
    assert m.phase() is Phase.KICKOFF
    assert m.state.kickoff_team is scorer.other
    assert m.closed_to() is scorer
    assert m.state.new_events[0].kind is EventKind.KICKOFF_POSITIONS


def test_a_ball_beside_the_goal_behind_the_line_is_no_goal() -> None:
    m = Match()
    m.play()
    m.run(1.0, Point(HL + BR + 0.05, FIELD.goal_width_m / 2.0 + 0.01))
    assert m.phase() is Phase.PLAYING


def test_a_ball_nobody_moves_for_ten_seconds_is_dropped() -> None:
    m = Match()
    m.play()
    ball = Point(2.0, 2.2)  # at the wall, out of everyone's reach
    m.run(DT, ball)
    still_since = m.state.played_s
    m.run(CFG.stuck_s - 0.6, ball)
    assert m.phase() is Phase.PLAYING
    m.run(0.3, Point(2.0 + CFG.stuck_move_m / 2, 2.2))  # nudged, but not moved
    assert m.phase() is Phase.PLAYING
    m.run(0.5, ball)
    assert m.phase() is Phase.DROPPED_BALL
    drop = m.state.events[-1]
    assert drop.kind is EventKind.DROPPED_BALL
    assert "not moved" in drop.detail
    assert m.state.played_s == pytest.approx(still_since + CFG.stuck_s)
    assert drop.spot == Point(HL / 2.0, FIELD.half_width_m / 2.0)  # the nearest neutral spot
    m.run(CFG.drop_pause_s, drop.spot)
    assert m.phase() is Phase.PLAYING
    assert m.seen[-1] is EventKind.RESUME


def test_moving_the_ball_restarts_the_stuck_clock() -> None:
    m = Match()
    m.play()
    for k in range(4):
        m.run(CFG.stuck_s * 0.6, Point(-1.0 + 0.5 * k, 0.0))
    assert m.phase() is Phase.PLAYING
    assert EventKind.DROPPED_BALL not in m.seen
    m.run(CFG.stuck_s * 0.6, Point(0.5, 0.0))  # where it was: 12 s without a move
    assert m.seen.count(EventKind.DROPPED_BALL) == 1


def test_a_ball_pinned_between_two_robots_is_dropped_away_from_them() -> None:
    m = Match()
    m.play()
    ball = Point(1.9, 1.2)
    pinning = (
        Body("us-2", Pose2D(ball.x_m - R - BR, ball.y_m, 0.0), R, "us"),
        Body("them-2", Pose2D(ball.x_m + R + BR + 0.01, ball.y_m, math.pi), R, "them"),
    )
    m.run(CFG.pinned_s - 0.5, ball, pinning)
    assert m.phase() is Phase.PLAYING
    m.run(0.6, ball, pinning)
    assert m.phase() is Phase.DROPPED_BALL
    drop = m.state.events[-1]
    assert "pinned" in drop.detail
    assert drop.spot is not None
    for body in pinning:  # the nearest spot (2.25, 1.25) is taken: the next one
        assert body.pose.point.distance_to(drop.spot) - R - BR >= CFG.drop_clearance_m


def test_halves_then_the_final_whistle_on_playing_time() -> None:
    m = Match(Team.THEM)
    m.play()
    m.keep_playing(CFG.half_s - 1.0)
    m.run(CFG.half_s - m.state.played_s - DT, Point(1.0, 1.0))
    assert m.phase() is Phase.PLAYING
    m.run(DT, Point(1.0, 1.0))
    assert m.phase() is Phase.HALF_TIME
    assert m.state.half_clock_s == pytest.approx(CFG.half_s)
    m.run(CFG.half_time_s, Point(0.0, 0.0))
    assert (m.state.phase, m.state.half) == (Phase.KICKOFF, 2)
    assert m.state.kickoff_team is Team.US  # the team that did not kick off the first half
    m.play()
    m.keep_playing(CFG.half_s)
    assert m.phase() is Phase.FINISHED
    assert m.state.played_s == pytest.approx(2 * CFG.half_s)
    assert m.seen.count(EventKind.HALF_TIME) == 1
    assert m.seen[-1] is EventKind.FINAL_WHISTLE
    # Pauses do not count: the world clock ran longer than the playing time.
    assert m.t > m.state.played_s + CFG.half_time_s + 2 * CFG.kickoff_wait_s - 1e-6
    m.run(5.0, Point(HL + 0.5, 0.0))  # a ball in the goal after the whistle counts for nothing
    assert m.state.score.us == 0


def test_stop_freezes_the_clocks_and_start_resumes_the_phase() -> None:
    m = Match()
    m.play()
    m.run(2.0, Point(0.5, 0.5))
    played = m.state.played_s
    m.state = stop(m.state, m.t)
    assert m.phase() is Phase.STOPPED
    m.run(3 * CFG.stuck_s, Point(0.5, 0.5))  # neither the half clock nor the stuck clock runs
    assert m.phase() is Phase.STOPPED
    assert m.state.played_s == played
    assert stop(m.state, m.t).new_events == ()  # a second STOP changes nothing
    m.state = start(m.state, m.t)
    assert m.phase() is Phase.PLAYING
    m.run(CFG.stuck_s - 2.5, Point(0.5, 0.5))  # still 2 s before STOP, 7.5 s after
    assert m.phase() is Phase.PLAYING
    assert [e.kind for e in m.state.events][-2:] == [EventKind.STOP, EventKind.START]


# -- the referee in the world ------------------------------------------------------------------


def drive_at_their_goal(snapshot: WorldSnapshot, _referee: RefereeState) -> dict[str, Command]:
    """Our kicker (us-2) drives straight ahead from its kick-off spot, through the centre
    spot and on into their goal; everybody else stands."""
    return {"us-2": Command(0.8, 0.0)}


def test_a_scripted_goal_in_the_world_and_the_restart() -> None:
    result = run_match(
        MATCH,
        FIELD,
        drive_at_their_goal,
        20.0,
        seed=1,
        opponents="none",
        first_kickoff=Team.US,
        trace_every=1,
    )
    goals = [e for e in result.referee.events if e.kind is EventKind.GOAL]
    assert goals
    first = goals[0]
    assert first.team is Team.US
    assert result.stats.goals[0].scorer == "us-2"
    assert not result.stats.goals[0].own_goal
    after = [e for e in result.referee.events if e.t_s > first.t_s]
    assert after[0].kind is EventKind.KICKOFF_POSITIONS
    assert after[0].team is Team.THEM  # the team that conceded kicks off
    # The ball was put back on the centre spot for it.
    restart = next(s for s in result.trace if s.t_s > after[0].t_s)
    assert restart.ball.distance_to(Point(0.0, 0.0)) < 1e-9
    # ... and our robots at the defending kick-off positions (there are no opponents).
    ours = kickoff_poses(MATCH.kickoff, Team.US, kicking=False)[: MATCH.team_size]
    placed = [v for p in restart.poses for v in (p.x_m, p.y_m)]
    assert placed == pytest.approx([v for p in ours for v in (p.x_m, p.y_m)], abs=1e-6)
    assert result.referee.score.us >= 1


def test_stop_halts_every_robot_at_once_in_the_world() -> None:
    speeds: list[float] = []
    moving_before: list[float] = []

    def referee_box(world: World, referee: RefereeState) -> RefereeState:
        t = world.time_s
        ph = world.physics
        assert ph is not None
        fastest = max(abs(ph.robot_velocity(b.name)[0]) for b in world.robots())
        if referee.phase is Phase.PLAYING and t >= 6.0:
            moving_before.append(fastest)
            return stop(referee, t)
        if referee.phase is Phase.STOPPED:
            speeds.append(fastest)
            if t >= 12.0:
                return start(referee, t)
        return referee

    result = run_match(
        MATCH,
        FIELD,
        lambda s, r: {},
        20.0,
        seed=2,
        opponents="swarm",
        first_kickoff=Team.THEM,
        on_cycle=referee_box,
    )
    assert moving_before[0] > 0.3  # the swarm was on its way
    decel = MATCH.physics.robot.decel_m_s2
    stopping_cycles = math.ceil(moving_before[0] / decel / DT)
    assert all(v < 1e-3 for v in speeds[stopping_cycles:])  # halted within v / decel
    kinds = [e.kind for e in result.referee.events]
    assert EventKind.STOP in kinds
    assert EventKind.START in kinds
    assert result.finished


def test_the_decision_is_plain_data_for_a_msgpack_map() -> None:
    m = Match(Team.THEM)
    m.play()
    message = m.state.message()
    assert msgpack.unpackb(msgpack.packb(message)) == message
    assert message["phase"] == "playing"
    assert message["circle_closed_to"] is None  # the kick-off was taken in play()
    assert message["kickoff_team"] == "them"
    assert message["events"] == [
        {
            "t_s": pytest.approx(m.t),
            "kind": "kickoff_taken",
            "team": "them",
            "spot": None,
            "detail": "",
        }
    ]


def test_a_ball_squeezed_between_two_pushing_robots_in_the_world_is_dropped() -> None:
    w = World(FIELD, MATCH.physics)
    w.add_robot("us-2", Pose2D(-1.0, 0.5, 0.0), team="us")  # drives the ball into ...
    w.add_robot("them-2", Pose2D(1.0, 0.5, 0.0), team="them")  # ... one backing into it
    w.ball = Point(0.0, 0.5)
    w.set_command("us-2", 0.5, 0.0)
    w.set_command("them-2", -0.5, 0.0)
    referee = dataclasses.replace(start_match(Team.US), phase=Phase.PLAYING, new_events=())
    squeezed_from = math.inf
    while w.time_s < 10.0 and referee.phase is Phase.PLAYING:
        w.step(DT)
        if len(w.snapshot().touching_ball) == 2:
            squeezed_from = min(squeezed_from, w.time_s)
        referee = referee_step(referee, w.snapshot(), CFG, FIELD)
    drop = referee.events[-1]
    assert drop.kind is EventKind.DROPPED_BALL
    assert "pinned" in drop.detail
    assert squeezed_from < 2.0  # 0.64 m to go at up to 0.5 m/s each
    assert drop.t_s == pytest.approx(squeezed_from + CFG.pinned_s, abs=2 * DT)
    assert w.ball.distance_to(Point(0.0, 0.5)) < 0.1  # it stayed put between them
