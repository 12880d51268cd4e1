"""Conversion factors per robot model, keyed by the SYNC2 subclass (protocols.md 4.4).

From Player's robot_params.cc (generated from the ARIA 2.7.3 params) and ARIA params/*.p; the
two agree. AngleConvFactor uses the exact 2*pi/4096 (P2) and 2*pi/1024 (Pioneer 1) that the
.p files round. A CS Freiburg Pioneer 1 body with a P2 board reports whatever subclass its
FLASH holds: the model is configurable ([pioneer] model), the SYNC2 strings are logged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class RobotParams:
    subclass: str
    angle_conv_rad: float  # radians per angle unit (THPOS, CONTROL)
    dist_conv_mm: float  # mm per position unit (XPOS, YPOS)
    vel_conv_mm_s: float  # mm/s per wheel velocity unit
    range_conv_mm: float  # mm per sonar range unit
    diff_conv: float  # omega = (r - l) * vel_conv * diff_conv / 2, in rad/s
    vel2_divisor_mm_s: int  # VEL2 wheel unit
    sonar_num: int
    max_vel_mm_s: int
    max_rvel_deg_s: int

    @property
    def angle_units_per_rev(self) -> int:
        return round(2.0 * math.pi / self.angle_conv_rad)

    @property
    def track_mm(self) -> float:
        """The effective wheel base implied by DiffConvFactor."""
        return 2.0 / self.diff_conv


_P2 = 2.0 * math.pi / 4096.0
_P1 = 2.0 * math.pi / 1024.0


def _p2(sub: str, dist: float, rng: float, diff: float, vmax: int, rvmax: int) -> RobotParams:
    return RobotParams(sub, _P2, dist, 1.0, rng, diff, 20, 16, vmax, rvmax)


def _p1(sub: str, dist: float, vmax: int) -> RobotParams:
    return RobotParams(sub, _P1, dist, 2.5332, 0.1734, 0.00333, 4, 7, vmax, 100)


ROBOT_MODELS: dict[str, RobotParams] = {
    p.subclass: p
    for p in (
        _p2("p2dx", 0.84, 0.268, 0.0056, 2200, 500),
        _p2("p2de", 0.969, 0.268, 0.0056, 2200, 500),
        _p2("p2ce", 0.826, 0.268, 0.0057, 2200, 500),
        _p2("p2df", 0.485, 0.268, 0.006, 2200, 500),
        _p2("p2d8", 0.485, 1.0, 0.0056, 2200, 500),
        _p2("p2at", 1.32, 0.268, 0.0034, 1200, 300),
        _p1("pion1m", 0.05066, 400),
        _p1("pion1x", 0.05066, 400),
        _p1("psos1m", 0.05066, 400),
        _p1("psos1x", 0.05066, 400),
        _p1("psos43m", 0.05066, 400),
        _p1("pionat", 0.07, 500),
    )
}

MODEL_NAMES: tuple[str, ...] = tuple(ROBOT_MODELS)


def params_for(subclass: str) -> RobotParams:
    """The factors of a model; KeyError names the known ones."""
    try:
        return ROBOT_MODELS[subclass.lower()]
    except KeyError:
        raise KeyError(
            f"unknown Pioneer model {subclass!r} (known: {', '.join(MODEL_NAMES)})"
        ) from None
