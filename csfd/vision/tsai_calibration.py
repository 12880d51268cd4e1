"""Tsai calibration as Reg Willson implemented it (v3.0b3), on csfd.vision.tsai's model.

Willson's stages: the linear radial-alignment stage for R, Tx, Ty; the linear f, Tz stage;
then Levenberg-Marquardt (MINPACK lmdif through `scipy.optimize.least_squares(method="lm")`,
with Willson's tolerances) on 3, 5, 8, 9 or 11 parameters: basic and full coplanar
(`ccal`, `ccal_fo`), basic and full non-coplanar (`nccal`, `nccal_fo`) and extrinsic-only
recalibration (`ecal`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from csfd.vision.tsai import (
    MIN_POINTS_BASIC_COPLANAR,
    MIN_POINTS_BASIC_NONCOPLANAR,
    MIN_POINTS_FULL,
    CalibrationData,
    CalibrationError,
    CameraConstants,
    TsaiCamera,
    rpy_angles,
    rpy_matrix,
)
from csfd.vision.tsai_lm import lm_fit

FloatArray = npt.NDArray[np.float64]

# Willson's EPSILON for "this component of U is zero" in the Ty magnitude formula.
U_EPSILON = 1.0e-8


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


def _three_param(data: CalibrationData, st: _State, k: CameraConstants) -> None:
    assert st.r is not None
    r, t_xy = st.r, (st.tx, st.ty)
    xd, yd = _sensor(data, k, st.cx, st.cy, st.sx)

    def fun(p: FloatArray) -> FloatArray:
        return _residual(data.world, r, np.array([*t_xy, p[1]]), p[0], p[2], xd, yd)

    st.f, st.tz, st.kappa1 = (float(v) for v in lm_fit(fun, [st.f, st.tz, st.kappa1], data.n))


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

        p = lm_fit(fun5, [st.f, st.tz, st.kappa1, st.cx, st.cy], data.n)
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

        p = lm_fit(fun, x0, data.n)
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

    p = lm_fit(fun, [*rpy_angles(st.r), st.tx, st.ty, st.tz], n)
    return replace(
        intrinsic,
        rx_rad=float(p[0]),
        ry_rad=float(p[1]),
        rz_rad=float(p[2]),
        tx=float(p[3]),
        ty=float(p[4]),
        tz=float(p[5]),
    )
