"""The synthetic camera: a FrameSource that renders one robot's view of the World.

`csfd run --sim` and the real-time match's cameras read it as they would read a real camera
(drivers.camera.source.FrameSource); the robot's pose is read from the World at each frame.
"""

from __future__ import annotations

import numpy as np

from csfd.model.geometry import Pose2D
from csfd.sim.render import Renderer
from csfd.sim.world import World
from csfd.vision.config import CameraMount
from csfd.vision.mount import mount_camera
from csfd.vision.tsai import TsaiCamera
from drivers.camera.source import Frame


class SyntheticCamera:
    """A FrameSource rendering the robot `robot` of a World (its pose read at each frame)."""

    def __init__(
        self,
        world: World,
        robot: str,
        mount: CameraMount,
        *,
        camera: TsaiCamera | None = None,
        supersample: int = 2,
        noise_y: float = 2.0,
        noise_uv: float = 2.0,
        seed: int = 0,
        kappa2_per_mm4: float = 0.0,
        opponent_goal: str = "yellow",
    ) -> None:
        self.name = f"synthetic:{robot}"
        self.world = world
        self.robot = robot
        self.camera = camera if camera is not None else mount_camera(mount)
        self.renderer = Renderer(
            self.camera,
            mount.width_px,
            mount.height_px,
            robot_height_m=mount.robot_height_m,
            supersample=supersample,
            kappa2_per_mm4=kappa2_per_mm4,
            opponent_goal=opponent_goal,
        )
        self.noise_y, self.noise_uv = noise_y, noise_uv
        self._rng = np.random.default_rng(seed)
        self._index = 0

    def warm_up(self) -> None:
        """Render one frame and drop it: loads (on a fresh install, compiles) the renderer."""
        self.renderer.render(self.world, Pose2D(0.0, 0.0, 0.0))

    def read(self) -> Frame:
        pose = self.world.robot(self.robot).pose
        yuv = self.renderer.render(
            self.world,
            pose,
            ignore=self.robot,
            rng=self._rng,
            noise_y=self.noise_y,
            noise_uv=self.noise_uv,
        )
        frame = Frame(yuv, self._index)
        self._index += 1
        return frame

    def close(self) -> None:
        pass
