"""`csfd bench worldmodel --plot`: the true ball path against one robot's own filter and the
team's fused ball over a window of the run."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from csfd.model.field import FieldGeometry
from csfd.plotting import save
from csfd.plotting.roles import draw_field

# (time, truth x, truth y, own x or nan, own y or nan, fused x or nan, fused y or nan)
Sample = tuple[float, float, float, float, float, float, float]


def ball_paths(samples: Sequence[Sample], fg: FieldGeometry, opponent_goal: str, robot: str,
               path: Path) -> None:  # fmt: skip
    """The field with the true ball path, `robot`'s own estimate (gaps where it has none)
    and the team's fused ball; below, the error of both over time."""
    a = np.array(samples, dtype=float)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 8), height_ratios=(3, 1.4))
    draw_field(top, fg, opponent_goal)
    top.plot(a[:, 1], a[:, 2], color="k", lw=2.0, label="truth")
    top.plot(a[:, 3], a[:, 4], ".", color="tab:orange", ms=3, label=f"{robot}: own camera")
    top.plot(a[:, 5], a[:, 6], color="tab:blue", lw=1.0, label=f"{robot}: team fusion")
    top.legend(loc="upper right", fontsize=8)
    top.set_title(f"the ball, {a[0, 0]:.0f}-{a[-1, 0]:.0f} s (csfd bench worldmodel)")
    own = np.hypot(a[:, 3] - a[:, 1], a[:, 4] - a[:, 2])
    fused = np.hypot(a[:, 5] - a[:, 1], a[:, 6] - a[:, 2])
    bottom.plot(a[:, 0], own, ".", color="tab:orange", ms=3, label="own")
    bottom.plot(a[:, 0], fused, color="tab:blue", lw=1.0, label="fused")
    bottom.axhline(0.5, color="grey", lw=0.5, ls="--")
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("error (m)")
    bottom.set_ylim(0.0, 1.0)
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    save(fig, path, dpi=110)
