"""Tsai's camera model and calibration (11 parameters), as Reg Willson implemented it (v3.0b3).

The model (docs/reference/vision.md section 2):

* camera = R . world + T, with R = Rz(Rz) . Ry(Ry) . Rx(Rx) (roll-pitch-yaw after Paul);
* undistorted sensor point Xu = f xc / zc, Yu = f yc / zc (mm on the sensor);
* radial distortion from distorted to undistorted: Xu = Xd (1 + kappa1 rho^2);
* frame buffer: Xf = sx Xd / dpx + Cx, Yf = Yd / dpy + Cy (pixels).

Calibration follows Willson's stages: the linear radial-alignment stage for R, Tx, Ty; the
linear f, Tz stage; then Levenberg-Marquardt (MINPACK lmdif through
`scipy.optimize.least_squares(method="lm")`, with Willson's tolerances) on 3, 5, 8, 9 or 11
parameters. Extrinsic-only recalibration and Willson's four error measures are here too, and
the mapping from a pixel to a world plane that the robot uses.

World units are whatever the calibration points use (Willson's data: mm; our robot: m);
f and kappa1 are in sensor millimetres. Everything is pure numpy: no I/O besides the
small file readers at the end.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from csfd.vision.number_rows import read_number_rows

FloatArray = npt.NDArray[np.float64]

# Willson's lmdif settings (cal_main.h): relative sensor (ftol) and parameter (xtol)
# tolerances, gtol 0 (off), forward differences with epsfcn 1e-16 (see _fdjac), MINPACK's
# internal scaling (mode 1 = x_scale "jac") and factor 100 (scipy's).
LM_FTOL = 1.0e-5
LM_XTOL = 1.0e-7
LM_EPSFCN = 1.0e-16
# scipy's "lm" wants every tolerance >= machine epsilon; gtol at epsilon is as good as off.
LM_GTOL = float(np.finfo(np.float64).eps)
LM_MAXFEV_PER_PARAM = 1000  # Willson: MAXFEV = 1000 * n
# Willson's EPSILON for "this component of U is zero" in the Ty magnitude formula.
U_EPSILON = 1.0e-8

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


@dataclass(slots=True)
class _State:
    """The working calibration constants of one run (Willson's global cc and cp)."""

    cx: float
    cy: float
    sx: float
    f: float = 0.0
    kappa1: float = 0.0
    tx: float = 0.0
    ty: float = 0.0
    tz: float = 0.0
    r: FloatArray | None = None


def _sensor(
    data: CalibrationData, k: CameraConstants, cx: float, cy: float, sx: float
) -> tuple[FloatArray, FloatArray]:
    xd = k.dpx_mm * (data.image[:, 0] - cx) / sx
    yd = k.dpy_mm * (data.image[:, 1] - cy)
    return xd, yd


def _lstsq(m: FloatArray, b: FloatArray) -> FloatArray:
    sol, *_ = np.linalg.lstsq(m, b, rcond=None)
    return np.asarray(sol, dtype=np.float64)


def _far_point(data: CalibrationData, cx: float, cy: float) -> int:
    return int(np.argmax((data.image[:, 0] - cx) ** 2 + (data.image[:, 1] - cy) ** 2))


def _flip_ty(data: CalibrationData, cx: float, cy: float, x: float, y: float, i: int) -> bool:
    return bool(
        np.signbit(x) != np.signbit(data.image[i, 0] - cx)
        or np.signbit(y) != np.signbit(data.image[i, 1] - cy)
    )


def _coplanar_stage1(data: CalibrationData, st: _State, xd: FloatArray, yd: FloatArray) -> None:
    """R, Tx, Ty from the radial alignment constraint (zw = 0; cx, cy, sx known)."""
    xw, yw = data.world[:, 0], data.world[:, 1]
    m = np.stack([yd * xw, yd * yw, yd, -xd * xw, -xd * yw], axis=1)
    u = _lstsq(m, xd)
    r1p, r2p, r4p, r5p = u[0], u[1], u[3], u[4]
    if abs(r1p) < U_EPSILON and abs(r2p) < U_EPSILON:
        ty2 = 1.0 / (r4p**2 + r5p**2)
    elif abs(r4p) < U_EPSILON and abs(r5p) < U_EPSILON:
        ty2 = 1.0 / (r1p**2 + r2p**2)
    elif abs(r1p) < U_EPSILON and abs(r4p) < U_EPSILON:
        ty2 = 1.0 / (r2p**2 + r5p**2)
    elif abs(r2p) < U_EPSILON and abs(r5p) < U_EPSILON:
        ty2 = 1.0 / (r1p**2 + r4p**2)
    else:
        sr = r1p**2 + r2p**2 + r4p**2 + r5p**2
        det = r1p * r5p - r4p * r2p
        ty2 = (sr - math.sqrt(max(sr * sr - 4.0 * det * det, 0.0))) / (2.0 * det * det)
    ty = math.sqrt(ty2)
    i = _far_point(data, st.cx, st.cy)
    x = u[0] * ty * xw[i] + u[1] * ty * yw[i] + u[2] * ty
    y = u[3] * ty * xw[i] + u[4] * ty * yw[i] + ty
    if _flip_ty(data, st.cx, st.cy, x, y, i):
        ty = -ty
    st.tx, st.ty = float(u[2] * ty), ty
    r1, r2, r4, r5 = u[0] * ty, u[1] * ty, u[3] * ty, u[4] * ty
    r3 = math.sqrt(max(1.0 - r1 * r1 - r2 * r2, 0.0))
    r6 = math.sqrt(max(1.0 - r4 * r4 - r5 * r5, 0.0))
    if not np.signbit(r1 * r4 + r2 * r5):
        r6 = -r6
    st.r = np.array(
        [
            [r1, r2, r3],
            [r4, r5, r6],
            [r2 * r6 - r3 * r5, r3 * r4 - r1 * r6, r1 * r5 - r2 * r4],
        ]
    )


def _noncoplanar_stage1(
    data: CalibrationData, st: _State, k: CameraConstants, *, estimate_sx: bool
) -> None:
    """R, Tx, Ty (and sx) from the 7-unknown radial alignment system."""
    xd, yd = _sensor(data, k, st.cx, st.cy, st.sx)
    if not estimate_sx:  # extrinsic-only: U from undistorted points
        fac = 1.0 + st.kappa1 * (xd * xd + yd * yd)
        xd, yd = xd * fac, yd * fac
    xw, yw, zw = data.world[:, 0], data.world[:, 1], data.world[:, 2]
    m = np.stack([yd * xw, yd * yw, yd * zw, yd, -xd * xw, -xd * yw, -xd * zw], axis=1)
    u = _lstsq(m, xd)
    ty = 1.0 / math.sqrt(u[4] ** 2 + u[5] ** 2 + u[6] ** 2)
    i = _far_point(data, st.cx, st.cy)
    x = (u[0] * xw[i] + u[1] * yw[i] + u[2] * zw[i] + u[3]) * ty
    y = (u[4] * xw[i] + u[5] * yw[i] + u[6] * zw[i]) * ty + ty
    if _flip_ty(data, st.cx, st.cy, x, y, i):
        ty = -ty
    st.tx, st.ty = float(u[3] * ty), ty  # Willson's quirk: Tx = U4 Ty, not divided by sx
    if estimate_sx:
        st.sx = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2) * abs(ty)
        row1 = u[0:3] * ty / st.sx
    else:
        row1 = u[0:3] * ty  # ecalmain.c's ncepe_compute_R does not divide by sx either
    row2 = u[4:7] * ty
    r = np.array([row1, row2, np.cross(row1, row2)])
    if estimate_sx:  # nccal re-orthonormalizes through the angles
        r = rpy_matrix(*rpy_angles(r))
    st.r = r


def _approx_f_tz(data: CalibrationData, st: _State, yd: FloatArray) -> tuple[float, float]:
    assert st.r is not None
    r = st.r
    w = data.world
    m = np.stack([w @ r[1] + st.ty, -yd], axis=1)
    b = (w @ r[2]) * yd
    sol = _lstsq(m, b)
    return float(sol[0]), float(sol[1])


def _flip_solution(st: _State) -> None:
    """The other of the two rotation solutions: negate r3, r6, r7, r8."""
    assert st.r is not None
    r = st.r.copy()
    r[0, 2], r[1, 2], r[2, 0], r[2, 1] = -r[0, 2], -r[1, 2], -r[2, 0], -r[2, 1]
    st.r = r


def _stage2(data: CalibrationData, st: _State, yd: FloatArray) -> None:
    st.f, st.tz = _approx_f_tz(data, st, yd)
    if st.f < 0.0:
        _flip_solution(st)
        st.f, st.tz = _approx_f_tz(data, st, yd)
        if st.f < 0.0:
            raise CalibrationError("possible handedness problem with the data (f < 0)")
    st.kappa1 = 0.0


def _residual(
    world: FloatArray,
    r: FloatArray,
    t: FloatArray,
    f: float,
    kappa1: float,
    xd: FloatArray,
    yd: FloatArray,
) -> FloatArray:
    """Willson's error: distance in the undistorted sensor plane (mm), one per point."""
    c = world @ r.T + t
    xu1 = f * c[:, 0] / c[:, 2]
    yu1 = f * c[:, 1] / c[:, 2]
    fac = 1.0 + kappa1 * (xd * xd + yd * yd)
    return np.asarray(np.hypot(xu1 - xd * fac, yu1 - yd * fac), dtype=np.float64)


def _fdjac(fun: Callable[[FloatArray], FloatArray]) -> Callable[[FloatArray], FloatArray]:
    """MINPACK fdjac2's forward differences (what lmdif does): h = sqrt(epsfcn) |x_j|, or
    sqrt(epsfcn) where x_j = 0. scipy's own finite differences use max(1, |x_j|), which takes
    a different path through Willson's flat valleys."""
    eps = math.sqrt(max(LM_EPSFCN, float(np.finfo(np.float64).eps)))

    def jac(x: FloatArray) -> FloatArray:
        f0 = fun(x)
        j = np.empty((len(f0), len(x)))
        for i in range(len(x)):
            h = eps * abs(x[i]) or eps
            xh = x.copy()
            xh[i] += h
            j[:, i] = (fun(xh) - f0) / h
        return j

    return jac


def _lm(fun: Callable[[FloatArray], FloatArray], x0: list[float], m: int) -> FloatArray:
    if m < len(x0):
        raise CalibrationError(f"{len(x0)} parameters need at least {len(x0)} points, got {m}")
    res = least_squares(
        fun,
        np.asarray(x0, dtype=np.float64),
        method="lm",
        ftol=LM_FTOL,
        xtol=LM_XTOL,
        gtol=LM_GTOL,
        x_scale="jac",
        jac=_fdjac(fun),
        max_nfev=LM_MAXFEV_PER_PARAM * len(x0),
    )
    x = np.asarray(res.x, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise CalibrationError("the optimization diverged")
    return x


def _three_param(data: CalibrationData, st: _State, k: CameraConstants) -> None:
    assert st.r is not None
    r, t_xy = st.r, (st.tx, st.ty)
    xd, yd = _sensor(data, k, st.cx, st.cy, st.sx)

    def fun(p: FloatArray) -> FloatArray:
        return _residual(data.world, r, np.array([*t_xy, p[1]]), p[0], p[2], xd, yd)

    st.f, st.tz, st.kappa1 = (float(v) for v in _lm(fun, [st.f, st.tz, st.kappa1], data.n))


def _camera(k: CameraConstants, st: _State) -> TsaiCamera:
    assert st.r is not None
    rx, ry, rz = rpy_angles(st.r)
    return TsaiCamera(k, st.cx, st.cy, st.sx, st.f, st.kappa1, st.tx, st.ty, st.tz, rx, ry, rz)


def _check(data: CalibrationData, minimum: int, what: str) -> None:
    if data.n < minimum:
        raise CalibrationError(f"{what} needs at least {minimum} points, got {data.n}")


def calibrate_coplanar(
    data: CalibrationData,
    constants: CameraConstants,
    *,
    cx_px: float,
    cy_px: float,
    sx: float = 1.0,
    full: bool = False,
) -> TsaiCamera:
    """Coplanar calibration (all zw = 0): Willson's `ccal` (basic: stages 1-3 with the image
    centre fixed) or, with `full`, `ccal_fo` (then 5-parameter late and early distortion
    removal, 8-parameter "nic" and the 10-parameter full optimization). sx stays fixed."""
    if not data.coplanar:
        raise CalibrationError("coplanar calibration needs every world z to be 0")
    _check(data, MIN_POINTS_FULL if full else MIN_POINTS_BASIC_COPLANAR, "coplanar calibration")
    st = _State(cx_px, cy_px, sx)
    xd, yd = _sensor(data, constants, st.cx, st.cy, st.sx)
    _coplanar_stage1(data, st, xd, yd)
    _stage2(data, st, yd)
    _three_param(data, st, constants)
    if not full:
        return _camera(constants, st)

    def relinearize(p: FloatArray, early: bool) -> tuple[_State, FloatArray, FloatArray]:
        s = _State(float(p[3]), float(p[4]), sx)
        xd_, yd_ = _sensor(data, constants, s.cx, s.cy, s.sx)
        if early:
            fac = 1.0 + p[2] * (xd_ * xd_ + yd_ * yd_)
            xd_, yd_ = xd_ * fac, yd_ * fac
        _coplanar_stage1(data, s, xd_, yd_)
        _stage2(data, s, yd_)
        return s, xd_, yd_

    for early in (False, True):

        def fun5(p: FloatArray, early: bool = early) -> FloatArray:
            s, xd_, yd_ = relinearize(p, early)
            assert s.r is not None
            k1 = 0.0 if early else p[2]  # early removal compares with undistorted points
            t = np.array([s.tx, s.ty, p[1]])
            return _residual(data.world, s.r, t, p[0], k1, xd_, yd_)

        p = _lm(fun5, [st.f, st.tz, st.kappa1, st.cx, st.cy], data.n)
        s, _, _ = relinearize(p, early)
        st.cx, st.cy, st.r, st.tx, st.ty = s.cx, s.cy, s.r, s.tx, s.ty
        st.f, st.tz, st.kappa1 = float(p[0]), float(p[1]), float(p[2])

    _nic_and_full(data, st, constants, with_sx=False)
    return _camera(constants, st)


def calibrate_noncoplanar(
    data: CalibrationData,
    constants: CameraConstants,
    *,
    cx_px: float,
    cy_px: float,
    sx: float = 1.0,
    full: bool = False,
) -> TsaiCamera:
    """Non-coplanar calibration: Willson's `nccal` (basic, sx estimated linearly) or, with
    `full`, `nccal_fo` (then 9-parameter "nic" with sx and the 11-parameter full one)."""
    if data.coplanar or np.ptp(data.world[:, 2]) == 0.0:
        raise CalibrationError("non-coplanar calibration needs points at several heights")
    _check(
        data, MIN_POINTS_FULL if full else MIN_POINTS_BASIC_NONCOPLANAR, "non-coplanar calibration"
    )
    st = _State(cx_px, cy_px, sx)
    _noncoplanar_stage1(data, st, constants, estimate_sx=True)
    _, yd = _sensor(data, constants, st.cx, st.cy, st.sx)
    _stage2(data, st, yd)
    _three_param(data, st, constants)
    if full:
        _nic_and_full(data, st, constants, with_sx=True)
    return _camera(constants, st)


def _nic_and_full(
    data: CalibrationData, st: _State, constants: CameraConstants, *, with_sx: bool
) -> None:
    """The "nic" (no image centre) optimization, then the full one with Cx, Cy."""
    assert st.r is not None
    for with_centre in (False, True):
        rx, ry, rz = rpy_angles(st.r)
        x0 = [rx, ry, rz, st.tx, st.ty, st.tz, st.kappa1, st.f]
        if with_sx:
            x0.append(st.sx)
        if with_centre:
            x0 += [st.cx, st.cy]
        cx0, cy0, sx0 = st.cx, st.cy, st.sx

        def fun(
            p: FloatArray,
            with_centre: bool = with_centre,
            fixed: tuple[float, float, float] = (cx0, cy0, sx0),
        ) -> FloatArray:
            cx0_, cy0_, sx0_ = fixed
            sx_ = p[8] if with_sx else sx0_
            cx_, cy_ = (p[-2], p[-1]) if with_centre else (cx0_, cy0_)
            xd_, yd_ = _sensor(data, constants, cx_, cy_, sx_)
            r = rpy_matrix(p[0], p[1], p[2])
            return _residual(data.world, r, p[3:6], p[7], p[6], xd_, yd_)

        p = _lm(fun, x0, data.n)
        st.r = rpy_matrix(p[0], p[1], p[2])
        st.tx, st.ty, st.tz, st.kappa1, st.f = (float(v) for v in p[3:8])
        if with_sx:
            st.sx = float(p[8])
        if with_centre:
            st.cx, st.cy = float(p[-2]), float(p[-1])


def calibrate_extrinsic(data: CalibrationData, intrinsic: TsaiCamera) -> TsaiCamera:
    """Willson's `ecal`: the six extrinsics for known intrinsics (f, kappa1, Cx, Cy, sx).

    This is what the robot needs after moving a calibrated camera: a target on the field."""
    k = intrinsic.constants
    st = _State(intrinsic.cx_px, intrinsic.cy_px, intrinsic.sx, intrinsic.f_mm)
    st.kappa1 = intrinsic.kappa1_per_mm2
    xd, yd = _sensor(data, k, st.cx, st.cy, st.sx)
    if data.coplanar:
        _check(data, MIN_POINTS_BASIC_COPLANAR, "extrinsic calibration")
        fac = 1.0 + st.kappa1 * (xd * xd + yd * yd)
        _coplanar_stage1(data, st, xd * fac, yd * fac)
        trial_f, _ = _approx_f_tz(data, st, yd)
        if trial_f < 0.0:
            _flip_solution(st)
            trial_f, _ = _approx_f_tz(data, st, yd)
            if trial_f < 0.0:
                raise CalibrationError("possible handedness problem with the data (f < 0)")
    else:
        _check(data, MIN_POINTS_BASIC_NONCOPLANAR, "extrinsic calibration")
        _noncoplanar_stage1(data, st, k, estimate_sx=False)
    assert st.r is not None
    # Tx, Ty, Tz linearly with the known f.
    fac = 1.0 + st.kappa1 * (xd * xd + yd * yd)
    xu, yu = xd * fac, yd * fac
    rk = data.world @ st.r.T
    n, f = data.n, st.f
    m = np.zeros((2 * n, 3))
    m[:n, 0], m[:n, 2] = f, -xu
    m[n:, 1], m[n:, 2] = f, -yu
    b = np.concatenate([xu * rk[:, 2] - f * rk[:, 0], yu * rk[:, 2] - f * rk[:, 1]])
    st.tx, st.ty, st.tz = (float(v) for v in _lstsq(m, b))

    def fun(p: FloatArray) -> FloatArray:
        return _residual(data.world, rpy_matrix(p[0], p[1], p[2]), p[3:6], f, st.kappa1, xd, yd)

    p = _lm(fun, [*rpy_angles(st.r), st.tx, st.ty, st.tz], n)
    return replace(
        intrinsic,
        rx_rad=float(p[0]),
        ry_rad=float(p[1]),
        rz_rad=float(p[2]),
        tx=float(p[3]),
        ty=float(p[4]),
        tz=float(p[5]),
    )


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
