"""`csfd vision`: run the vision pipeline on a frame and show what it found."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from csfd.cliargs import add_config_dir, add_plot, numbers
from csfd.errors import UsageError
from csfd.runinfo import with_run_info

if TYPE_CHECKING:
    from csfd.config import Config
    from csfd.vision.config import CameraConfig
    from csfd.vision.pipeline import VisionPercepts
    from drivers.camera.source import Frame


def configure(p: argparse.ArgumentParser) -> None:
    add_config_dir(p)
    p.add_argument("--robot", default="alpha")
    p.add_argument("--camera", default="front", help="camera name in [vision.cameras]")
    p.add_argument(
        "--source",
        default="synthetic",
        help='"synthetic", "opencv:DEV", "replay:PATH" or a path (default: %(default)s)',
    )
    p.add_argument("--calibration", type=Path, help="calibration TOML (default: the config's)")
    p.add_argument(
        "--pose",
        type=numbers(3, "X,Y,THETA"),
        default=(-1.0, 0.0, 0.0),
        metavar="X,Y,THETA",
        help="synthetic: robot pose in m and rad (default -1,0,0)",
    )
    p.add_argument(
        "--ball",
        type=numbers(2, "X,Y"),
        default=(0.5, -0.3),
        metavar="X,Y",
        help="synthetic: ball position on the field in m (default 0.5,-0.3)",
    )
    p.add_argument("--seed", type=int, default=1, help="synthetic: noise seed")
    p.add_argument("--json", action="store_true", help="print the detections as JSON")
    add_plot(p, "draw the frame and the regions found")
    p.set_defaults(handler=with_run_info(_run))  # --json carries the run metadata


def _run(args: argparse.Namespace) -> int:
    # The pipeline and the synthetic camera (numpy, OpenCV, numba) only once the work starts.
    from csfd.config import load_config
    from csfd.vision.pipeline import Pipeline
    from csfd.vision.segmentation import ColourTable
    from csfd.vision.task import load_camera_mapper

    cfg = load_config(args.config_dir, args.robot)
    vc = cfg.vision
    if args.camera not in vc.cameras:
        raise UsageError(f"no camera {args.camera!r}; configured: {', '.join(vc.cameras)}")
    cam = vc.cameras[args.camera]
    src = args.source
    if src not in ("synthetic",) and not src.startswith(("opencv:", "replay:")):
        src = f"replay:{Path(src).resolve()}"
    cam = dataclasses.replace(cam, source=src)
    if args.calibration is not None:
        cam = dataclasses.replace(cam, calibration=str(args.calibration.resolve()))
    source_name, frame = _one_frame(args, cfg, cam)
    pipeline = Pipeline(
        ColourTable(vc.colours),
        load_camera_mapper(cam, args.config_dir),
        ball_radius_m=cfg.field.ball_radius_m,
        robot_radius_m=cfg.field.robot_radius_m,
        opponent_goal=vc.opponent_goal,
    )
    seg, percepts = pipeline.process(
        frame.yuv, camera=source_name, frame_index=frame.index, stamp_s=0.0
    )
    if args.plot:
        from csfd.plotting.vision import frame_regions

        frame_regions(args.plot, frame.yuv, seg, percepts, pipeline.table)
    out = percepts.as_dict()
    out["regions"] = {
        name: [
            {
                "area_px": r.area_px,
                "cx_px": round(r.cx_px, 2),
                "cy_px": round(r.cy_px, 2),
                "box": [r.x_min, r.y_min, r.x_max, r.y_max],
            }
            for r in regions[:8]
        ]
        for name, regions in seg.regions.items()
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{source_name}: {frame.width_px}x{frame.height_px}, mapping {pipeline.mapper.method}"
        )
        _print_percepts(percepts)
    return 0


def _one_frame(args: argparse.Namespace, cfg: Config, cam: CameraConfig) -> tuple[str, Frame]:
    """The source's name and one frame of it (the synthetic camera: of a World with the
    robot at --pose and the ball at --ball)."""
    from csfd.model.geometry import Point, Pose2D
    from csfd.sim.world import World
    from csfd.vision.task import open_source
    from drivers.camera.source import CameraError

    world = None
    if cam.source == "synthetic":
        x, y, th = args.pose
        bx, by = args.ball
        world = World(cfg.field)
        world.add_robot(args.robot, Pose2D(x, y, th))
        world.ball = Point(bx, by)
    try:
        source = open_source(
            cfg.vision,
            cam,
            config_dir=args.config_dir,
            name=args.camera,
            world=world,
            robot=args.robot,
            seed=args.seed,
        )
        try:
            return source.name, source.read()
        finally:
            source.close()
    except CameraError as e:
        raise UsageError(str(e)) from None


def _print_percepts(percepts: VisionPercepts) -> None:
    for p in [percepts.ball, *percepts.goals, *percepts.robots]:
        if p is None:
            continue
        where = (
            "no mapping for its pixel"
            if p.position is None or p.distance_m is None or p.bearing_rad is None
            else f"at ({p.position.x_m:.3f}, {p.position.y_m:.3f}) m, distance "
            f"{p.distance_m:.3f} m, bearing {math.degrees(p.bearing_rad):.2f} deg"
        )
        print(f"{p.kind}: pixel ({p.u_px:.1f}, {p.v_px:.1f}), {p.area_px} px, {where}")
    if percepts.ball is None:
        print("ball: not seen")
