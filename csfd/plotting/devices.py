"""Figures for `csfd device`: the Pioneer's odometry path and the LMS200's last scan."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from csfd.plotting import save
from drivers.lms200.scan import Scan
from drivers.p2os.client import Odometry


def odometry_path(path: Sequence[Odometry], file: Path, port: str) -> None:
    fig, ax = plt.subplots(figsize=(6, 6))
    if path:
        ax.plot([o.x_m for o in path], [o.y_m for o in path], "-", lw=1.5, label="odometry")
        last = path[-1]
        ax.arrow(
            last.x_m, last.y_m, 0.1 * math.cos(last.theta_rad), 0.1 * math.sin(last.theta_rad),
            head_width=0.03, color="C1",
        )  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, odometry frame)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Pioneer odometry, {len(path)} SIPs, {port}")
    ax.grid(True, alpha=0.3)
    save(fig, file, dpi=100, bbox_inches="tight")


def laser_scan(scan: Scan, file: Path, port: str) -> None:
    ok = ~np.isnan(scan.range_m)
    x = scan.range_m[ok] * np.cos(scan.angle_rad[ok])
    y = scan.range_m[ok] * np.sin(scan.angle_rad[ok])
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.plot(x, y, ".", ms=2.5, label=f"{int(ok.sum())} returns")
    ax.plot([0], [0], "^", color="C3", label="laser (x forward)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, laser frame)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"LMS200 scan #{scan.scan_counter}, {port}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: a scan fills its axes
    save(fig, file, dpi=100, bbox_inches="tight")
