"""Match statistics from ground truth: possession, shots, shots on target, goals.

`stats_step` is a pure step: the statistics so far, the world after a control cycle, the
ball touches and kicks of that cycle and the referee's state after it (whose playing clock
is the statistics' clock) give the statistics after it.

- Possession: playing time in which a robot of the team touched the ball last (time before
  the first touch counts for neither).
- Shot: a touch or kick after which the ball, once free of the robot, moves faster than
  `shot_speed_m_s` toward the opponent's goal line on a straight line crossing it within
  `shot_mouth_margin_m` of the posts; on target when that crossing is between the posts.
  Each touch is judged once, when the ball leaves the robot.
- Goal: the referee's goal events; the scorer is the robot of the credited team that touched
  the ball last since the last restart (kick-off or dropped ball), so a shot the goalkeeper
  parries in is the shooter's; when no robot of that team touched it, it is an own goal of
  the last robot of the other team.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from csfd.sim.match_config import StatsConfig, Team
from csfd.sim.physics import BallTouch, Kick
from csfd.sim.referee import EventKind, Phase, RefereeState
from csfd.sim.world import WorldSnapshot


@dataclass(frozen=True, slots=True)
class PerTeam:
    us: float = 0.0
    them: float = 0.0

    def add(self, team: Team, amount: float = 1.0) -> PerTeam:
        if team is Team.US:
            return PerTeam(self.us + amount, self.them)
        return PerTeam(self.us, self.them + amount)

    def of(self, team: Team) -> float:
        return self.us if team is Team.US else self.them


@dataclass(frozen=True, slots=True)
class Goal:
    t_s: float  # world clock
    played_s: float  # playing time
    team: Team  # the team credited with the goal
    scorer: str | None  # the robot that touched the ball last
    own_goal: bool


@dataclass(frozen=True, slots=True)
class Shot:
    t_s: float
    team: Team
    robot: str
    speed_m_s: float
    on_target: bool
    # The ball when the shot was judged (free of the shooter): for replaying it.
    origin: Point = Point(0.0, 0.0)
    velocity: Point = Point(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class MatchStats:
    playing_s: float = 0.0
    possession_s: PerTeam = PerTeam()
    last_touch: str | None = None
    last_touch_team: Team | None = None
    since_restart_us: str | None = None  # each team's last toucher since the last restart
    since_restart_them: str | None = None
    pending: str | None = None  # a touch not yet judged as shot or not
    pending_team: Team | None = None
    shots: tuple[Shot, ...] = ()
    goals: tuple[Goal, ...] = ()

    def possession_share(self, team: Team) -> float:
        return self.possession_s.of(team) / self.playing_s if self.playing_s > 0.0 else 0.0

    def shot_count(self, team: Team, *, on_target: bool = False) -> int:
        return sum(1 for s in self.shots if s.team is team and (s.on_target or not on_target))


def _judge(
    stats: MatchStats, snap: WorldSnapshot, geometry: FieldGeometry, config: StatsConfig
) -> MatchStats:
    robot, team = stats.pending, stats.pending_team
    if robot is None or team is None or robot in snap.touching_ball:
        return stats
    judged = dataclasses.replace(stats, pending=None, pending_team=None)
    v = snap.ball_velocity
    speed = math.hypot(v.x_m, v.y_m)
    goal_x = team.attack_sign * geometry.half_length_m
    if speed <= config.shot_speed_m_s or v.x_m * team.attack_sign <= 0.0:
        return judged
    crossing_y = snap.ball.y_m + v.y_m * (goal_x - snap.ball.x_m) / v.x_m
    post = geometry.goal_width_m / 2.0
    if abs(crossing_y) > post + config.shot_mouth_margin_m:
        return judged
    shot = Shot(snap.time_s, team, robot, speed, abs(crossing_y) < post, snap.ball, v)
    return dataclasses.replace(judged, shots=(*judged.shots, shot))


def stats_step(
    stats: MatchStats,
    snap: WorldSnapshot,
    ball_events: Sequence[BallTouch | Kick],
    referee: RefereeState,
    geometry: FieldGeometry,
    config: StatsConfig,
) -> MatchStats:
    s = stats
    for touch in ball_events:
        if isinstance(touch, Kick) and not touch.hit:
            continue
        team = Team(touch.team)
        s = dataclasses.replace(
            s, last_touch=touch.robot, last_touch_team=team, pending=touch.robot, pending_team=team
        )
        if team is Team.US:
            s = dataclasses.replace(s, since_restart_us=touch.robot)
        else:
            s = dataclasses.replace(s, since_restart_them=touch.robot)
    played = referee.played_s - s.playing_s  # the referee's clock runs only in play
    if played > 0.0:
        s = dataclasses.replace(s, playing_s=referee.played_s)
        if s.last_touch_team is not None:
            s = dataclasses.replace(s, possession_s=s.possession_s.add(s.last_touch_team, played))
    if referee.phase is Phase.PLAYING or played > 0.0:
        s = _judge(s, snap, geometry, config)
    for e in referee.new_events:
        if e.kind is EventKind.GOAL and e.team is not None:
            ours, theirs = s.since_restart_us, s.since_restart_them
            if e.team is Team.THEM:
                ours, theirs = theirs, ours
            scorer = ours if ours is not None else theirs
            goal = Goal(
                e.t_s, referee.played_s, e.team, scorer, ours is None and theirs is not None
            )
            s = dataclasses.replace(s, goals=(*s.goals, goal))
        if e.kind in (EventKind.KICKOFF_POSITIONS, EventKind.DROPPED_BALL):
            s = dataclasses.replace(  # the ball is placed: a fresh start
                s, pending=None, pending_team=None, since_restart_us=None, since_restart_them=None
            )
    return s
