"""The motion model of the paper's comparison: a path follower whose speed depends on the
clearance to the obstacles ahead (paper section 4: "our motion controller allows for higher
speeds if obstacles are far"; the shapes and values are ours, see docs/planner.md).

Along the path, sampled every `step_m`:
- speed by clearance: v = v_min + (v_max - v_min) * clamp((s - s_slow) / (s_fast - s_slow)),
  with s the smallest clearance over the next `lookahead_m` of path;
- corners: v <= v * max(0, cos(turn)); corners sharper than `turn_in_place_rad` (and the
  initial heading error) are taken by stopping and turning on the spot at `omega_max_rad_s`;
- acceleration and deceleration limits (forward and backward passes), at rest at both ends.
The driving time is the integral of ds / v. Pure: a path in, a profile out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from planners.geometry import discs_array, point_wall_clearance, points_array
from planners.params import MotionModelParams
from planners.snapshot import Obstacle

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class DriveProfile:
    """How long the path takes, and the speed along it."""

    time_s: float
    length_m: float
    turn_time_s: float  # of it, spent turning on the spot
    min_clearance_m: float
    mean_speed_m_s: float
    arc_length_m: FloatArray  # (k,) samples along the path
    speed_m_s: FloatArray  # (k,) commanded speed at each sample
    clearance_m: FloatArray  # (k,) clearance at each sample


def drive_time(
    waypoints: Sequence[Point],
    obstacles: Sequence[Obstacle],
    field: FieldGeometry,
    start_heading_rad: float,
    params: MotionModelParams,
) -> DriveProfile:
    """Drive the polyline from rest to rest; obstacles are the other players (unshifted)."""
    pts = points_array(waypoints)
    # Drop repeated points: they have no direction.
    if pts.shape[0] > 1:
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
        pts = pts[keep]
    empty = np.zeros(1)
    if pts.shape[0] < 2:
        return DriveProfile(0.0, 0.0, 0.0, math.inf, 0.0, empty, empty, empty)
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    # Sample every segment at <= step_m, keeping every vertex as a sample.
    samples = [pts[:1]]
    vertex_index = [0]
    for k in range(seg.shape[0]):
        n = max(1, math.ceil(seg_len[k] / params.step_m))
        t = (np.arange(1, n + 1) / n)[:, None]
        samples.append(pts[k] + t * seg[k])
        vertex_index.append(vertex_index[-1] + n)
    xy = np.concatenate(samples)
    ds = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    discs = discs_array(obstacles, field.robot_radius_m)
    if discs.shape[0]:
        d = np.hypot(xy[:, None, 0] - discs[None, :, 0], xy[:, None, 1] - discs[None, :, 1])
        clear = (d - discs[None, :, 2]).min(axis=1)
    else:
        clear = np.full(xy.shape[0], np.inf)
    if params.walls_slow_down:
        clear = np.minimum(clear, point_wall_clearance(xy, field))
    # The smallest clearance over the look-ahead window [s, s + lookahead].
    ahead = np.searchsorted(s, s + params.lookahead_m, side="right")
    window = clear.copy()
    for i in range(xy.shape[0]):
        window[i] = clear[i : max(ahead[i], i + 1)].min()
    span = params.clearance_fast_m - params.clearance_slow_m
    frac = np.clip((window - params.clearance_slow_m) / span, 0.0, 1.0)
    v = params.v_min_m_s + (params.v_max_m_s - params.v_min_m_s) * frac
    # Corners: slow down by cos(turn); stop and turn on the spot at sharp ones.
    turn_time = 0.0
    first = abs(math.remainder(float(heading[0]) - start_heading_rad, 2.0 * math.pi))
    if first > params.turn_in_place_rad:
        turn_time += first / params.omega_max_rad_s
    for k in range(1, seg.shape[0]):
        turn = abs(math.remainder(float(heading[k] - heading[k - 1]), 2.0 * math.pi))
        idx = vertex_index[k]
        if turn > params.turn_in_place_rad:
            v[idx] = 0.0
            turn_time += turn / params.omega_max_rad_s
        else:
            v[idx] = min(v[idx], v[idx] * max(0.0, math.cos(turn)))
    v[0] = 0.0
    v[-1] = 0.0
    for i in range(1, v.size):  # acceleration limit
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * params.accel_m_s2 * ds[i - 1]))
    for i in range(v.size - 2, -1, -1):  # deceleration limit
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * params.decel_m_s2 * ds[i]))
    mean_v = 0.5 * (v[:-1] + v[1:])
    travel = float(np.sum(ds / np.maximum(mean_v, 1e-9)))
    total = travel + turn_time
    length = float(s[-1])
    return DriveProfile(
        time_s=total,
        length_m=length,
        turn_time_s=turn_time,
        min_clearance_m=float(clear.min()),
        mean_speed_m_s=length / total if total > 0 else 0.0,
        arc_length_m=s,
        speed_m_s=v,
        clearance_m=clear,
    )
