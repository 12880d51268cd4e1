"""The simulated LMS200 on the shared ground-truth World.

drivers.lms200.sim knows nothing of csfd: it asks a `RangeSource` for distances along
laser-frame rays. `WorldLaserView` is that source: it places the laser at its mounting offset
on its robot's current pose in the World and ray-casts walls, goals, the other robots and the
ball (World.cast_rays). `simulated_lms200()` builds the simulator from the `[laser]` config.
"""

from __future__ import annotations

from collections.abc import Callable

from csfd.model.geometry import Pose2D
from csfd.sim.world import FloatArray, World
from drivers.lms200.codec import Units
from drivers.lms200.config import LaserConfig
from drivers.lms200.sim import SimulatedLms200


class WorldLaserView:
    """What a laser mounted at `mount` (robot frame) on robot `robot` sees in `world`."""

    def __init__(
        self,
        world: World,
        robot: str,
        mount: Pose2D,
        max_range_m: float,
        *,
        include_ball: bool = True,
    ) -> None:
        self.world = world
        self.robot = robot
        self.mount = mount
        self.max_range_m = max_range_m
        self.include_ball = include_ball

    def laser_pose(self) -> Pose2D:
        """The laser's pose in the field frame, from its robot's current pose."""
        return self.world.robot(self.robot).pose.compose(self.mount)

    def ranges_m(self, angles_rad: FloatArray) -> FloatArray:
        pose = self.laser_pose()
        hits = self.world.cast_rays(
            pose.point,
            angles_rad + pose.theta_rad,
            self.max_range_m,
            ignore=self.robot,
            include_ball=self.include_ball,
        )
        return hits.range_m


def mount_pose(laser: LaserConfig) -> Pose2D:
    return Pose2D(laser.mount.x_m, laser.mount.y_m, laser.mount.theta_rad)


def simulated_lms200(
    world: World,
    robot: str,
    laser: LaserConfig,
    *,
    now_s: Callable[[], float] | None = None,
) -> SimulatedLms200:
    """The simulated LMS200 of `robot` (which must be in `world`), configured by `[laser.sim]`."""
    sim = laser.sim
    view = WorldLaserView(world, robot, mount_pose(laser), sim.max_range_m)
    return SimulatedLms200(
        view,
        address=laser.address,
        units=Units.MM if sim.units == "mm" else Units.CM,
        power_on_delay_s=sim.power_on_delay_s,
        range_noise_m=sim.range_noise_m,
        dropout_prob=sim.dropout_prob,
        seed=sim.seed,
        now_s=now_s,
    )
