"""Every figure the tools draw (`--plot FILE.png`). matplotlib renders off-screen (Agg); a
plotting module is imported only when a figure is asked for. Each figure is written with
`save`, which says where the file went (one line on stderr, so `--json` stays clean)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)
from matplotlib.figure import Figure  # noqa: E402


def save(fig: Figure, path: Path | str, **savefig: Any) -> None:
    """Write `fig` to `path`, close it, and say "wrote PATH"."""
    try:
        fig.savefig(path, **savefig)
    finally:
        plt.close(fig)
    sys.stderr.write(f"wrote {path}\n")
    sys.stderr.flush()
