"""Figures for `csfd vision` and `csfd calibrate`: a frame with its colour classes and the
regions found, a Tsai calibration's fit, the Delaunay interpolation (the paper's fig. 2), and
the two mappings' accuracy over distance (fig. 3)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.patches as patches
import matplotlib.pyplot as plt
import numpy as np

from csfd.plotting import save
from csfd.vision.accuracy import AccuracyRow
from csfd.vision.delaunay import DelaunayMap
from csfd.vision.pipeline import VisionPercepts
from csfd.vision.segmentation import ColourTable, Segmentation
from csfd.vision.tsai import CalibrationData, TsaiCamera
from drivers.camera.colour import yuv_to_bgr


def frame_regions(
    path: Path, yuv: np.ndarray, seg: Segmentation, p: VisionPercepts, table: ColourTable
) -> None:
    """The frame beside its colour classes, with the regions found and what they map to."""
    ids = table.class_ids(yuv)
    palette = np.array([table.classes[n].display_rgb for n in table.names] + [[128, 0, 128]])
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    a.imshow(yuv_to_bgr(yuv)[..., ::-1])
    a.set_title("frame")
    b.imshow(palette[ids].astype(np.uint8))
    b.set_title("colour classes (purple: none)")
    for name, regions in seg.regions.items():
        if name in ("green", "white"):
            continue
        for r in regions[:4]:
            for ax in (a, b):
                ax.add_patch(
                    patches.Rectangle(
                        (r.x_min - 0.5, r.y_min - 0.5),
                        r.x_max - r.x_min + 1,
                        r.y_max - r.y_min + 1,
                        fill=False,
                        ec="red",
                        lw=1,
                    )
                )
    for q in [p.ball, *p.goals, *p.robots]:
        if q is not None and q.distance_m is not None and q.bearing_rad is not None:
            a.annotate(
                f"{q.kind}\n{q.distance_m:.2f} m {np.degrees(q.bearing_rad):.1f}°",
                (q.u_px, q.v_px),
                color="red",
                fontsize=7,
            )
    fig.tight_layout()
    save(fig, path, dpi=100)


def tsai_fit(path: Path, cam: TsaiCamera, data: CalibrationData) -> None:
    """The calibration points as measured and as the calibrated model projects them."""
    proj = cam.world_to_image(data.world)
    fig, ax = plt.subplots(figsize=(7, 5.5))
    ax.plot(data.image[:, 0], data.image[:, 1], "k+", label="measured")
    ax.plot(proj[:, 0], proj[:, 1], "r.", ms=3, label="model")
    ax.set(title="Tsai calibration: calibration points", xlabel="u [px]", ylabel="v [px]")
    ax.invert_yaxis()
    ax.set_aspect("equal")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside the points
    save(fig, path, dpi=100, bbox_inches="tight")


def delaunay_map(path: Path, m: DelaunayMap) -> None:
    """The paper's figure 2: the triangles on the camera image (a) and on the field (b)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    a.triplot(m.image_px[:, 0], m.image_px[:, 1], m.triangles, lw=0.7)
    a.plot(m.image_px[:, 0], m.image_px[:, 1], "k.", ms=3)
    a.set(title="(a) camera image", xlabel="u [px]", ylabel="v [px]")
    a.invert_yaxis()
    # field: robot frame drawn with forward up, left to the left
    b.triplot(-m.field_m[:, 1], m.field_m[:, 0], m.triangles, lw=0.7)
    b.plot(-m.field_m[:, 1], m.field_m[:, 0], "k.", ms=3)
    b.set(title="(b) field (robot frame)", xlabel="-y [m] (right)", ylabel="x [m] (forward)")
    b.set_aspect("equal")
    fig.tight_layout()
    save(fig, path, dpi=100)


def accuracy_curves(path: Path, rows: list[AccuracyRow]) -> None:
    """The paper's figure 3: bearing and distance errors of both mappings over distance."""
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
        ax.legend(loc="best")
    fig.tight_layout()
    save(fig, path, dpi=100)
