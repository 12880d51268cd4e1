"""The ground-truth stream of the match world and the camera that renders it in a daemon:
a real Unix socket, the mirror's own thread, the synthetic renderer."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.match_config import load_match_config
from csfd.sim.truth import TruthCamera, TruthServer
from csfd.sim.world import World
from drivers.camera.source import CameraError
from tests.conftest import ETC

CONFIG = load_config(ETC, "alpha")
# A bound against hangs (the mirror connects and reads on its own thread).
MIRROR_BOUND_S = 60.0
PUBLISH_PERIOD_S = 1.0 / 30.0  # the host's cadence


async def test_the_camera_renders_the_shared_world_from_its_ground_truth(tmp_path: Path) -> None:
    world = World(CONFIG.field, load_match_config(ETC).physics)
    world.add_robot("alpha", Pose2D(-1.0, 0.0, 0.0), team="us")
    world.add_robot("them-1", Pose2D(2.5, 1.0, 3.0), team="them")
    world.ball = Point(0.0, 0.0)
    server = TruthServer(world, tmp_path / "truth.sock")
    await server.start()
    mount = CONFIG.vision.cameras["front"].mount
    camera = TruthCamera(server.path, "alpha", mount)
    try:
        with pytest.raises(CameraError, match="no ground truth yet"):
            camera.read()
        async with asyncio.timeout(MIRROR_BOUND_S):
            while camera.mirror.lines == 0:
                server.publish()
                await asyncio.sleep(PUBLISH_PERIOD_S)
        mirrored = camera.mirror.world
        assert mirrored is not None
        with camera.mirror.lock:
            assert mirrored.robot("them-1").pose == Pose2D(2.5, 1.0, 3.0)
            assert mirrored.robot("them-1").team == "them"
            assert mirrored.ball == Point(0.0, 0.0)
        frame = camera.read()
        assert frame.yuv.shape[:2] == (mount.height_px, mount.width_px)
        # The world moves on; the mirror follows.
        world.set_robot_pose("alpha", Pose2D(-2.0, 0.5, 0.2))
        async with asyncio.timeout(MIRROR_BOUND_S):
            while mirrored.robot("alpha").pose != Pose2D(-2.0, 0.5, 0.2):
                server.publish()
                await asyncio.sleep(PUBLISH_PERIOD_S)
    finally:
        camera.close()
        await server.close()
    assert not server.path.exists()
