"""The match world's ground truth as a stream, and a camera that renders it in the daemon.

The world host (csfd.sim.host) serves `TruthServer` on a Unix socket: one JSON line with the
field's geometry, then one line per `publish()` (about the camera rate) with every robot and
the ball:

    {"field": {"length_m": 9.0, ...}}
    {"t_s": 12.34, "robots": [["alpha", "us", x_m, y_m, theta_rad, radius_m], ...],
     "ball": [x_m, y_m]}

A daemon's camera source `truth:PATH` (csfd.vision.task.open_source) is a `TruthCamera`: a
`TruthMirror` thread keeps a World (without physics) in step with the stream, and the
synthetic camera renders the robot's view of it. It is the camera's endpoint: the frames
are of the shared world, both teams' robots and the ball, as the robot stands in it.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import logging
import socket
import threading
from pathlib import Path
from typing import Any

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim.synthetic_camera import SyntheticCamera
from csfd.sim.world import World
from csfd.vision.config import CameraMount
from drivers.camera.source import CameraError, Frame

_LOGGER = logging.getLogger(__name__)

# A client whose socket holds more than this unsent is skipped (it reads too slowly); the
# next line it gets is newer anyway.
CLIENT_BACKLOG_BYTES = 64 * 1024
# The mirror's socket read gives up after this long without a line and reconnects.
MIRROR_READ_TIMEOUT_S = 2.0
# Pause between the mirror's connection attempts.
MIRROR_RETRY_S = 0.5


def truth_record(world: World) -> dict[str, Any]:
    snap = world.snapshot()
    return {
        "t_s": round(snap.time_s, 4),
        "robots": [
            [b.name, b.team, b.pose.x_m, b.pose.y_m, b.pose.theta_rad, b.radius_m]
            for b in snap.robots
        ],
        "ball": [snap.ball.x_m, snap.ball.y_m],
    }


class TruthServer:
    """Serves `world`'s ground truth on the Unix socket `path` (see the module doc)."""

    def __init__(self, world: World, path: Path) -> None:
        self.world = world
        self.path = path
        self._server: asyncio.Server | None = None
        self._clients: set[asyncio.StreamWriter] = set()
        self._head = (json.dumps({"field": dataclasses.asdict(world.geometry)}) + "\n").encode()
        self.skipped = 0  # lines not sent to a slow client

    async def start(self) -> None:
        self.path.unlink(missing_ok=True)
        self._server = await asyncio.start_unix_server(self._client, str(self.path))

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        writer.write(self._head)
        self._clients.add(writer)
        try:
            await reader.read()  # nothing to read: until the client goes
        except OSError:
            pass
        finally:
            self._clients.discard(writer)
            writer.close()

    def publish(self) -> None:
        """One line of the world as it is now to every client."""
        if not self._clients:
            return
        line = (json.dumps(truth_record(self.world)) + "\n").encode()
        for w in list(self._clients):
            if w.is_closing():
                self._clients.discard(w)
            elif w.transport.get_write_buffer_size() > CLIENT_BACKLOG_BYTES:
                self.skipped += 1
            else:
                w.write(line)

    async def close(self) -> None:
        for w in list(self._clients):
            w.close()
        if self._server is not None:
            self._server.close()
            with contextlib.suppress(Exception):
                await self._server.wait_closed()
        self.path.unlink(missing_ok=True)


class TruthMirror:
    """A World kept in step with a TruthServer by a thread of its own. Use `lock` around
    anything that reads the world."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.lock = threading.Lock()
        self.world: World | None = None
        self.lines = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="truth-mirror", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                    s.settimeout(MIRROR_READ_TIMEOUT_S)
                    s.connect(str(self.path))
                    with s.makefile("rb") as f:
                        for raw in f:
                            if self._stop.is_set():
                                return
                            self._apply(json.loads(raw))
            except (OSError, ValueError) as e:
                _LOGGER.debug("truth mirror %s: %s; reconnecting", self.path, e)
            self._stop.wait(MIRROR_RETRY_S)

    def _apply(self, record: dict[str, Any]) -> None:
        with self.lock:
            if "field" in record:
                self.world = World(FieldGeometry(**record["field"]))
                return
            world = self.world
            if world is None:
                return
            seen = set()
            for name, team, x, y, theta, radius in record["robots"]:
                seen.add(name)
                pose = Pose2D(x, y, theta)
                try:
                    world.set_robot_pose(name, pose)
                except KeyError:
                    world.add_robot(name, pose, radius, team=team)
            for body in world.robots():
                if body.name not in seen:
                    world.remove_robot(body.name)
            world.ball = Point(*record["ball"])
            self.lines += 1

    def close(self) -> None:
        self._stop.set()


class TruthCamera:
    """A FrameSource: robot `robot`'s camera on the mirrored shared world."""

    def __init__(
        self,
        path: Path,
        robot: str,
        mount: CameraMount,
        *,
        supersample: int = 1,
        noise_y: float = 2.0,
        noise_uv: float = 2.0,
        seed: int = 0,
        opponent_goal: str = "yellow",
    ) -> None:
        self.name = f"truth:{path}"
        self.robot = robot
        self.mirror = TruthMirror(path)
        self._mount = mount
        self._supersample, self._noise_y, self._noise_uv = supersample, noise_y, noise_uv
        self._seed, self._opponent_goal = seed, opponent_goal
        self._camera: SyntheticCamera | None = None

    def read(self) -> Frame:
        with self.mirror.lock:
            world = self.mirror.world
            if world is None or self.mirror.lines == 0:
                raise CameraError(f"{self.name}: no ground truth yet")
            if self._camera is None or self._camera.world is not world:
                self._camera = SyntheticCamera(
                    world, self.robot, self._mount, supersample=self._supersample,
                    noise_y=self._noise_y, noise_uv=self._noise_uv, seed=self._seed,
                    opponent_goal=self._opponent_goal,
                )  # fmt: skip
            try:
                return self._camera.read()
            except KeyError:
                raise CameraError(f"{self.name}: no robot {self.robot!r} in the world") from None

    def close(self) -> None:
        self.mirror.close()
