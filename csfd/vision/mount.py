"""The nominal camera model of a mounted camera: the Tsai camera a `CameraMount` describes.

The robot frame is the camera model's world frame (metres; x forward, y left, z up, origin
on the floor under the robot's centre). The pipeline maps through it until a calibration
file replaces it, and the synthetic camera (csfd.sim.render) renders through it.
"""

from __future__ import annotations

import math

import numpy as np

from csfd.vision.config import CameraMount
from csfd.vision.tsai import CameraConstants, TsaiCamera, rpy_angles


def mount_camera(m: CameraMount, *, sx: float = 1.0, dcx_px: float = 0.0) -> TsaiCamera:
    """The Tsai model of a camera mounted as `m` (world = robot frame, metres)."""
    k = CameraConstants(m.width_px, m.width_px, m.pixel_mm, m.pixel_mm, m.pixel_mm, m.pixel_mm)
    f = (m.width_px / 2.0) * m.pixel_mm / math.tan(m.hfov_rad / 2.0)
    ct, st = math.cos(m.tilt_rad), math.sin(m.tilt_rad)
    cp, sp = math.cos(m.pan_rad), math.sin(m.pan_rad)
    z_c = np.array([ct * cp, ct * sp, -st])  # optical axis
    x_c = np.array([sp, -cp, 0.0])  # image right
    y_c = np.cross(z_c, x_c)  # image down
    r = np.array([x_c, y_c, z_c])
    t = -r @ np.array([m.x_m, m.y_m, m.height_m])
    rx, ry, rz = rpy_angles(r)
    return TsaiCamera(
        k,
        (m.width_px - 1) / 2.0 + dcx_px,
        (m.height_px - 1) / 2.0,
        sx,
        f,
        m.kappa1_per_mm2,
        float(t[0]),
        float(t[1]),
        float(t[2]),
        rx,
        ry,
        rz,
    )
