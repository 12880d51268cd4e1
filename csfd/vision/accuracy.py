"""The paper's figure 3 on synthetic images: ball bearing and distance accuracy of both methods.

Set-up, like the paper's (section 3.3):

* The true camera has a second radial distortion term (kappa2) that Tsai's model lacks.
* Tsai: intrinsics from a small dot matrix at three heights near the robot (non-coplanar,
  full optimization), extrinsics from a large dot matrix on the field in front of the robot
  covering only the near field (0.6 to 1.6 m); dot centres measured with 0.3 px noise.
* Interpolation: snapshots of the ball at sample positions, denser near the robot, segmented
  from rendered noisy images; their centroids are the Delaunay samples.
* Evaluation: the ball at distances 0.5 to 5 m and several bearings (between the sample
  positions), rendered with sensor noise; the measured centroid gets another 1 px of
  Gaussian noise. Errors are |bearing error| and |distance error| / distance, per distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim.world import World
from csfd.vision import tsai
from csfd.vision.calibration import DelaunayMapper, TsaiMapper
from csfd.vision.config import CameraMount, ColourClass
from csfd.vision.delaunay import DelaunayMap
from csfd.vision.segmentation import ColourTable
from csfd.vision.synthetic import Renderer, mount_camera

FloatArray = npt.NDArray[np.float64]

ROBOT_POSE = Pose2D(-3.5, 0.0, 0.0)  # near our goal, looking down the field
DOT_NOISE_PX = 0.3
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


def _project_truth(cam: tsai.TsaiCamera, kappa2: float, world: FloatArray) -> FloatArray:
    """Forward projection with kappa1 and kappa2 (Newton on Ru = Rd (1 + k1 Rd^2 + k2 Rd^4))."""
    c = cam.world_to_camera(world)
    xu, yu = cam.f_mm * c[:, 0] / c[:, 2], cam.f_mm * c[:, 1] / c[:, 2]
    ru = np.hypot(xu, yu)
    rd = ru.copy()
    k1 = cam.kappa1_per_mm2
    for _ in range(50):
        g = rd * (1 + k1 * rd**2 + kappa2 * rd**4) - ru
        rd = rd - g / (1 + 3 * k1 * rd**2 + 5 * kappa2 * rd**4)
    s = np.where(ru > 0, rd / np.where(ru > 0, ru, 1.0), 1.0)
    xf = cam.sx * xu * s / cam.constants.dpx_mm + cam.cx_px
    yf = yu * s / cam.constants.dpy_mm + cam.cy_px
    return np.stack([xf, yf], axis=1)


def calibrate_tsai(
    mount: CameraMount, rng: np.random.Generator, kappa2: float = KAPPA2_PER_MM4
) -> tsai.TsaiCamera:
    truth = mount_camera(mount)
    w, h = mount.width_px, mount.height_px

    def visible(world: FloatArray) -> tsai.CalibrationData:
        img = _project_truth(truth, kappa2, world)
        ok = (img[:, 0] >= 0) & (img[:, 0] < w) & (img[:, 1] >= 0) & (img[:, 1] < h)
        noisy = img[ok] + rng.normal(scale=DOT_NOISE_PX, size=img[ok].shape)
        return tsai.CalibrationData(world[ok], noisy)

    # small dot matrix (0.6 x 0.6 m, 7 x 7 dots) at three heights, close to the robot
    xs, ys = np.meshgrid(np.linspace(0.7, 1.3, 7), np.linspace(-0.3, 0.3, 7))
    small = np.concatenate(
        [np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], axis=1) for z in (0.0, 0.1, 0.2)]
    )
    intrinsic = tsai.calibrate_noncoplanar(
        visible(small), truth.constants, cx_px=(w - 1) / 2, cy_px=(h - 1) / 2, full=True
    )
    # large dot matrix on the field in front of the robot: the near field only
    xs, ys = np.meshgrid(np.linspace(0.6, 1.6, 11), np.linspace(-0.5, 0.5, 11))
    large = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    return tsai.calibrate_extrinsic(visible(large), intrinsic)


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

    cam = calibrate_tsai(mount, rng)
    tsai_map = TsaiMapper(cam)
    img, fld = [], []
    for p in sample_positions():
        c = _ball_centroid(renderer, world, table, p, rng)
        if c is not None:
            img.append(c)
            fld.append((p.x_m, p.y_m))
    dmap = DelaunayMapper(DelaunayMap(np.array(img), np.array(fld)))

    rows = []
    for d in distances_m:
        errs: dict[str, list[float]] = {"tb": [], "td": [], "db": [], "dd": []}
        outside = 0
        n = 0
        for b_deg in bearings_deg:
            b = math.radians(b_deg)
            truth_p = Point(d * math.cos(b), d * math.sin(b))
            c = _ball_centroid(renderer, world, table, truth_p, rng)
            if c is None:
                continue
            n += 1
            px = np.array([c]) + rng.normal(scale=centroid_noise_px, size=(1, 2))
            for key, mapper in (("t", tsai_map), ("d", dmap)):
                xy = mapper.ball(px, r_ball)[0]
                if not np.all(np.isfinite(xy)):
                    outside += key == "d"
                    continue
                dist = math.hypot(xy[0], xy[1])
                bearing = math.atan2(xy[1], xy[0])
                errs[key + "b"].append(abs(math.degrees(bearing - b)))
                errs[key + "d"].append(abs(dist - d) / d * 100.0)
        rows.append(
            AccuracyRow(
                float(d),
                n,
                _mean(errs["tb"]),
                _mean(errs["td"]),
                _mean(errs["db"]),
                _mean(errs["dd"]),
                outside,
            )
        )
    info: dict[str, object] = {
        "samples": len(img),
        "tsai_f_mm": cam.f_mm,
        "true_f_mm": truth.f_mm,
        "tsai_pitch_error_deg": math.degrees(
            math.acos(float(np.clip(cam.rotation[2] @ truth.rotation[2], -1.0, 1.0)))
        ),
        "kappa2_per_mm4": KAPPA2_PER_MM4,
        "centroid_noise_px": centroid_noise_px,
        "dot_noise_px": DOT_NOISE_PX,
    }
    return rows, info


def _mean(v: list[float]) -> float:
    return float(np.mean(v)) if v else float("nan")


def plot(rows: list[AccuracyRow], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = [r.distance_m for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(d, [r.delaunay_bearing_deg for r in rows], "o-", label="interpolation")
    a.plot(d, [r.tsai_bearing_deg for r in rows], "s--", label="Tsai")
    a.set(xlabel="ball distance [m]", ylabel="mean |bearing error| [deg]", title="(a) direction")
    b.plot(d, [r.delaunay_distance_pct for r in rows], "o-", label="interpolation")
    b.plot(d, [r.tsai_distance_pct for r in rows], "s--", label="Tsai")
    b.set(xlabel="ball distance [m]", ylabel="mean |distance error| [%]", title="(b) distance")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
