"""`csfd vision`: run the vision pipeline on a frame and show what it found."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from csfd.cli import add_config_dir
from csfd.config import load_config
from csfd.errors import UsageError
from csfd.model.geometry import Point, Pose2D
from csfd.sim.world import World
from csfd.vision.pipeline import Pipeline, VisionPercepts
from csfd.vision.segmentation import ColourTable, Segmentation
from csfd.vision.task import load_camera_mapper, open_source
from drivers.camera.colour import yuv_to_bgr
from drivers.camera.source import CameraError


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser("vision", help="segment one camera frame and map what it shows")
    add_config_dir(p)
    p.add_argument("--robot", default="alpha")
    p.add_argument("--camera", default="front", help="camera name in [vision.cameras]")
    p.add_argument(
        "--source",
        default="synthetic",
        help='"synthetic", "opencv:DEV", "replay:PATH" or a path (default: %(default)s)',
    )
    p.add_argument("--calibration", type=Path, help="calibration TOML (default: the config's)")
    p.add_argument("--pose", default="-1.0,0.0,0.0", help="synthetic: robot pose x,y,theta")
    p.add_argument("--ball", default="0.5,-0.3", help="synthetic: ball position x,y (field)")
    p.add_argument("--seed", type=int, default=1, help="synthetic: noise seed")
    p.add_argument("--json", action="store_true", help="print the detections as JSON")
    p.add_argument("--plot", type=Path, help="draw the frame and the regions found (PNG)")
    p.set_defaults(handler=_run)


def _floats(text: str, n: int, what: str) -> list[float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != n:
        raise UsageError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return v


def _run(args: argparse.Namespace) -> int:
    cfg = load_config(args.config_dir, args.robot)
    vc = cfg.vision
    if args.camera not in vc.cameras:
        raise UsageError(f"no camera {args.camera!r}; configured: {', '.join(vc.cameras)}")
    cam = vc.cameras[args.camera]
    src = args.source
    if src not in ("synthetic",) and not src.startswith(("opencv:", "replay:")):
        src = f"replay:{Path(src).resolve()}"
    import dataclasses

    cam = dataclasses.replace(cam, source=src)
    if args.calibration is not None:
        cam = dataclasses.replace(cam, calibration=str(args.calibration.resolve()))
    world = None
    if src == "synthetic":
        x, y, th = _floats(args.pose, 3, "--pose")
        bx, by = _floats(args.ball, 2, "--ball")
        world = World(cfg.field)
        world.add_robot(args.robot, Pose2D(x, y, th))
        world.ball = Point(bx, by)
    try:
        source = open_source(
            vc,
            cam,
            config_dir=args.config_dir,
            name=args.camera,
            world=world,
            robot=args.robot,
            seed=args.seed,
        )
        try:
            frame = source.read()
        finally:
            source.close()
    except CameraError as e:
        raise UsageError(str(e)) from None
    pipeline = Pipeline(
        ColourTable(vc.colours),
        load_camera_mapper(cam, args.config_dir),
        ball_radius_m=cfg.field.ball_radius_m,
        robot_radius_m=cfg.field.robot_radius_m,
        opponent_goal=vc.opponent_goal,
    )
    seg, percepts = pipeline.process(
        frame.yuv, camera=source.name, frame_index=frame.index, stamp_s=0.0
    )
    if args.plot:
        _plot(args.plot, frame.yuv, seg, percepts, pipeline.table)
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
            f"{source.name}: {frame.width_px}x{frame.height_px}, mapping {pipeline.mapper.method}"
        )
        for p in [percepts.ball, *percepts.goals, *percepts.robots]:
            if p is None:
                continue
            where = (
                "no mapping for its pixel"
                if p.position is None or p.distance_m is None or p.bearing_rad is None
                else f"at ({p.position.x_m:.3f}, {p.position.y_m:.3f}) m, distance "
                f"{p.distance_m:.3f} m, bearing {np.degrees(p.bearing_rad):.2f} deg"
            )
            print(f"{p.kind}: pixel ({p.u_px:.1f}, {p.v_px:.1f}), {p.area_px} px, {where}")
        if percepts.ball is None:
            print("ball: not seen")
    return 0


def _plot(
    path: Path, yuv: np.ndarray, seg: Segmentation, p: VisionPercepts, table: ColourTable
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.patches as patches
    import matplotlib.pyplot as plt

    ids = table.class_ids(yuv)
    palette = np.array([table.classes[n].display_rgb for n in table.names] + [[128, 0, 128]])
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    a.imshow(yuv_to_bgr(yuv)[..., ::-1])
    a.set_title("frame")
    b.imshow(palette[ids].astype(np.uint8))
    b.set_title("colour classes (purple: none)")
    for name, regions in seg.regions.items():
        if name in ("green", "white"):
            continue
        for r in regions[:4]:
            for ax in (a, b):
                ax.add_patch(
                    patches.Rectangle(
                        (r.x_min - 0.5, r.y_min - 0.5),
                        r.x_max - r.x_min + 1,
                        r.y_max - r.y_min + 1,
                        fill=False,
                        ec="red",
                        lw=1,
                    )
                )
    for q in [p.ball, *p.goals, *p.robots]:
        if q is not None and q.distance_m is not None and q.bearing_rad is not None:
            a.annotate(
                f"{q.kind}\n{q.distance_m:.2f} m {np.degrees(q.bearing_rad):.1f}°",
                (q.u_px, q.v_px),
                color="red",
                fontsize=7,
            )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
