"""The lines a laser sees on the walled 2001 field, from FieldGeometry alone.

Twelve segments: the two side walls, the four end walls beside the goal mouths, and each
goal box's two side walls and back wall (the mouths are open). The same outline as the
simulator's `field_segments`, written here because the modeling stage may not import the
simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True, eq=False)
class FieldModel:
    """The model segments as arrays (one row per segment, field frame)."""

    # (M, 2) start points, (M, 2) unit directions, (M,) lengths.
    start: FloatArray
    direction: FloatArray
    length_m: FloatArray
    # Unit normals (direction turned +90 deg) and offsets: normal . p = offset on the line.
    normal: FloatArray
    offset_m: FloatArray

    @property
    def end(self) -> FloatArray:
        return self.start + self.direction * self.length_m[:, None]

    def distance_to_nearest(self, points: FloatArray) -> FloatArray:
        """Each point's (N x 2) distance to the nearest model segment."""
        rel = points[:, None, :] - self.start[None, :, :]  # (N, M, 2)
        along = np.clip(np.einsum("nmk,mk->nm", rel, self.direction), 0.0, self.length_m)
        foot = self.start[None, :, :] + along[:, :, None] * self.direction[None, :, :]
        dist = np.hypot(points[:, None, 0] - foot[:, :, 0], points[:, None, 1] - foot[:, :, 1])
        return np.asarray(dist.min(axis=1), dtype=np.float64)


def field_model(geometry: FieldGeometry) -> FieldModel:
    hl, hw = geometry.half_length_m, geometry.half_width_m
    gw, gd = geometry.goal_width_m / 2.0, geometry.goal_depth_m
    segs: list[tuple[float, float, float, float]] = [(-hl, hw, hl, hw), (-hl, -hw, hl, -hw)]
    for sign in (1.0, -1.0):
        x = sign * hl
        segs += [
            (x, gw, x, hw),
            (x, -hw, x, -gw),
            (x, gw, x + sign * gd, gw),
            (x + sign * gd, gw, x + sign * gd, -gw),
            (x + sign * gd, -gw, x, -gw),
        ]
    seg = np.array(segs, dtype=np.float64)
    start, delta = seg[:, 0:2], seg[:, 2:4] - seg[:, 0:2]
    length = np.hypot(delta[:, 0], delta[:, 1])
    direction = delta / length[:, None]
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    offset = np.einsum("mk,mk->m", normal, start)
    return FieldModel(start, direction, length, normal, offset)
