"""The goalkeeper's saves in a match, and the same shots against a keeper standing still.

`keeper_saves(stats, ...)` takes the opponents' shots on target from farther than
`FAR_SHOT_M` from our goal centre (csfd.sim.stats judges shots from the ground truth) and
counts those our team stopped: no goal of theirs before the next shot, within
`SHOT_RESULT_S`. Each is then replayed in an empty world against a keeper standing still at
the goal centre on the keeper line (the ball from where the shot was judged, with its
velocity): the baseline of issue 15.6. Both shares are None without such shots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim.match_config import PhysicsConfig, Team
from csfd.sim.stats import MatchStats, Shot
from csfd.sim.world import World

# Shots from farther than this from our goal centre count (issue 15.6).
FAR_SHOT_M = 2.0
# A goal this long after a shot (and before the next) is that shot's.
SHOT_RESULT_S = 4.0
# The still keeper stands on [keeper] line_m in front of our goal line unless told otherwise.
STILL_KEEPER_LINE_M = 0.35
# A replay runs until the ball is in, stops, or this much world time has passed.
REPLAY_S = 4.0
STOPPED_M_S = 0.05


@dataclass(frozen=True, slots=True)
class KeeperSaves:
    shots: int  # their shots on target from farther than FAR_SHOT_M
    saved: int  # of which no goal followed
    still_saved: int  # of which the still keeper stopped in the replay

    def as_dict(self) -> dict[str, Any]:
        def share(n: int) -> float | None:
            return round(n / self.shots, 4) if self.shots else None

        return {
            "far_shots_on_target": self.shots,
            "saves_share": share(self.saved),
            "still_keeper_saves_share": share(self.still_saved),
        }


def far_shots(stats: MatchStats, geometry: FieldGeometry, team: Team = Team.THEM) -> list[Shot]:
    """`team`'s shots on target from farther than FAR_SHOT_M from the goal it attacks."""
    goal = Point(team.attack_sign * geometry.half_length_m, 0.0)
    return [
        s
        for s in stats.shots
        if s.team is team and s.on_target and s.origin.distance_to(goal) > FAR_SHOT_M
    ]


def scored(shot: Shot, stats: MatchStats) -> bool:
    """Whether a goal of the shooting team followed the shot, before its next shot."""
    later = [s.t_s for s in stats.shots if s.t_s > shot.t_s]
    until = min([shot.t_s + SHOT_RESULT_S, *later])
    return any(
        g.team is shot.team and not g.own_goal and shot.t_s <= g.t_s <= until for g in stats.goals
    )


def still_keeper_stops(
    shot: Shot, geometry: FieldGeometry, physics: PhysicsConfig, line_m: float
) -> bool:
    """The shot replayed against a keeper standing still at the centre of the goal it aims
    at (no one else on the field): False when the ball goes in."""
    side = shot.team.attack_sign  # the side of the goal shot at
    world = World(geometry, physics)
    keeper_x = side * (geometry.half_length_m - line_m)
    world.add_robot("keeper", Pose2D(keeper_x, 0.0, math.pi / 2), team=shot.team.other.value)
    world.ball = shot.origin
    if world.physics is None:  # built with physics just above
        raise ValueError("the replay needs a world with physics")
    world.physics.ball.velocity = (shot.velocity.x_m, shot.velocity.y_m)  # the shot's
    substep = physics.substep_s
    for _ in range(round(REPLAY_S / substep)):
        world.step(substep)
        ball = world.ball
        if side * ball.x_m > geometry.half_length_m and abs(ball.y_m) < geometry.goal_width_m / 2:
            return False
        v = world.snapshot().ball_velocity
        if math.hypot(v.x_m, v.y_m) < STOPPED_M_S:
            return True
    return True


def keeper_saves(
    stats: MatchStats,
    geometry: FieldGeometry,
    physics: PhysicsConfig,
    line_m: float = STILL_KEEPER_LINE_M,
) -> KeeperSaves:
    shots = far_shots(stats, geometry)
    saved = sum(not scored(s, stats) for s in shots)
    still = sum(still_keeper_stops(s, geometry, physics, line_m) for s in shots)
    return KeeperSaves(len(shots), saved, still)
