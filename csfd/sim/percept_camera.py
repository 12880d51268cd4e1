"""A camera of a robot in a fast match: the percept model (csfd.sim.camera_model) on the
shared World's ground truth, as a camera source of its own.

It stands where a `CameraTask` stands in the daemon: a supervised component with `fresh(now_s)`
(the control cycle's `CameraBall` reads it the same way) and a status. It runs at the
camera's rate on the daemon's clock and computes in the event loop's thread (no frame, no
pipeline, no worker thread: in virtual time a worker thread would race the clock), so the
percepts of a fast match depend only on the world and the seed.

A frame is taken at every period (the world's snapshot, stamped), but the model runs on it
only when someone reads it: the control cycle reads the newest frame once per cycle, so at a
30 Hz camera and a 10 Hz loop two frames in three are never computed. What is read is what
an eager camera would have given, bar the noise's draws (fewer of them are drawn).
"""

from __future__ import annotations

from typing import Any

from csfd.clock import Clock
from csfd.sim.camera_model import CameraModel
from csfd.sim.world import World, WorldSnapshot
from csfd.vision.pipeline import VisionPercepts


class PerceptCamera:
    """Camera `camera` of robot `robot` in `world`, as the model sees it, `rate_hz` times a
    second; percepts older than `stale_after_s` are not fresh."""

    def __init__(
        self,
        camera: str,
        model: CameraModel,
        world: World,
        robot: str,
        clock: Clock,
        *,
        rate_hz: float,
        stale_after_s: float,
    ) -> None:
        self.name = f"camera-{camera}"
        self.camera = camera
        self.model = model
        self.world = world
        self.robot = robot
        self.clock = clock
        self.period_s = 1.0 / rate_hz
        self.stale_after_s = stale_after_s
        self.frames = 0
        self.computed = 0  # frames the model ran on (those that were read)
        self._frame: tuple[WorldSnapshot, int, float] | None = None  # the newest, unread
        self._latest: VisionPercepts | None = None

    @property
    def latest(self) -> VisionPercepts | None:
        """The percepts of the newest frame."""
        if self._frame is not None:
            snap, index, stamp_s = self._frame
            self._frame = None
            self.computed += 1
            self._latest = self.model.percepts(
                snap, self.robot, camera=self.camera, frame_index=index, stamp_s=stamp_s
            )
        return self._latest

    def fresh(self, now_s: float) -> VisionPercepts | None:
        if self._frame is not None and now_s - self._frame[2] > self.stale_after_s:
            return None  # stale whatever it shows: no need to compute it
        p = self.latest
        if p is None or now_s - p.stamp_s > self.stale_after_s:
            return None
        return p

    def take_frame(self) -> None:
        """A frame of the world as it is now."""
        self._frame = (self.world.snapshot(), self.frames, self.clock.now_s())
        self.frames += 1

    async def run(self) -> None:
        """One frame every period of the camera, on the grid (no drift), until cancelled."""
        next_s = self.clock.now_s()
        while True:
            self.take_frame()
            next_s += self.period_s
            await self.clock.sleep_until(next_s)

    def status(self) -> dict[str, Any]:
        p = self._latest
        return {
            "computed": self.computed,
            "name": self.name,
            "source": "percept-model",
            "state": "running" if self.frames else "idle",
            "rate_hz": round(1.0 / self.period_s, 3),
            "frames": self.frames,
            "latest_age_s": None if p is None else round(self.clock.now_s() - p.stamp_s, 4),
            "ball_seen": p is not None and p.ball is not None,
        }
