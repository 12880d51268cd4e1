"""Synthetic camera: the time to render one frame of a match scene, compiled against the
numpy reference renderer on the same scene in the same run.

The scene: a robot at our half looking up the field at the ball, seven other robots (a 4 v 4)
and both goals in view or near it; the shipped front camera (320 x 240 by default), sensor
noise on. Medians over --frames frames (the reference over a tenth of them, at least 3); the
robot turns a little every frame, so no frame is a cache hit.
"""

from __future__ import annotations

import argparse
import json
import math
import time

from csfd.bench import median_us
from csfd.cliargs import add_config_dir, positive_int
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D

PLAYERS = (
    ("mate1", Pose2D(0.5, 1.2, 0.0)), ("mate2", Pose2D(-2.0, -1.0, 0.0)),
    ("keeper", Pose2D(-4.0, 0.0, 0.0)), ("them1", Pose2D(1.8, 0.4, math.pi)),
    ("them2", Pose2D(2.6, -1.1, math.pi)), ("them3", Pose2D(0.9, -0.6, math.pi)),
    ("their-keeper", Pose2D(4.1, 0.1, math.pi)),
)  # fmt: skip
ME = Pose2D(-1.2, 0.2, 0.05)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--frames", type=positive_int, default=200, help="timed frames (default 200)")
    p.add_argument("--supersample", type=positive_int, default=1, help="k x k rays per pixel")
    p.add_argument("--robot", default="alpha", help="whose front camera (etc/robots/NAME.toml)")
    add_config_dir(p)


def run(args: argparse.Namespace) -> int:
    # The renderers (numpy, numba, pymunk's world) only once the work starts.
    import numpy as np

    from csfd.sim.render import Renderer
    from csfd.sim.world import World
    from csfd.vision.mount import mount_camera

    config = load_config(args.config_dir, args.robot)
    mount = config.vision.cameras["front"].mount
    world = World(config.field)
    world.add_robot("me", ME)
    for name, where in PLAYERS:
        world.add_robot(name, where)
    world.ball = Point(0.6, 0.1)
    renderer = Renderer(
        mount_camera(mount), mount.width_px, mount.height_px,
        robot_height_m=mount.robot_height_m, supersample=args.supersample,
    )  # fmt: skip
    rng = np.random.default_rng(1)
    turn = iter(range(10**9))

    def pose() -> Pose2D:
        return Pose2D(ME.x_m, ME.y_m, ME.theta_rad + 1e-3 * next(turn))

    def compiled() -> None:
        renderer.render(world, pose(), ignore="me", rng=rng, noise_y=2.0, noise_uv=2.0)

    def reference() -> None:
        renderer.render_reference(world, pose(), ignore="me", rng=rng, noise_y=2.0, noise_uv=2.0)

    compiled()  # loads the compiled code (compiles it on a fresh install)
    t0 = time.process_time()
    compiled_us = median_us(compiled, args.frames)
    cpu_ms = (time.process_time() - t0) / args.frames * 1e3
    reference_us = median_us(reference, max(3, args.frames // 10))
    figures = {
        "frame": f"{mount.width_px}x{mount.height_px}",
        "supersample": args.supersample,
        "compiled_median_ms": round(compiled_us / 1e3, 3),
        "compiled_cpu_ms_mean": round(cpu_ms, 3),
        "reference_median_ms": round(reference_us / 1e3, 3),
        "ratio": round(compiled_us / reference_us, 4),
        "cameras_at_30_hz_per_core": int(1000.0 / (30.0 * compiled_us / 1e3)),
    }
    if args.json:
        print(json.dumps(figures))
        return 0
    print(
        f"synthetic camera, {figures['frame']} frame, supersample {args.supersample}: "
        f"compiled median {figures['compiled_median_ms']} ms (CPU {cpu_ms:.3f} ms); numpy "
        f"reference {figures['reference_median_ms']} ms; ratio {figures['ratio']}; one core "
        f"renders {figures['cameras_at_30_hz_per_core']} cameras at 30 Hz"
    )
    return 0
