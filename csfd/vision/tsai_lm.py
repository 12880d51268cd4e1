"""Levenberg-Marquardt as Willson's calibration runs it: MINPACK lmdif's settings and its
forward-difference Jacobian, through `scipy.optimize.least_squares(method="lm")`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from csfd.vision.tsai import CalibrationError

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


def fdjac(fun: Callable[[FloatArray], FloatArray]) -> Callable[[FloatArray], FloatArray]:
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


def lm_fit(fun: Callable[[FloatArray], FloatArray], x0: list[float], m: int) -> FloatArray:
    """The parameters minimising `fun` from `x0`, with `m` residuals (points)."""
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
        jac=fdjac(fun),
        max_nfev=LM_MAXFEV_PER_PARAM * len(x0),
    )
    x = np.asarray(res.x, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise CalibrationError("the optimization diverged")
    return x
