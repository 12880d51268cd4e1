"""The example inputs of `csfd calibrate tsai|delaunay|colours` (etc/calibration/examples/),
made from the configured front camera's synthetic model:

* `tsai-points.txt`: Willson's `xw yw zw Xf Yf` lines, the floor points of a 9 x 9 grid that
  the camera sees, in the robot frame (metres), and their pixels through the camera model,
  with 0.2 px of noise;
* `delaunay-samples.csv`: `u_px,v_px,x_m,y_m`, the ball's image centre at rings in front
  of the robot (the paper's interpolation samples, thinned out);
* `colours-frame.png` and `colours-mask.png`: a rendered frame (no sensor noise, so the file
  stays small) with the ball 1.5 m ahead, and a mask marking the ball's pixels (a disc a
  little inside its projected outline).

    python -m csfd.tools.calibration_examples [--config-dir etc] [OUT_DIR]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import numpy as np

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.render import Renderer
from csfd.sim.world import World
from csfd.vision.delaunay import write_samples
from csfd.vision.mount import mount_camera
from drivers.camera.colour import yuv_to_bgr

REPO = Path(__file__).resolve().parents[2]
OUT_DIR = REPO / "etc" / "calibration" / "examples"
SEED = 18
PIXEL_NOISE_PX = 0.2
ROBOT_POSE = Pose2D(-3.0, 0.0, 0.0)  # looking down the field, the ball in front
BALL_AHEAD_M = 1.5
MASK_INSET_PX = 1.5  # the mask stays inside the ball's outline, as a careful marker's does
BORDER_PX = 4.0  # a dot or ball this near the image border is not measured


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out_dir", nargs="?", type=Path, default=OUT_DIR)
    p.add_argument("--config-dir", type=Path, default=REPO / "etc")
    args = p.parse_args(argv)
    cfg = load_config(args.config_dir, "alpha")
    mount = cfg.vision.cameras["front"].mount
    cam = mount_camera(mount)
    rng = np.random.default_rng(SEED)
    out: Path = args.out_dir
    out.mkdir(parents=True, exist_ok=True)

    xs, ys = np.meshgrid(np.linspace(0.6, 3.0, 9), np.linspace(-0.8, 0.8, 9))
    floor = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    image = cam.world_to_image(floor)
    floor = floor[_inside(image, mount.width_px, mount.height_px)]
    px = cam.world_to_image(floor) + rng.normal(0.0, PIXEL_NOISE_PX, (len(floor), 2))
    lines = ["# xw yw zw (m, robot frame)  Xf Yf (px): floor points of the front camera"]
    lines += [
        f"{w[0]:.3f} {w[1]:.3f} {w[2]:.3f} {u:.3f} {v:.3f}"
        for w, (u, v) in zip(floor, px, strict=True)
    ]
    (out / "tsai-points.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")

    r_ball = cfg.field.ball_radius_m
    ring = [
        (d * math.cos(b), d * math.sin(b))
        for d in 0.5 * 1.3 ** np.arange(8)
        for b in np.radians(np.linspace(-30, 30, 5))
    ]
    centres = np.array([(x, y, r_ball) for x, y in ring])
    image = cam.world_to_image(centres)
    seen = _inside(image, mount.width_px, mount.height_px)
    write_samples(out / "delaunay-samples.csv", image[seen], centres[seen, :2])

    world = World(cfg.field)
    world.add_robot("me", ROBOT_POSE)
    world.ball = ROBOT_POSE.to_field(Point(BALL_AHEAD_M, 0.0))
    renderer = Renderer(
        cam, mount.width_px, mount.height_px, robot_height_m=mount.robot_height_m, supersample=2
    )
    yuv = renderer.render(world, ROBOT_POSE, ignore="me", rng=rng, noise_y=0.0, noise_uv=0.0)
    cv2.imwrite(str(out / "colours-frame.png"), yuv_to_bgr(yuv))
    centre = np.array([[BALL_AHEAD_M, 0.0, r_ball], [BALL_AHEAD_M, r_ball, r_ball]])
    (u, v), edge = cam.world_to_image(centre)
    radius_px = float(np.hypot(*(edge - (u, v)))) - MASK_INSET_PX
    mask = np.zeros((mount.height_px, mount.width_px), np.uint8)
    cv2.circle(mask, (round(u), round(v)), max(1, round(radius_px)), 255, -1)
    cv2.imwrite(str(out / "colours-mask.png"), mask)
    for name in sorted(q.name for q in out.iterdir()):
        print(f"wrote {out / name}")
    return 0


def _inside(pixels: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
    """Which pixels a camera can measure: in the image, away from its border."""
    u, v = pixels[:, 0], pixels[:, 1]
    with np.errstate(invalid="ignore"):  # NaN: behind the camera
        return (
            (u >= BORDER_PX)
            & (u < width_px - BORDER_PX)
            & (v >= BORDER_PX)
            & (v < height_px - BORDER_PX)
        )


if __name__ == "__main__":
    raise SystemExit(main())
