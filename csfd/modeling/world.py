"""The world model of one cycle: own pose, ball, teammates and the laser's obstacles.

A laser obstacle where a teammate reports itself is that teammate: it is tagged with the
teammate's name, so that the planner can use the fresher of the two (the laser's is of this
cycle, the teammate's self-report up to its staleness limit old).
"""

from __future__ import annotations

from collections.abc import Sequence

from csfd.model.world import (
    BallEstimate,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
    WorldModel,
)

# A laser obstacle this close to a teammate's reported pose is that teammate.
TEAMMATE_MATCH_M = 0.5


def tag_teammates(
    obstacles: Sequence[ObstacleEstimate], teammates: Sequence[TeammateState]
) -> tuple[ObstacleEstimate, ...]:
    """The obstacles, each near a teammate's reported pose tagged with the nearest one's name."""
    tagged = []
    for o in obstacles:
        mate = min(teammates, key=lambda t: t.pose.pose.point.distance_to(o.position),
                   default=None)  # fmt: skip
        if mate is not None and mate.pose.pose.point.distance_to(o.position) < TEAMMATE_MATCH_M:
            o = ObstacleEstimate(o.position, o.radius_m, o.sigma_m, o.stamp_s, mate.name)
        tagged.append(o)
    return tuple(tagged)


def step(
    me: str,
    pose: PoseEstimate,
    ball: BallEstimate | None,
    teammates: Sequence[TeammateState],
    obstacles: Sequence[ObstacleEstimate],
    now_s: float,
) -> WorldModel:
    """Assemble the world model; the inputs are already filtered by their age limits."""
    return WorldModel(me, pose, ball, tuple(teammates), tag_teammates(obstacles, teammates), now_s)
