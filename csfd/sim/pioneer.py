"""The simulated Pioneer on the shared ground-truth World.

drivers.p2os.sim knows nothing of csfd: it moves its robot through a `SimBody`. `WorldBody`
is that body: the named robot's disc in the World. A move goes through only if
`World.disc_is_free` says the disc at the new pose touches no wall, goal and other robot;
otherwise the simulated wheels stall (the SIP's stall bits), as a real Pioneer pushing
against a wall does. `simulated_pioneer()` builds the simulator from the `[pioneer]` config.
"""

from __future__ import annotations

from collections.abc import Callable

from csfd.model.geometry import Point, Pose2D
from csfd.sim.world import World
from drivers.p2os.codec import Identity
from drivers.p2os.config import PioneerConfig
from drivers.p2os.sim import PioneerSim, SimPose, settings_from_config


class WorldBody:
    """Robot `robot` of `world` as the simulated Pioneer's body."""

    def __init__(self, world: World, robot: str) -> None:
        self.world = world
        self.robot = robot
        world.robot(robot)  # KeyError now rather than at the first step

    def pose(self) -> SimPose:
        p = self.world.robot(self.robot).pose
        return SimPose(p.x_m, p.y_m, p.theta_rad)

    def move_to(self, pose: SimPose) -> bool:
        body = self.world.robot(self.robot)
        here = body.pose
        target = Pose2D(pose.x_m, pose.y_m, pose.theta_rad)
        moved = (pose.x_m, pose.y_m) != (here.x_m, here.y_m)
        if moved and not self.world.disc_is_free(
            Point(pose.x_m, pose.y_m), body.radius_m, ignore=self.robot
        ):
            return False
        self.world.set_robot_pose(self.robot, target)
        return True


def simulated_pioneer(
    world: World,
    robot: str,
    pioneer: PioneerConfig,
    *,
    now: Callable[[], float] | None = None,
) -> PioneerSim:
    """The simulated Pioneer of `robot` (which must be in `world`), configured by
    `[pioneer.sim]`; it reports `[pioneer] model` as its subclass and `robot` as its name."""
    identity = Identity(robot[:19], "Pioneer", pioneer.model)
    settings = settings_from_config(pioneer.sim, identity)
    body = WorldBody(world, robot)
    if now is None:
        return PioneerSim(body, settings)
    return PioneerSim(body, settings, now=now)
