"""Tsai's camera model (11 parameters), as Reg Willson implemented it (v3.0b3).

The model (docs/reference/vision.md section 2):

* camera = R . world + T, with R = Rz(Rz) . Ry(Ry) . Rx(Rx) (roll-pitch-yaw after Paul);
* undistorted sensor point Xu = f xc / zc, Yu = f yc / zc (mm on the sensor);
* radial distortion from distorted to undistorted: Xu = Xd (1 + kappa1 rho^2);
* frame buffer: Xf = sx Xd / dpx + Cx, Yf = Yd / dpy + Cy (pixels).

Here: the model, the mapping from a pixel to a world plane that the robot uses, the
calibration data, Willson's four error measures and his file formats. The calibration
itself (Willson's stages and Levenberg-Marquardt) is csfd.vision.tsai_calibration.

World units are whatever the calibration points use (Willson's data: mm; our robot: m);
f and kappa1 are in sensor millimetres. Everything is pure numpy: no I/O besides the
small file readers at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from csfd.vision.number_rows import read_number_rows

FloatArray = npt.NDArray[np.float64]

MIN_POINTS_BASIC_COPLANAR = 5
MIN_POINTS_BASIC_NONCOPLANAR = 7
MIN_POINTS_FULL = 11


class CalibrationError(ValueError):
    """The calibration data cannot give a camera model (too few points, degenerate, ...)."""


# ---------------------------------------------------------------------------------------------
# Model


@dataclass(frozen=True, slots=True)
class CameraConstants:
    """The fixed constants of a camera and frame grabber (Willson's camera_parameters)."""

    ncx: float  # sensor elements in the camera's x direction
    nfx: float  # pixels in a frame-grabber row
    dx_mm: float  # centre-to-centre distance of sensor elements in x
    dy_mm: float
    dpx_mm: float  # effective x size of a frame-grabber pixel: dx * ncx / nfx
    dpy_mm: float

    @staticmethod
    def from_sensor(ncx: float, nfx: float, dx_mm: float, dy_mm: float) -> CameraConstants:
        return CameraConstants(ncx, nfx, dx_mm, dy_mm, dx_mm * ncx / nfx, dy_mm)


# Willson's Photometrics Star I constants, used by his sample data.
PHOTOMETRICS_STAR_I = CameraConstants(576.0, 576.0, 0.023, 0.023, 0.023, 0.023)


@dataclass(frozen=True, slots=True)
class TsaiCamera:
    """A calibrated camera: the constants, 5 intrinsic and 6 extrinsic parameters."""

    constants: CameraConstants
    cx_px: float
    cy_px: float
    sx: float
    f_mm: float
    kappa1_per_mm2: float
    tx: float
    ty: float
    tz: float
    rx_rad: float
    ry_rad: float
    rz_rad: float

    @property
    def rotation(self) -> FloatArray:
        return rpy_matrix(self.rx_rad, self.ry_rad, self.rz_rad)

    @property
    def translation(self) -> FloatArray:
        return np.array([self.tx, self.ty, self.tz])

    @property
    def centre(self) -> FloatArray:
        """The camera's optical centre in world coordinates: -R^T T."""
        return np.asarray(-self.rotation.T @ self.translation, dtype=np.float64)

    # -- world -> image --------------------------------------------------------------------

    def world_to_camera(self, world: FloatArray) -> FloatArray:
        w = np.asarray(world, dtype=np.float64).reshape(-1, 3)
        return np.asarray(w @ self.rotation.T + self.translation, dtype=np.float64)

    def world_to_image(self, world: FloatArray) -> FloatArray:
        """Pixels (Xf, Yf) of world points, (N, 3) -> (N, 2). Points behind the camera or
        beyond the barrel-distortion limit give NaN."""
        c = self.world_to_camera(world)
        with np.errstate(divide="ignore", invalid="ignore"):
            xu = self.f_mm * c[:, 0] / c[:, 2]
            yu = self.f_mm * c[:, 1] / c[:, 2]
        xd, yd = undistorted_to_distorted(xu, yu, self.kappa1_per_mm2)
        xf = self.sx * xd / self.constants.dpx_mm + self.cx_px
        yf = yd / self.constants.dpy_mm + self.cy_px
        out = np.stack([xf, yf], axis=1)
        out[c[:, 2] <= 0.0] = np.nan
        return out

    # -- image -> world --------------------------------------------------------------------

    def image_to_sensor_undistorted(self, image: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Undistorted sensor coordinates (mm) of pixels; closed form, no iteration."""
        p = np.asarray(image, dtype=np.float64).reshape(-1, 2)
        xd = self.constants.dpx_mm * (p[:, 0] - self.cx_px) / self.sx
        yd = self.constants.dpy_mm * (p[:, 1] - self.cy_px)
        k = 1.0 + self.kappa1_per_mm2 * (xd * xd + yd * yd)
        return xd * k, yd * k

    def image_rays(self, image: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Back-projected rays of pixels: (origin (3,), directions (N, 3)) in world coordinates."""
        xu, yu = self.image_to_sensor_undistorted(image)
        d_cam = np.stack([xu, yu, np.full_like(xu, self.f_mm)], axis=1)
        return self.centre, np.asarray(d_cam @ self.rotation, dtype=np.float64)

    def image_to_plane(self, image: FloatArray, z: float = 0.0) -> FloatArray:
        """World (x, y) where the rays of pixels meet the plane z = `z`; NaN where they do not
        (pixels above the horizon, or the plane behind the camera)."""
        origin, d = self.image_rays(image)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z - origin[2]) / d[:, 2]
        xy = np.asarray(origin[None, 0:2] + t[:, None] * d[:, 0:2], dtype=np.float64)
        bad = ~(t > 0.0) | (np.abs(d[:, 2]) < 1e-12)
        xy[bad] = np.nan
        return xy


def rpy_matrix(rx: float, ry: float, rz: float) -> FloatArray:
    """Willson's apply_RPY_transform: R = Rz . Ry . Rx."""
    sa, ca = math.sin(rx), math.cos(rx)
    sb, cb = math.sin(ry), math.cos(ry)
    sg, cg = math.sin(rz), math.cos(rz)
    return np.array(
        [
            [cb * cg, cg * sa * sb - ca * sg, sa * sg + ca * cg * sb],
            [cb * sg, sa * sb * sg + ca * cg, ca * sb * sg - cg * sa],
            [-sb, cb * sa, ca * cb],
        ]
    )


def rpy_angles(r: FloatArray) -> tuple[float, float, float]:
    """Willson's solve_RPY_transform: (Rx, Ry, Rz) from a rotation matrix."""
    rz = math.atan2(r[1, 0], r[0, 0])
    sg, cg = math.sin(rz), math.cos(rz)
    ry = math.atan2(-r[2, 0], r[0, 0] * cg + r[1, 0] * sg)
    rx = math.atan2(r[0, 2] * sg - r[1, 2] * cg, r[1, 1] * cg - r[0, 1] * sg)
    return rx, ry, rz


def undistorted_to_distorted(
    xu: FloatArray, yu: FloatArray, kappa1: float
) -> tuple[FloatArray, FloatArray]:
    """Invert Ru = Rd (1 + kappa1 Rd^2) for the smallest positive root (Newton from Rd = Ru,
    monotone for either sign of kappa1). Beyond the barrel limit sqrt(-1/(3 kappa1)) there is
    no solution: those points are NaN (Willson clamps them with a warning)."""
    ru = np.hypot(xu, yu)
    rd = ru.copy()
    if kappa1 != 0.0:
        solvable = np.ones(ru.shape, dtype=np.bool_)
        if kappa1 < 0.0:
            rd_max = math.sqrt(-1.0 / (3.0 * kappa1))
            solvable = ru <= rd_max * (1.0 + kappa1 * rd_max * rd_max)
        # Points beyond the limit end NaN whatever Newton does with them: left out of the
        # iteration, they cannot keep it from converging (it ran all 60 rounds for them).
        r = ru[solvable]
        x = r.copy()
        for _ in range(60):
            g = x + kappa1 * x**3 - r
            step = g / (1.0 + 3.0 * kappa1 * x * x)
            x = x - step
            if np.all(np.abs(step[np.isfinite(step)]) < 1e-15 * (1.0 + r.max(initial=0.0))):
                break
        rd[solvable] = x
        if kappa1 < 0.0:
            rd[~solvable | ~np.isfinite(rd)] = np.nan
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(ru > 0.0, rd / ru, 1.0)
    return xu * scale, yu * scale


# ---------------------------------------------------------------------------------------------
# Calibration data


@dataclass(frozen=True, slots=True)
class CalibrationData:
    """World points (N, 3) and their measured pixels (N, 2)."""

    world: FloatArray
    image: FloatArray

    def __post_init__(self) -> None:
        if self.world.ndim != 2 or self.world.shape[1] != 3:
            raise CalibrationError("world points must be an (N, 3) array")
        if self.image.shape != (self.world.shape[0], 2):
            raise CalibrationError("image points must be an (N, 2) array matching the world")
        if not (np.all(np.isfinite(self.world)) and np.all(np.isfinite(self.image))):
            raise CalibrationError("calibration points must be finite numbers")

    @property
    def n(self) -> int:
        return int(self.world.shape[0])

    @property
    def coplanar(self) -> bool:
        return bool(np.all(self.world[:, 2] == 0.0))


# ---------------------------------------------------------------------------------------------
# Willson's error measures (cal_eval.c)


@dataclass(frozen=True, slots=True)
class ErrorStats:
    mean: float
    stddev: float  # sample standard deviation (N - 1)
    max: float
    sse: float  # sum of squared errors


@dataclass(frozen=True, slots=True)
class CalibrationErrors:
    distorted_image_px: ErrorStats
    undistorted_image_px: ErrorStats
    object_space: ErrorStats  # in world units
    normalized: float  # Weng, Cohen and Herniou (PAMI 1992); ~1 = pixel quantization level


def _stats(err: FloatArray) -> ErrorStats:
    n = len(err)
    s, ss = float(np.sum(err)), float(np.sum(err * err))
    sd = math.sqrt(max((ss - s * s / n) / (n - 1), 0.0)) if n > 1 else 0.0
    return ErrorStats(s / n, sd, float(np.max(err)), ss)


def calibration_errors(cam: TsaiCamera, data: CalibrationData) -> CalibrationErrors:
    k = cam.constants
    proj = cam.world_to_image(data.world)
    dist = _stats(np.hypot(*(proj - data.image).T))
    c = cam.world_to_camera(data.world)
    xu1, yu1 = cam.f_mm * c[:, 0] / c[:, 2], cam.f_mm * c[:, 1] / c[:, 2]
    xu, yu = cam.image_to_sensor_undistorted(data.image)
    undist = _stats(np.hypot(cam.sx * (xu1 - xu) / k.dpx_mm, (yu1 - yu) / k.dpy_mm))
    f = cam.f_mm
    t = (c[:, 0] * xu + c[:, 1] * yu + c[:, 2] * f) / (xu * xu + yu * yu + f * f)
    obj = _stats(
        np.sqrt((c[:, 0] - xu * t) ** 2 + (c[:, 1] - yu * t) ** 2 + (c[:, 2] - f * t) ** 2)
    )
    xe, ye = c[:, 2] * xu / f, c[:, 2] * yu / f
    fu, fv = cam.sx * f / k.dpx_mm, f / k.dpy_mm
    nce = np.sqrt(
        ((xe - c[:, 0]) ** 2 + (ye - c[:, 1]) ** 2) / (c[:, 2] ** 2 * (1 / fu**2 + 1 / fv**2) / 12)
    )
    return CalibrationErrors(dist, undist, obj, float(np.mean(nce)))


# ---------------------------------------------------------------------------------------------
# Willson's file formats


def read_points(path: Path) -> CalibrationData:
    """Calibration points: Willson's `xw yw zw Xf Yf` per line (whitespace), or CSV with the
    same five columns (an optional header line of names is skipped; `#` starts a comment)."""
    a = read_number_rows(path, 5, CalibrationError, "no calibration points")
    return CalibrationData(a[:, 0:3], a[:, 3:5])


def read_cpcc(path: Path) -> TsaiCamera:
    """A Willson camera dump (`*cpcc.dat`): 19 numbers, Ncx .. Rz (radians), p1, p2; an
    `ec*cpcc.dat` title line is skipped."""
    nums: list[float] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            nums.append(float(line))
        except ValueError:
            continue
    if len(nums) < 17:
        raise CalibrationError(f"{path}: expected 19 numbers, got {len(nums)}")
    ncx, nfx, dx, dy, dpx, dpy, cx, cy, sx, f, k1, tx, ty, tz, rx, ry, rz = nums[:17]
    return TsaiCamera(
        CameraConstants(ncx, nfx, dx, dy, dpx, dpy), cx, cy, sx, f, k1, tx, ty, tz, rx, ry, rz
    )
