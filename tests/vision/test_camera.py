"""The whole chain on rendered images with known ground truth, the sources and the task."""

from __future__ import annotations

import asyncio
import math
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from csfd.clock import Clock, MonotonicClock
from csfd.config import Config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.synthetic_camera import SyntheticCamera
from csfd.vision.calibration import TsaiMapper
from csfd.vision.mount import mount_camera
from csfd.vision.pipeline import Pipeline
from csfd.vision.segmentation import ColourTable
from csfd.vision.task import CameraTask, build_camera_tasks
from drivers.camera.colour import bgr_to_yuv, yuv_to_bgr, yuyv_to_yuv
from drivers.camera.replay import ReplaySource
from drivers.camera.source import CameraError, EndOfStream, Frame, FrameSource
from tests.vision.conftest import BALL, scene

TASK_TIMEOUT_S = 20.0  # bound on every await on the task (a few synthetic frames)


def _pipeline(config: Config) -> Pipeline:
    return Pipeline(
        ColourTable(config.vision.colours),
        TsaiMapper(mount_camera(config.vision.cameras["front"].mount)),
        ball_radius_m=config.field.ball_radius_m,
        robot_radius_m=config.field.robot_radius_m,
        opponent_goal="yellow",
    )


def _task(
    config: Config, source: FrameSource, clock: Clock, *, rate_hz: float, frame_timeout_s: float
) -> CameraTask:
    """Camera "c" on the test pipeline, its detections stale after 0.3 s."""
    return CameraTask(
        "c",
        source,
        _pipeline(config),
        clock,
        rate_hz=rate_hz,
        frame_timeout_s=frame_timeout_s,
        stale_after_s=0.3,
    )


def test_rendered_scene_gives_ball_goal_and_robot(
    config: Config, rendered_scene: np.ndarray
) -> None:
    _, p = _pipeline(config).process(rendered_scene, camera="c", frame_index=0, stamp_s=1.0)
    assert p.ball is not None
    assert p.ball.position is not None
    truth_d, truth_b = math.hypot(BALL.x_m, BALL.y_m), math.atan2(BALL.y_m, BALL.x_m)
    assert p.ball.distance_m == pytest.approx(truth_d, rel=0.02)
    assert p.ball.bearing_rad == pytest.approx(truth_b, abs=math.radians(1.0))
    kinds = [g.kind for g in p.goals]
    assert kinds == ["opponent_goal"]  # the yellow one ahead; ours is behind the robot
    assert p.goals[0].bearing_rad == pytest.approx(0.0, abs=math.radians(2.0))
    assert len(p.robots) == 1  # the opponent at (2.8, 1.0)
    r = p.robots[0]
    assert r.position is not None
    assert r.position.distance_to(Point(2.8, 1.0)) < 0.25


def test_the_camera_sees_from_the_robots_pose(config: Config) -> None:
    """Move the robot: the ball percept moves in the robot frame as geometry says."""
    w = scene(config)
    pose = Pose2D(-1.0, 0.5, -0.3)
    w.set_robot_pose("alpha", pose)
    cam = SyntheticCamera(w, "alpha", config.vision.cameras["front"].mount, seed=2)
    frame = cam.read()
    _, p = _pipeline(config).process(frame.yuv, camera="c", frame_index=0, stamp_s=0.0)
    rel = pose.to_local(BALL)
    assert p.ball is not None
    assert p.ball.position is not None
    assert p.ball.position.distance_to(rel) < 0.03 * math.hypot(rel.x_m, rel.y_m)


def test_colour_conversions() -> None:
    rng = np.random.default_rng(0)
    bgr = rng.integers(20, 235, size=(6, 8, 3), dtype=np.uint8)
    bgr[:, 1::2] = bgr[:, 0::2]  # pairs share colour, so 4:2:2 loses nothing
    assert np.abs(yuv_to_bgr(bgr_to_yuv(bgr)).astype(int) - bgr).max() <= 2
    # the fast integer path agrees with the exact float conversion within 2 steps
    from drivers.camera.colour import quantize, rgb_float_to_yuv, subsample_422

    noisy = rng.integers(0, 256, size=(10, 12, 3), dtype=np.uint8)
    exact = quantize(subsample_422(rgb_float_to_yuv(noisy[..., ::-1] / 255.0)))
    assert np.abs(bgr_to_yuv(noisy).astype(int) - exact).max() <= 2
    yuyv = np.array([10, 100, 20, 200, 30, 101, 40, 201], dtype=np.uint8)
    out = yuyv_to_yuv(yuyv, 4, 1)
    assert out[0, :, 0].tolist() == [10, 20, 30, 40]
    assert out[0, :, 1].tolist() == [100, 100, 101, 101]
    assert out[0, :, 2].tolist() == [200, 200, 201, 201]


def test_replay_of_files_and_a_video(tmp_path: Path, rendered_scene: np.ndarray) -> None:
    bgr = yuv_to_bgr(rendered_scene)
    cv2.imwrite(str(tmp_path / "a.png"), bgr)
    np.save(tmp_path / "b.npy", rendered_scene)
    src = ReplaySource(tmp_path)
    a, b = src.read(), src.read()
    assert (a.index, b.index) == (0, 1)
    # a PNG holds BGR: luma survives to rounding, chroma comes back shared by pixel pairs
    assert np.abs(a.yuv[..., 0].astype(int) - rendered_scene[..., 0]).max() <= 2
    pairs = rendered_scene[:, 0::2, 1:].astype(float) + rendered_scene[:, 1::2, 1:]
    assert np.abs(a.yuv[:, 0::2, 1:] - pairs / 2).max() <= 3
    np.testing.assert_array_equal(b.yuv, rendered_scene)
    with pytest.raises(EndOfStream):
        src.read()
    video = tmp_path / "v.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter.fourcc(*"MJPG"), 30, bgr.shape[1::-1])
    for _ in range(3):
        writer.write(bgr)
    writer.release()
    vs = ReplaySource(video, loop=True)
    frames = [vs.read() for _ in range(5)]  # loops after three
    vs.close()
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert frames[0].yuv.shape == rendered_scene.shape
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(CameraError, match="cannot read"):
        ReplaySource(tmp_path / "junk.png").read()
    with pytest.raises(CameraError, match="no such"):
        ReplaySource(tmp_path / "missing")


async def test_task_publishes_newest_stamped_percepts(config: Config) -> None:
    w = scene(config)
    clock = MonotonicClock()
    (task,) = build_camera_tasks(
        config.vision,
        clock,
        config_dir=Path("etc"),
        ball_radius_m=config.field.ball_radius_m,
        robot_radius_m=config.field.robot_radius_m,
        world=w,
        robot="alpha",
    )
    async with asyncio.timeout(TASK_TIMEOUT_S):
        await task.run(max_frames=3)
    p = task.latest
    assert p is not None
    assert p.ball is not None
    assert p.ball.position is not None
    assert p.ball.position.distance_to(BALL) < 0.05
    assert p.frame_index == 2
    assert task.fresh(p.stamp_s) is p
    assert task.fresh(p.stamp_s + config.vision.stale_after_s + 0.01) is None
    s = task.status()
    assert s["frames"] == 3
    assert s["state"] == "stopped"
    assert s["ball_seen"] is True
    assert s["median_processing_ms"] is not None


class _StuckOnce:
    """A camera whose first read hangs until released (a wedged IEEE 1394 bus)."""

    name = "stuck"

    def __init__(self, frame: np.ndarray) -> None:
        self.release = threading.Event()
        self.frame = frame
        self.reads = 0
        self.closed = False

    def read(self) -> Frame:
        self.reads += 1
        if self.reads == 1:
            self.release.wait(timeout=TASK_TIMEOUT_S)
        if self.reads > 2:
            raise EndOfStream("done")
        return Frame(self.frame, self.reads - 1)

    def close(self) -> None:
        self.closed = True


async def test_a_stalled_camera_is_counted_never_read_twice_at_once(
    config: Config, rendered_scene: np.ndarray
) -> None:
    src = _StuckOnce(rendered_scene)
    task = _task(config, src, MonotonicClock(), rate_hz=100.0, frame_timeout_s=0.02)
    async with asyncio.timeout(TASK_TIMEOUT_S):
        runner = asyncio.create_task(task.run())
        while task.timeouts < 2:  # noqa: ASYNC110 (polling a thread-driven counter)
            await asyncio.sleep(0.01)
        assert src.reads == 1
        assert task.status()["state"] == "stalled"
        src.release.set()
        await runner
    assert task.frames == 2
    assert src.reads == 3
    assert src.closed
    assert task.status()["state"] == "ended"


async def test_slow_processing_drops_periods_instead_of_queueing(
    config: Config, rendered_scene: np.ndarray
) -> None:
    class Slow:
        name = "slow"

        def __init__(self) -> None:
            self.n = 0

        def read(self) -> Frame:
            self.n += 1
            threading.Event().wait(0.03)  # 30 ms per frame against a 5 ms period
            return Frame(rendered_scene, self.n - 1)

        def close(self) -> None:
            pass

    task = _task(config, Slow(), MonotonicClock(), rate_hz=200.0, frame_timeout_s=1.0)
    async with asyncio.timeout(TASK_TIMEOUT_S):
        await task.run(max_frames=4)
    assert task.frames == 4
    assert task.dropped_periods >= 4  # about five periods pass per frame


async def test_two_cameras_run_side_by_side_in_one_task_group(config: Config) -> None:
    """A front and a rear camera: the rear one sees our own (blue) goal behind the robot."""
    import dataclasses

    from csfd.vision.config import CameraConfig

    front = config.vision.cameras["front"]
    rear = CameraConfig("synthetic", "", dataclasses.replace(front.mount, pan_rad=math.pi))
    vc = dataclasses.replace(config.vision, cameras={"front": front, "rear": rear})
    w = scene(config)
    tasks = build_camera_tasks(
        vc,
        MonotonicClock(),
        config_dir=Path("etc"),
        ball_radius_m=config.field.ball_radius_m,
        robot_radius_m=config.field.robot_radius_m,
        world=w,
        robot="alpha",
    )
    async with asyncio.timeout(TASK_TIMEOUT_S), asyncio.TaskGroup() as tg:
        for t in tasks:
            tg.create_task(t.run(max_frames=2), name=f"camera-{t.name}")
    f, r = (t.latest for t in tasks)
    assert f is not None
    assert r is not None
    assert [g.kind for g in f.goals] == ["opponent_goal"]
    assert [g.kind for g in r.goals] == ["own_goal"]
    assert r.goals[0].position is not None
    assert r.goals[0].position.x_m < -3.0
    assert r.ball is None  # the ball is ahead


async def test_an_absent_camera_is_retried_less_and_less_often_and_logged_once_each_way(
    config: Config, rendered_scene: np.ndarray, caplog: pytest.LogCaptureFixture
) -> None:
    from csfd.clock import VirtualClock
    from csfd.vision.task import CAMERA_RETRY_MAX_S, CAMERA_RETRY_S

    clock = VirtualClock(autojump=True)

    class AwayThenBack:
        """A camera that is unplugged for its first reads, then delivers two frames."""

        name = "away-then-back"

        def __init__(self, failures: int) -> None:
            self.failures = failures
            self.read_at_s: list[float] = []

        def read(self) -> Frame:
            self.read_at_s.append(clock.now_s())
            n = len(self.read_at_s)
            if n <= self.failures:
                raise CameraError("no such device")
            if n > self.failures + 2:
                raise EndOfStream("done")
            return Frame(rendered_scene, n)

        def close(self) -> None:
            pass

    src = AwayThenBack(failures=7)
    task = _task(config, src, clock, rate_hz=10.0, frame_timeout_s=1.0)
    with caplog.at_level("DEBUG", logger="csfd.vision.task"):
        async with asyncio.timeout(TASK_TIMEOUT_S):
            await task.run()
    gaps = np.diff(src.read_at_s[:8])
    expected = [min(CAMERA_RETRY_S * 2**i, CAMERA_RETRY_MAX_S) for i in range(7)]
    np.testing.assert_allclose(gaps, expected, atol=1e-6)
    assert task.errors == 7
    assert task.frames == 2
    warnings = [r for r in caplog.records if r.levelname == "WARNING"]
    backs = [r for r in caplog.records if "camera back" in r.getMessage()]
    assert len(warnings) == 1
    assert "camera lost" in warnings[0].getMessage()
    assert len(backs) == 1
    assert f"after {sum(expected):.1f} s" in backs[0].getMessage()
