"""The camera task of the daemon: frames at the camera's rate, processed off the event loop.

Reading a frame (which blocks on the device, or renders for the synthetic camera) and the
pipeline run together in a worker thread; the event loop only awaits the result. There is
never more than one frame in flight and results are not queued: `latest` is the newest
percepts, and a period missed because processing was slow is dropped and counted. The
control loop reads `fresh(now_s)`, which is None when the newest percepts are stale.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import statistics
import zlib
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from csfd.clock import Clock, VirtualClock
from csfd.errors import ConfigError, CsfdError
from csfd.sim.synthetic_camera import SyntheticCamera
from csfd.sim.world import World
from csfd.vision.calibration import DelaunayMapper, TsaiMapper, load_mapper
from csfd.vision.config import CameraConfig, VisionConfig
from csfd.vision.mount import mount_camera
from csfd.vision.pipeline import Pipeline, VisionPercepts
from csfd.vision.segmentation import ColourTable
from drivers.camera.capture import CaptureSource
from drivers.camera.replay import ReplaySource
from drivers.camera.source import CameraError, EndOfStream, FrameSource

_LOGGER = logging.getLogger(__name__)

# After a camera error (unplugged, no frame), wait this long before reading again: a
# reconnecting IEEE 1394 device needs about a second, and we must not spin on a dead device.
# While it stays away the wait doubles up to the maximum (an absent camera is tried twice a
# minute, not every second), and the log says "lost" and "back" once each.
CAMERA_RETRY_S = 1.0
CAMERA_RETRY_MAX_S = 30.0
# Processing-time window for the status' median.
TIMING_WINDOW = 64


class CameraTask:
    """One camera: `await run()` inside the daemon's TaskGroup; read `latest` / `fresh()`."""

    def __init__(
        self,
        name: str,
        source: FrameSource,
        pipeline: Pipeline,
        clock: Clock,
        *,
        rate_hz: float,
        frame_timeout_s: float,
        stale_after_s: float,
        on_percepts: Callable[[VisionPercepts], None] | None = None,
    ) -> None:
        self.name = name
        self.source = source
        self.pipeline = pipeline
        self.clock = clock
        self.period_s = 1.0 / rate_hz
        self.frame_timeout_s = frame_timeout_s
        self.stale_after_s = stale_after_s
        self.on_percepts = on_percepts
        self._latest: VisionPercepts | None = None
        self._state = "idle"
        self.frames = 0
        self.dropped_periods = 0
        self.timeouts = 0
        self.errors = 0
        self._cpu_s: deque[float] = deque(maxlen=TIMING_WINDOW)

    @property
    def latest(self) -> VisionPercepts | None:
        return self._latest

    def fresh(self, now_s: float) -> VisionPercepts | None:
        """The newest percepts, or None when they are older than `stale_after_s`."""
        p = self._latest
        if p is None or now_s - p.stamp_s > self.stale_after_s:
            return None
        return p

    def _warm_up(self) -> None:
        """Load the compiled code of the segmentation and, for a rendering source, of the
        renderer (in the worker thread, before the first frame is due)."""
        self.pipeline.table.warm_up()
        warm_up = getattr(self.source, "warm_up", None)
        if callable(warm_up):
            warm_up()

    def _work(self, stamp_s: float) -> VisionPercepts:
        frame = self.source.read()
        _, percepts = self.pipeline.process(
            frame.yuv, camera=self.name, frame_index=frame.index, stamp_s=stamp_s
        )
        return percepts

    async def _one(self, stamp_s: float) -> VisionPercepts:
        loop = asyncio.get_running_loop()
        fut = loop.run_in_executor(None, self._work, stamp_s)
        while True:
            try:
                async with asyncio.timeout(self.frame_timeout_s):
                    return await asyncio.shield(fut)
            except TimeoutError:
                # The read is stuck in the device. Never start a second one beside it: keep
                # waiting for this one, in bounded slices, and say so in the status.
                self.timeouts += 1
                self._state = "stalled"
                _LOGGER.warning("%s: no frame within %.3f s", self.name, self.frame_timeout_s)

    async def run(self, max_frames: int | None = None) -> None:
        """Process frames until cancelled (or the end of a replay, or `max_frames`)."""
        # The first segmentation loads the compiled code (compiles it on a fresh install, a few
        # seconds): done here, so that it never counts as a stalled camera. On a virtual clock
        # in this thread: a worker thread does not hold virtual time, which would race ahead
        # while it compiles and let the other components' timeouts (teamnet's) run out.
        if isinstance(self.clock, VirtualClock):
            self._warm_up()
        else:
            await asyncio.get_running_loop().run_in_executor(None, self._warm_up)
        self._state = "running"
        next_s = self.clock.now_s()
        retry_s = CAMERA_RETRY_S
        lost_since_s: float | None = None
        try:
            while max_frames is None or self.frames < max_frames:
                stamp = self.clock.now_s()
                try:
                    percepts = await self._one(stamp)
                except EndOfStream:
                    _LOGGER.info("%s: end of stream after %d frames", self.name, self.frames)
                    self._state = "ended"
                    return
                except CameraError as e:
                    self.errors += 1
                    self._state = "error"
                    if lost_since_s is None:
                        lost_since_s = stamp
                        _LOGGER.warning(
                            "%s: camera lost: %s; retrying, up to every %.0f s",
                            self.name, e, CAMERA_RETRY_MAX_S,
                        )  # fmt: skip
                    else:
                        _LOGGER.debug("%s: still no camera: %s", self.name, e)
                    next_s = self.clock.now_s() + retry_s
                    retry_s = min(2.0 * retry_s, CAMERA_RETRY_MAX_S)
                    await self.clock.sleep_until(next_s)
                    continue
                if lost_since_s is not None:
                    _LOGGER.info("%s: camera back after %.1f s", self.name, stamp - lost_since_s)
                    lost_since_s, retry_s = None, CAMERA_RETRY_S
                self._state = "running"
                self._latest = percepts
                self.frames += 1
                self._cpu_s.append(percepts.processing_s)
                if self.on_percepts is not None:
                    self.on_percepts(percepts)
                next_s += self.period_s
                now = self.clock.now_s()
                if next_s < now:  # slower than the rate: drop the missed periods
                    missed = int((now - next_s) / self.period_s) + 1
                    self.dropped_periods += missed
                    next_s += missed * self.period_s
                await self.clock.sleep_until(next_s)
        finally:
            if self._state not in ("ended",):
                self._state = "stopped"
            self.source.close()

    def status(self) -> dict[str, Any]:
        p = self._latest
        now = self.clock.now_s()
        return {
            "name": self.name,
            "source": self.source.name,
            "mapping": self.pipeline.mapper.method,
            "state": self._state,
            "rate_hz": round(1.0 / self.period_s, 3),
            "frames": self.frames,
            "dropped_periods": self.dropped_periods,
            "timeouts": self.timeouts,
            "errors": self.errors,
            "median_processing_ms": (
                round(statistics.median(self._cpu_s) * 1e3, 3) if self._cpu_s else None
            ),
            "latest_age_s": None if p is None else round(now - p.stamp_s, 4),
            "ball_seen": p is not None and p.ball is not None,
        }


# ---------------------------------------------------------------------------------------------
# Construction from the configuration


def open_source(
    cfg: VisionConfig,
    camera: CameraConfig,
    *,
    config_dir: Path,
    name: str = "front",
    world: World | None = None,
    robot: str | None = None,
    seed: int | None = None,
) -> FrameSource:
    """The camera source a camera's table names ("synthetic" needs the simulated world)."""
    src = camera.source
    if src == "synthetic":
        if world is None or robot is None:
            raise CsfdError("the synthetic camera needs the simulated world and the robot's name")
        base_seed = cfg.synthetic.seed if seed is None else seed
        return SyntheticCamera(
            world,
            robot,
            camera.mount,
            supersample=cfg.synthetic.supersample,
            noise_y=cfg.synthetic.noise_y,
            noise_uv=cfg.synthetic.noise_uv,
            seed=base_seed + zlib.crc32(name.encode()),  # cameras get different noise
            opponent_goal=cfg.opponent_goal,
        )
    if src.startswith("opencv:"):
        return CaptureSource(
            src.removeprefix("opencv:"),
            width_px=camera.mount.width_px,
            height_px=camera.mount.height_px,
            rate_hz=cfg.rate_hz,
            backend=cfg.capture_backend,
        )
    if src.startswith("replay:"):
        p = Path(src.removeprefix("replay:"))
        return ReplaySource(p if p.is_absolute() else config_dir / p, loop=True)
    if src.startswith("truth:") and robot is not None:  # the shared match world (csfd match)
        from csfd.sim.truth import TruthCamera

        return TruthCamera(
            Path(src.removeprefix("truth:")), robot, camera.mount,
            supersample=cfg.synthetic.supersample, noise_y=cfg.synthetic.noise_y,
            noise_uv=cfg.synthetic.noise_uv, seed=cfg.synthetic.seed + zlib.crc32(name.encode()),
            opponent_goal=cfg.opponent_goal,
        )  # fmt: skip
    raise ConfigError(
        f"vision.cameras.{name}", "source",
        '"synthetic", "opencv:DEV", "replay:PATH" or "truth:SOCKET"',
    )  # fmt: skip


def load_camera_mapper(camera: CameraConfig, config_dir: Path) -> TsaiMapper | DelaunayMapper:
    """The camera's calibration file, or (when none is set) its mount's ideal Tsai model."""
    if camera.calibration:
        p = Path(camera.calibration)
        return load_mapper(p if p.is_absolute() else config_dir / p)
    return TsaiMapper(mount_camera(camera.mount))


def build_camera_tasks(
    cfg: VisionConfig,
    clock: Clock,
    *,
    config_dir: Path,
    ball_radius_m: float,
    robot_radius_m: float,
    world: World | None = None,
    robot: str | None = None,
    on_percepts: Callable[[VisionPercepts], None] | None = None,
) -> list[CameraTask]:
    """One CameraTask per configured camera (none when vision is disabled). Given the
    simulated `world` (and the `robot` in it), every camera renders it, whatever source its
    table names: `csfd run --sim` simulates all devices."""
    if not cfg.enabled:
        return []
    tasks = []
    for name, configured in cfg.cameras.items():
        camera = (
            dataclasses.replace(configured, source="synthetic") if world is not None else configured
        )
        mapper = load_camera_mapper(camera, config_dir)
        source = open_source(
            cfg, camera, config_dir=config_dir, name=name, world=world, robot=robot
        )
        pipeline = Pipeline(
            ColourTable(cfg.colours),
            mapper,
            ball_radius_m=ball_radius_m,
            robot_radius_m=robot_radius_m,
            opponent_goal=cfg.opponent_goal,
            team_marker=cfg.team_marker,
        )
        tasks.append(
            CameraTask(
                f"camera-{name}",
                source,
                pipeline,
                clock,
                rate_hz=cfg.synthetic.rate_hz if camera.source == "synthetic" else cfg.rate_hz,
                frame_timeout_s=cfg.frame_timeout_s,
                stale_after_s=cfg.stale_after_s,
                on_percepts=on_percepts,
            )
        )
    return tasks
