"""The cell decomposition: the field cut into square cells (10 cm by default).

Positions stay floating point everywhere; a cell index only keys the search's visited flags,
parent pointers and queue, and the per-cell fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GridShape:
    """The cells of a field: cell (row i, column j) has flat index i * nx + j; row 0 is the
    lowest y, column 0 the lowest x."""

    nx: int
    ny: int
    cell_m: float
    x0_m: float
    y0_m: float

    def centre(self, k: int) -> Point:
        i, j = divmod(k, self.nx)
        return Point(self.x0_m + (j + 0.5) * self.cell_m, self.y0_m + (i + 0.5) * self.cell_m)

    def cell_of(self, x_m: float, y_m: float) -> int:
        """The cell holding (x_m, y_m); points off the grid go to the nearest edge cell."""
        j = min(max(int((x_m - self.x0_m) / self.cell_m), 0), self.nx - 1)
        i = min(max(int((y_m - self.y0_m) / self.cell_m), 0), self.ny - 1)
        return i * self.nx + j

    def centres(self) -> tuple[FloatArray, FloatArray]:
        """(ny, nx) arrays of the cell centres' x and y."""
        xs = self.x0_m + (np.arange(self.nx) + 0.5) * self.cell_m
        ys = self.y0_m + (np.arange(self.ny) + 0.5) * self.cell_m
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy


def grid_shape(field: FieldGeometry, cell_m: float) -> GridShape:
    """The cells covering the field rectangle (the last row and column may stick out)."""
    nx = max(1, math.ceil(field.length_m / cell_m - 1e-9))
    ny = max(1, math.ceil(field.width_m / cell_m - 1e-9))
    return GridShape(nx, ny, cell_m, -field.half_length_m, -field.half_width_m)
