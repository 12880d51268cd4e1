"""A camera's image -> robot-frame mapping, either method, and its TOML file in etc/calibration/.

The robot frame is the calibration's world frame (metres; x forward, y left, z up, origin on
the floor under the robot's centre). Tsai maps the ball's centroid through the plane at the
ball's centre height (docs/reference/vision.md 6.2) and floor contacts through z = 0;
Delaunay interpolation was trained on ball centroids, so it maps those directly.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from csfd.errors import ConfigError
from csfd.vision.delaunay import DelaunayMap, SampleError
from csfd.vision.tsai import CalibrationErrors, CameraConstants, TsaiCamera

FloatArray = npt.NDArray[np.float64]

FORMAT_VERSION = 1
_TSAI_KEYS = (
    "ncx",
    "nfx",
    "dx_mm",
    "dy_mm",
    "dpx_mm",
    "dpy_mm",
    "cx_px",
    "cy_px",
    "sx",
    "f_mm",
    "kappa1_per_mm2",
    "tx_m",
    "ty_m",
    "tz_m",
    "rx_rad",
    "ry_rad",
    "rz_rad",
)


class ImageMapper(Protocol):
    """Pixels -> robot-frame (x, y) in metres; NaN where the method has no answer."""

    @property
    def method(self) -> str: ...

    def ball(self, pixels: FloatArray, ball_radius_m: float) -> FloatArray: ...

    def floor(self, pixels: FloatArray) -> FloatArray: ...


class TsaiMapper:
    """Tsai back-projection with the rotation and centre computed once (a few calls per frame)."""

    method = "tsai"

    def __init__(self, camera: TsaiCamera) -> None:
        self.camera = camera
        self._rot = camera.rotation
        self._centre = camera.centre

    def _plane(self, pixels: FloatArray, z: float) -> FloatArray:
        xu, yu = self.camera.image_to_sensor_undistorted(pixels)
        d = np.stack([xu, yu, np.full_like(xu, self.camera.f_mm)], axis=1) @ self._rot
        o = self._centre
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z - o[2]) / d[:, 2]
        xy = np.asarray(o[None, 0:2] + t[:, None] * d[:, 0:2], dtype=np.float64)
        xy[~(t > 0.0) | (np.abs(d[:, 2]) < 1e-12)] = np.nan
        return xy

    def ball(self, pixels: FloatArray, ball_radius_m: float) -> FloatArray:
        return self._plane(pixels, ball_radius_m)

    def floor(self, pixels: FloatArray) -> FloatArray:
        return self._plane(pixels, 0.0)


@dataclass(frozen=True, slots=True)
class DelaunayMapper:
    interpolation: DelaunayMap
    method: str = "delaunay"

    def ball(self, pixels: FloatArray, ball_radius_m: float) -> FloatArray:
        return self.interpolation.map(pixels).xy

    def floor(self, pixels: FloatArray) -> FloatArray:
        # Trained on ball centroids: a floor contact maps about a ball radius too far away.
        return self.interpolation.map(pixels).xy


# ---------------------------------------------------------------------------------------------
# Files


def _fmt(v: float) -> str:
    return repr(float(v))


def write_tsai(
    path: Path, cam: TsaiCamera, *, note: str, errors: CalibrationErrors | None = None
) -> None:
    k = cam.constants
    values = (
        k.ncx,
        k.nfx,
        k.dx_mm,
        k.dy_mm,
        k.dpx_mm,
        k.dpy_mm,
        cam.cx_px,
        cam.cy_px,
        cam.sx,
        cam.f_mm,
        cam.kappa1_per_mm2,
        cam.tx,
        cam.ty,
        cam.tz,
        cam.rx_rad,
        cam.ry_rad,
        cam.rz_rad,
    )
    lines = [
        "# Camera calibration written by `csfd calibrate tsai`. World frame = robot frame (m).",
        f"# {note}",
        f"version = {FORMAT_VERSION}",
        'method = "tsai"',
        "",
        "[tsai]",
    ]
    lines += [f"{key} = {_fmt(v)}" for key, v in zip(_TSAI_KEYS, values, strict=True)]
    if errors is not None:
        e = errors
        lines += [
            "",
            "# Willson's error measures on the calibration points (informative, not read back).",
            "[errors]",
            f"distorted_image_mean_px = {_fmt(e.distorted_image_px.mean)}",
            f"distorted_image_max_px = {_fmt(e.distorted_image_px.max)}",
            f"undistorted_image_mean_px = {_fmt(e.undistorted_image_px.mean)}",
            f"object_space_mean = {_fmt(e.object_space.mean)}",
            f"normalized_calibration_error = {_fmt(e.normalized)}",
        ]
    _write(path, "\n".join(lines) + "\n")


def write_delaunay(path: Path, m: DelaunayMap, *, note: str) -> None:
    rows = ",\n".join(
        f"  [{_fmt(u)}, {_fmt(v)}, {_fmt(x)}, {_fmt(y)}]"
        for (u, v), (x, y) in zip(m.image_px, m.field_m, strict=True)
    )
    text = (
        "# Camera calibration written by `csfd calibrate delaunay`:"
        " pixel <-> robot-frame samples.\n"
        f"# {note}\n"
        f"version = {FORMAT_VERSION}\n"
        'method = "delaunay"\n\n[delaunay]\n'
        "# u_px, v_px, x_m, y_m per sample\n"
        f"samples = [\n{rows},\n]\n"
    )
    _write(path, text)


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)  # nothing half-written if we die midway


def load_mapper(path: Path) -> TsaiMapper | DelaunayMapper:
    """Read a calibration file back (either method)."""
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(
            str(path), "", "no such file (a camera calibration: `csfd calibrate`)"
        ) from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(str(path), "", f"not valid TOML ({e})") from None
    method = data.get("method")
    if method == "tsai":
        return TsaiMapper(load_tsai_table(path, data))
    if method == "delaunay":
        rows = data.get("delaunay", {}).get("samples")
        if not isinstance(rows, list) or not all(isinstance(r, list) and len(r) == 4 for r in rows):
            raise ConfigError(str(path), "delaunay.samples", "a list of [u_px, v_px, x_m, y_m]")
        a = np.array(rows, dtype=np.float64)
        try:
            return DelaunayMapper(DelaunayMap(a[:, 0:2], a[:, 2:4]))
        except SampleError as e:
            raise ConfigError(str(path), "delaunay.samples", str(e)) from None
    raise ConfigError(str(path), "method", '"tsai" or "delaunay"')


def load_tsai_table(path: Path, data: dict[str, Any]) -> TsaiCamera:
    t = data.get("tsai")
    if not isinstance(t, dict):
        raise ConfigError(str(path), "tsai", "a [tsai] table")
    v: list[float] = []
    for key in _TSAI_KEYS:
        x = t.get(key)
        if not isinstance(x, int | float) or isinstance(x, bool) or not math.isfinite(x):
            raise ConfigError(str(path), f"tsai.{key}", "a finite number")
        v.append(float(x))
    if v[9] <= 0.0 or v[4] <= 0.0 or v[5] <= 0.0 or v[8] <= 0.0:
        raise ConfigError(str(path), "tsai", "positive f_mm, dpx_mm, dpy_mm and sx")
    return TsaiCamera(CameraConstants(*v[0:6]), *v[6:17])
