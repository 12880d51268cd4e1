"""The paper's figure 3 on synthetic images: ball bearing and distance accuracy of both methods.

Set-up, like the paper's (section 3.3):

* The true camera has a second radial distortion term (kappa2) that Tsai's model lacks.
* Tsai: intrinsics from rendered images of a small dot matrix at three heights near the
  robot (non-coplanar, full optimization), extrinsics from a rendered image of a large dot
  matrix on the field in front of the robot covering only the near field (0.6 to 1.6 m);
  dot centres are blob centroids (biased a little: a disc's image is not centred on the
  image of its centre), and each board lies off its nominal pose by a few millimetres and
  a few tenths of a degree (BOARD_*), as a board laid by hand on a carpet does.
* Interpolation: snapshots of the ball at sample positions, denser near the robot, segmented
  from rendered noisy images; their centroids are the Delaunay samples.
* Evaluation: the ball at distances 0.5 to 5 m and several bearings (between the sample
  positions), rendered with sensor noise; the measured centroid gets another 1 px of
  Gaussian noise. Errors are |bearing error| and |distance error| / distance, per distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.progress import track
from csfd.sim.render import Renderer
from csfd.sim.target_image import render_dot_target, small_rotation
from csfd.sim.world import World
from csfd.vision import tsai, tsai_calibration
from csfd.vision.calibration import DelaunayMapper, TsaiMapper
from csfd.vision.config import CameraMount, ColourClass
from csfd.vision.delaunay import DelaunayMap, write_samples
from csfd.vision.dot_target import calibrate_from_target_image, find_dots
from csfd.vision.mount import mount_camera
from csfd.vision.segmentation import ColourTable

FloatArray = npt.NDArray[np.float64]

ROBOT_POSE = Pose2D(-3.5, 0.0, 0.0)  # near our goal, looking down the field
DOT_RADIUS_M = 0.015
# How far a board lies off its nominal pose (1 sigma): laid by hand on a carpet.
BOARD_SHIFT_M = 0.005
BOARD_YAW_DEG = 0.3
BOARD_TILT_DEG = 0.3
CENTROID_NOISE_PX = 1.0
KAPPA2_PER_MM4 = 2.0e-4  # the truth's extra distortion (a few px at the corners)


@dataclass(frozen=True, slots=True)
class AccuracyRow:
    distance_m: float
    n: int
    tsai_bearing_deg: float
    tsai_distance_pct: float
    delaunay_bearing_deg: float
    delaunay_distance_pct: float
    delaunay_outside: int  # evaluation balls outside the samples' hull (no answer)


def calibrate_tsai(
    mount: CameraMount, rng: np.random.Generator, kappa2: float = KAPPA2_PER_MM4
) -> tuple[tsai.TsaiCamera, int, int]:
    """Tsai from rendered images of dot targets, as the paper did it: intrinsics from a small
    board at three heights near the robot, extrinsics from a large board on the field in
    front of the robot (the near field only). Returns the camera and the dot counts used."""
    truth = mount_camera(mount)  # the renderer adds kappa2, which no Tsai model has
    nominal = truth
    w, h = mount.width_px, mount.height_px

    def board(xs: FloatArray, ys: FloatArray, z: float) -> FloatArray:
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)

    def shoot(dots: FloatArray) -> npt.NDArray[np.uint8]:
        tilt = math.radians(BOARD_TILT_DEG)
        angles = rng.normal(scale=[tilt, tilt, math.radians(BOARD_YAW_DEG)])
        placement = (
            small_rotation(*angles),
            rng.normal(scale=[BOARD_SHIFT_M, BOARD_SHIFT_M, 0.0]),
        )
        return render_dot_target(
            truth,
            w,
            h,
            dots,
            dot_radius=DOT_RADIUS_M,
            kappa2_per_mm4=kappa2,
            rng=rng,
            noise_y=2.0,
            placement=placement,
        )

    worlds, pixels = [], []
    for z in (0.0, 0.1, 0.2):  # the small board on stands of three heights
        dots = board(np.linspace(0.7, 1.3, 7), np.linspace(-0.3, 0.3, 7), z)
        wd, px = find_dots(shoot(dots), dots, nominal, max_offset_px=4.0)
        worlds.append(wd)
        pixels.append(px)
    small = tsai.CalibrationData(np.concatenate(worlds), np.concatenate(pixels))
    intrinsic = tsai_calibration.calibrate_noncoplanar(
        small, truth.constants, cx_px=(w - 1) / 2, cy_px=(h - 1) / 2, full=True
    )
    large = board(np.linspace(0.6, 1.6, 11), np.linspace(-0.5, 0.5, 11), 0.0)
    cam, used = calibrate_from_target_image(shoot(large), large, intrinsic)
    return cam, small.n, used


def _ball_centroid(
    renderer: Renderer,
    world: World,
    table: ColourTable,
    ball_robot: Point,
    rng: np.random.Generator,
) -> tuple[float, float] | None:
    world.ball = ROBOT_POSE.to_field(ball_robot)
    yuv = renderer.render(world, ROBOT_POSE, ignore="me", rng=rng, noise_y=2.0, noise_uv=2.0)
    r = table.segment(yuv).largest("orange")
    if r is None:
        return None
    return r.cx_px, r.cy_px


def sample_positions() -> list[Point]:
    """Where the ball is put for the interpolation's samples: rings denser near the robot."""
    out = []
    for d in 0.45 * 1.12 ** np.arange(24):  # 0.45 m .. 6.2 m, rings 12 % apart
        for b_deg in np.linspace(-32, 32, 13):
            b = math.radians(float(b_deg))
            out.append(Point(d * math.cos(b), d * math.sin(b)))
    return out


def evaluate(
    geometry: FieldGeometry,
    mount: CameraMount,
    colours: dict[str, ColourClass],
    *,
    distances_m: tuple[float, ...] = tuple(np.arange(0.5, 5.01, 0.25)),
    bearings_deg: tuple[float, ...] = (-25.0, -15.0, -5.0, 5.0, 15.0, 25.0),
    supersample: int = 2,
    seed: int = 7,
    centroid_noise_px: float = CENTROID_NOISE_PX,
) -> tuple[list[AccuracyRow], dict[str, object]]:
    """The study for one centroid-noise level."""
    by_noise, info = evaluate_noise_levels(
        geometry,
        mount,
        colours,
        (centroid_noise_px,),
        distances_m=distances_m,
        bearings_deg=bearings_deg,
        supersample=supersample,
        seed=seed,
    )
    info["centroid_noise_px"] = centroid_noise_px
    return by_noise[centroid_noise_px], info


def evaluate_noise_levels(
    geometry: FieldGeometry,
    mount: CameraMount,
    colours: dict[str, ColourClass],
    noise_levels_px: tuple[float, ...],
    *,
    distances_m: tuple[float, ...],
    bearings_deg: tuple[float, ...],
    supersample: int,
    seed: int,
    samples_out: Path | None = None,
) -> tuple[dict[float, list[AccuracyRow]], dict[str, object]]:
    """One calibration, one set of samples and one set of rendered balls; the measured
    centroids then get each level of extra Gaussian noise."""
    rng = np.random.default_rng(seed)
    truth = mount_camera(mount)
    renderer = Renderer(
        truth,
        mount.width_px,
        mount.height_px,
        robot_height_m=mount.robot_height_m,
        supersample=supersample,
        kappa2_per_mm4=KAPPA2_PER_MM4,
    )
    world = World(geometry)
    world.add_robot("me", ROBOT_POSE)
    table = ColourTable(colours)
    r_ball = geometry.ball_radius_m

    cam, n_small, n_large = calibrate_tsai(mount, rng)
    tsai_map = TsaiMapper(cam)
    img, fld = [], []
    for p in track(sample_positions(), "rendering the calibration samples"):
        c = _ball_centroid(renderer, world, table, p, rng)
        if c is not None:
            img.append(c)
            fld.append((p.x_m, p.y_m))
    dmap = DelaunayMapper(DelaunayMap(np.array(img), np.array(fld)))
    if samples_out is not None:  # for `csfd calibrate delaunay --samples` (the paper's fig. 2)
        write_samples(samples_out, np.array(img), np.array(fld))
    seen = _test_balls(renderer, world, table, distances_m, bearings_deg, rng)
    out = {
        noise: _error_rows(seen, tsai_map, dmap, r_ball, noise, rng) for noise in noise_levels_px
    }
    info: dict[str, object] = {
        "samples": len(img),
        "tsai_f_mm": cam.f_mm,
        "true_f_mm": truth.f_mm,
        "tsai_optical_axis_error_deg": math.degrees(
            math.acos(float(np.clip(cam.rotation[2] @ truth.rotation[2], -1.0, 1.0)))
        ),
        "kappa2_per_mm4": KAPPA2_PER_MM4,
        "board_shift_m": BOARD_SHIFT_M,
        "board_yaw_deg": BOARD_YAW_DEG,
        "board_tilt_deg": BOARD_TILT_DEG,
        "intrinsic_dots": n_small,
        "extrinsic_dots": n_large,
    }
    return out, info


# The test balls seen at each distance: (bearing in rad, the ball's centroid in pixels).
Seen = dict[float, list[tuple[float, tuple[float, float]]]]


def _test_balls(
    renderer: Renderer,
    world: World,
    table: ColourTable,
    distances_m: tuple[float, ...],
    bearings_deg: tuple[float, ...],
    rng: np.random.Generator,
) -> Seen:
    """The rendered test balls' centroids at each distance and bearing (those seen)."""
    seen: Seen = {}
    for d in track(distances_m, "rendering the test balls"):
        seen[d] = []
        for b_deg in bearings_deg:
            b = math.radians(b_deg)
            c = _ball_centroid(renderer, world, table, Point(d * math.cos(b), d * math.sin(b)), rng)
            if c is not None:
                seen[d].append((b, c))
    return seen


def _error_rows(
    seen: Seen,
    tsai_map: TsaiMapper,
    dmap: DelaunayMapper,
    r_ball: float,
    noise_px: float,
    rng: np.random.Generator,
) -> list[AccuracyRow]:
    """Both methods' mean errors per distance, with `noise_px` added to every centroid."""
    rows = []
    for d, balls in seen.items():
        errs: dict[str, list[float]] = {"tb": [], "td": [], "db": [], "dd": []}
        outside = 0
        for b, c in balls:
            px = np.array([c]) + rng.normal(scale=noise_px, size=(1, 2))
            for key, mapper in (("t", tsai_map), ("d", dmap)):
                xy = mapper.ball(px, r_ball)[0]
                if not np.all(np.isfinite(xy)):
                    outside += key == "d"
                    continue
                errs[key + "b"].append(abs(math.degrees(math.atan2(xy[1], xy[0]) - b)))
                errs[key + "d"].append(abs(math.hypot(xy[0], xy[1]) - d) / d * 100.0)
        rows.append(
            AccuracyRow(
                float(d),
                len(balls),
                _mean(errs["tb"]),
                _mean(errs["td"]),
                _mean(errs["db"]),
                _mean(errs["dd"]),
                outside,
            )
        )
    return rows


def _mean(v: list[float]) -> float:
    return float(np.mean(v)) if v else float("nan")
