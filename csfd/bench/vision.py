"""Vision pipeline time per frame against a plain OpenCV baseline (--accuracy: figure 3).

Timing: the whole pipeline (LUT classification, regions of every class, mapping of the ball,
goals and robots) on rendered 320 x 240 and 640 x 480 scenes, beside `cv2.inRange` plus
`connectedComponentsWithStats` per class measured in the same run; medians over many frames,
thread CPU time. Accuracy: csfd.vision.accuracy (both mapping methods on synthetic images).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from csfd.cliargs import add_config_dir, add_plot, positive_int
from csfd.config import Config, load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.render import Renderer
from csfd.sim.world import World
from csfd.vision import accuracy
from csfd.vision.calibration import TsaiMapper
from csfd.vision.config import CameraMount
from csfd.vision.mount import mount_camera
from csfd.vision.pipeline import Pipeline
from csfd.vision.segmentation import ColourTable, baseline_segment

# The accuracy study's extra centroid noise: the 1 px, and none (the method's own error).
NOISE_LEVELS_PX = (1.0, 0.0)


def _emit(line: str) -> None:
    """Command output (this module is the `csfd bench vision` command)."""
    sys.stdout.write(line + "\n")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--frames", type=positive_int, default=300, help="timed frames per size")
    p.add_argument("--accuracy", action="store_true", help="the paper's figure 3 instead")
    add_plot(p, "accuracy plot (PNG), with --accuracy")
    p.add_argument(
        "--samples-out", type=Path, help="with --accuracy: write the interpolation's samples (CSV)"
    )
    add_config_dir(p)


def _median_ms(fn: object, frames: list[np.ndarray], n: int) -> float:
    times = []
    for i in range(n):
        img = frames[i % len(frames)]
        t0 = time.thread_time_ns()
        fn(img)  # type: ignore[operator]
        times.append((time.thread_time_ns() - t0) / 1e6)
    return statistics.median(times)


def run(args: argparse.Namespace) -> int:
    cfg = load_config(args.config_dir, "alpha")  # any robot: only shared sections are used
    return _accuracy(args, cfg) if args.accuracy else _timing(args, cfg)


def _accuracy(args: argparse.Namespace, cfg: Config) -> int:
    """The paper's figure 3: bearing and distance errors of both mapping methods."""
    colours = dict(cfg.vision.colours)
    mount = next(iter(cfg.vision.cameras.values())).mount
    by_noise, info = accuracy.evaluate_noise_levels(
        cfg.field,
        mount,
        colours,
        NOISE_LEVELS_PX,
        distances_m=tuple(float(d) for d in np.arange(0.5, 5.01, 0.25)),
        bearings_deg=(-25.0, -15.0, -5.0, 5.0, 15.0, 25.0),
        supersample=2,
        seed=7,
        samples_out=args.samples_out,
    )
    if args.plot:
        from csfd.plotting.vision import accuracy_curves

        accuracy_curves(args.plot, by_noise[NOISE_LEVELS_PX[0]])
    if args.json:
        _emit(
            json.dumps(
                {
                    "setup": info,
                    "by_centroid_noise_px": {
                        str(k): [dataclasses.asdict(r) for r in v] for k, v in by_noise.items()
                    },
                }
            )
        )
        return 0
    _emit(f"set-up: {json.dumps(info)}")
    for noise, rows in by_noise.items():
        _emit(f"\nball centroid with {noise:g} px Gaussian noise (mean absolute errors):")
        _emit(
            "distance_m  n  tsai_bearing_deg tsai_distance_%"
            "  interp_bearing_deg interp_distance_%  interp_outside"
        )
        for r in rows:
            _emit(
                f"{r.distance_m:10.2f} {r.n:2d} {r.tsai_bearing_deg:16.3f}"
                f" {r.tsai_distance_pct:15.2f} {r.delaunay_bearing_deg:19.3f}"
                f" {r.delaunay_distance_pct:17.2f} {r.delaunay_outside:15d}"
            )
    return 0


def _frames(cfg: Config, mount: CameraMount) -> list[np.ndarray]:
    """Eight rendered frames of a two-robot scene with the ball moving, for the timing."""
    world = World(cfg.field)
    world.add_robot("me", Pose2D(-1.0, 0.0, 0.0))
    world.add_robot("other", Pose2D(1.5, 0.8, 0.0))
    renderer = Renderer(
        mount_camera(mount), mount.width_px, mount.height_px,
        robot_height_m=mount.robot_height_m, supersample=1,
    )  # fmt: skip
    rng = np.random.default_rng(0)
    frames = []
    for k in range(8):
        world.ball = Point(0.5 + 0.3 * k, 0.4 * math.sin(k))
        frames.append(
            renderer.render(
                world, Pose2D(-1.0, 0.0, 0.0), ignore="me", rng=rng, noise_y=2, noise_uv=2
            )
        )
    return frames


def _timing(args: argparse.Namespace, cfg: Config) -> int:
    """The pipeline's thread CPU per frame against the OpenCV baseline, at two sizes."""
    colours = dict(cfg.vision.colours)
    out = {}
    for w, h in ((320, 240), (640, 480)):
        mount = dataclasses.replace(
            next(iter(cfg.vision.cameras.values())).mount, width_px=w, height_px=h
        )
        cam = mount_camera(mount)
        frames = _frames(cfg, mount)
        pipe = Pipeline(
            ColourTable(colours),
            TsaiMapper(cam),
            ball_radius_m=cfg.field.ball_radius_m,
            robot_radius_m=cfg.field.robot_radius_m,
            opponent_goal=cfg.vision.opponent_goal,
        )

        def ours(img: np.ndarray, pipe: Pipeline = pipe) -> None:
            pipe.process(img, camera="bench", frame_index=0, stamp_s=0.0)

        def base(img: np.ndarray) -> None:
            baseline_segment(img, colours)

        for fn in (ours, base):  # warm up
            _median_ms(fn, frames, 20)
        a = _median_ms(ours, frames, args.frames)
        b = _median_ms(base, frames, args.frames)
        out[f"{w}x{h}"] = {
            "pipeline_ms": round(a, 4),
            "opencv_baseline_ms": round(b, 4),
            "ratio": round(a / b, 3),
            "two_cameras_30hz_core_pct": round(2 * 30 * a / 10, 2),
        }
    if args.json:
        _emit(json.dumps({"classes": len(colours), "sizes": out}))
    else:
        _emit(
            f"{len(colours)} colour classes, median thread CPU per frame over {args.frames} frames"
        )
        for size, f in out.items():
            _emit(
                f"{size}: pipeline {f['pipeline_ms']:.3f} ms, OpenCV baseline "
                f"{f['opencv_baseline_ms']:.3f} ms, ratio {f['ratio']:.2f}, "
                f"two 30 Hz cameras {f['two_cameras_30hz_core_pct']:.1f} % of a core"
            )
    return 0
