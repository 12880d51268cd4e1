"""What a planner gets: a snapshot of the world (what it gives back is planners.base.Plan).

The snapshot is everything one planning cycle needs and nothing else, so a planner is a pure
function of it. `snapshot_from_world` builds it from the daemon's fused WorldModel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import WorldModel
from planners.errors import InvalidSnapshot


@dataclass(frozen=True, slots=True)
class Obstacle:
    """Another player (or any round object) as a disc in the field frame."""

    x_m: float
    y_m: float
    radius_m: float
    # Set for teammates; their heading matters when they own the ball (the virtual lane).
    teammate: str | None = None
    theta_rad: float | None = None


@dataclass(frozen=True, slots=True)
class PlanningSnapshot:
    """One planning cycle's view of the field (field frame: origin at the centre spot)."""

    field: FieldGeometry
    robot: Pose2D
    obstacles: tuple[Obstacle, ...]
    # The ball, and whether to go around it (e.g. to approach it from behind).
    ball: Point | None = None
    avoid_ball: bool = False
    # The pose of a teammate that owns the ball: a virtual lane ahead of it keeps us out
    # of its way. None when nobody or we ourselves own the ball.
    ball_owner: Pose2D | None = None
    # The path of the previous cycle (robot -> target) for the hysteresis shift; empty if none.
    previous_path: tuple[Point, ...] = ()

    def __post_init__(self) -> None:
        values = [self.robot.x_m, self.robot.y_m, self.robot.theta_rad]
        for o in self.obstacles:
            values += [o.x_m, o.y_m, o.radius_m]
            if o.radius_m < 0.0:
                raise InvalidSnapshot(f"obstacle radius must not be negative, got {o.radius_m}")
        if self.ball is not None:
            values += [self.ball.x_m, self.ball.y_m]
        if self.ball_owner is not None:
            values += [self.ball_owner.x_m, self.ball_owner.y_m, self.ball_owner.theta_rad]
        for p in self.previous_path:
            values += [p.x_m, p.y_m]
        if not all(math.isfinite(v) for v in values):
            raise InvalidSnapshot("the snapshot holds a NaN or infinite coordinate")


def snapshot_from_world(
    world: WorldModel,
    field: FieldGeometry,
    *,
    avoid_ball: bool = False,
    previous_path: tuple[Point, ...] = (),
) -> PlanningSnapshot:
    """The planning snapshot of one cycle of the daemon.

    Teammates become discs of the field's robot radius (their headings are kept for the lane);
    opponents and unknown objects keep their own radius. A laser obstacle tagged with a
    teammate's name is that teammate seen by us: the strictly fresher laser sighting stands for
    it (with the teammate's reported heading), else its self-report; the other is left out.
    """
    tagged = {o.teammate: o for o in world.opponents if o.teammate is not None}
    obstacles: list[Obstacle] = []
    owner: Pose2D | None = None
    names = set()
    for t in world.teammates:
        if t.name == world.me:
            continue
        names.add(t.name)
        pose = t.pose.pose
        laser = tagged.get(t.name)
        if laser is not None and laser.stamp_s > t.stamp_s:
            pose = Pose2D(laser.position.x_m, laser.position.y_m, pose.theta_rad)
        obstacles.append(Obstacle(pose.x_m, pose.y_m, field.robot_radius_m, t.name, pose.theta_rad))
        if t.has_ball and owner is None:
            owner = pose
    for o in world.opponents:
        if o.teammate is not None and (o.teammate in names or o.teammate == world.me):
            continue
        obstacles.append(Obstacle(o.position.x_m, o.position.y_m, o.radius_m, o.teammate))
    return PlanningSnapshot(
        field=field,
        robot=world.pose.pose,
        obstacles=tuple(obstacles),
        ball=world.ball.position if world.ball is not None else None,
        avoid_ball=avoid_ball and world.ball is not None,
        ball_owner=owner,
        previous_path=previous_path,
    )
