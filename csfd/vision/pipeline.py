"""One frame in, stamped percepts out: segmentation, then the image -> robot-frame mapping.

Pure and synchronous (the camera task runs it in a worker thread). Positions are in the
robot frame (x forward, y left, metres); bearings are counter-clockwise from straight ahead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Point
from csfd.vision.calibration import ImageMapper
from csfd.vision.segmentation import ColourTable, Region, Segmentation

BALL_CLASS = "orange"
ROBOT_CLASS = "black"
# The team markers' colour classes (csfd.vision.config.MARKER_COLOURS); a robot's marker is
# the marker region just above its body (this many pixels of gap allowed: mixed pixels).
MARKER_CLASSES = ("cyan", "magenta")
MARKER_GAP_PX = 3
GOAL_CLASSES = ("yellow", "blue")
MAX_ROBOTS = 6


@dataclass(frozen=True, slots=True)
class Percept:
    """One seen object. `position` (robot frame) is None when the mapping has no answer for
    its pixel (outside the interpolation's samples, above the horizon); bearing is then the
    pixel's, from the mapping of the pixel column at the image's bottom row."""

    kind: str  # "ball", "opponent_goal", "own_goal", "robot"
    position: Point | None
    distance_m: float | None
    bearing_rad: float | None
    u_px: float
    v_px: float
    area_px: int
    team: str | None = None  # robots: "us" or "them" by the marker seen; None: no marker


@dataclass(frozen=True, slots=True)
class VisionPercepts:
    """Everything one camera saw in one frame."""

    camera: str
    frame_index: int
    stamp_s: float  # when the frame was taken (the daemon's clock)
    ball: Percept | None
    goals: tuple[Percept, ...]
    robots: tuple[Percept, ...]
    processing_s: float  # CPU time of segmentation and mapping

    def as_dict(self) -> dict[str, object]:
        def p(x: Percept | None) -> dict[str, object] | None:
            if x is None:
                return None
            return {
                "kind": x.kind,
                "x_m": None if x.position is None else round(x.position.x_m, 4),
                "y_m": None if x.position is None else round(x.position.y_m, 4),
                "distance_m": None if x.distance_m is None else round(x.distance_m, 4),
                "bearing_rad": None if x.bearing_rad is None else round(x.bearing_rad, 5),
                "u_px": round(x.u_px, 2),
                "v_px": round(x.v_px, 2),
                "area_px": x.area_px,
                **({"team": x.team} if x.kind == "robot" else {}),
            }

        return {
            "camera": self.camera,
            "frame_index": self.frame_index,
            "stamp_s": self.stamp_s,
            "ball": p(self.ball),
            "goals": [p(g) for g in self.goals],
            "robots": [p(r) for r in self.robots],
            "processing_ms": round(self.processing_s * 1e3, 3),
        }


def _percept(
    kind: str, r: Region, u: float, v: float, xy: npt.NDArray[np.float64], team: str | None = None
) -> Percept:
    if not np.all(np.isfinite(xy)):
        return Percept(kind, None, None, None, r.cx_px, r.cy_px, r.area_px, team)
    x, y = float(xy[0]), float(xy[1])
    return Percept(kind, Point(x, y), math.hypot(x, y), math.atan2(y, x), u, v, r.area_px, team)


def marker_team(body: Region, seg: Segmentation, team_marker: str) -> str | None:
    """The team of the robot whose body is `body`: the marker region above it that overlaps
    it most in x; "us" if it is `team_marker`, else "them"; None if none is there."""
    best, best_overlap = None, 0
    for colour in MARKER_CLASSES:
        for m in seg.regions.get(colour, ()):
            overlap = min(m.x_max, body.x_max) - max(m.x_min, body.x_min) + 1
            above = m.y_max >= body.y_min - MARKER_GAP_PX and m.y_min <= body.y_max
            if above and overlap > best_overlap:
                best, best_overlap = colour, overlap
    if best is None:
        return None
    return "us" if best == team_marker else "them"


class Pipeline:
    """Segmentation plus mapping for one camera."""

    def __init__(
        self,
        table: ColourTable,
        mapper: ImageMapper,
        *,
        ball_radius_m: float,
        robot_radius_m: float,
        opponent_goal: str,
        team_marker: str = "cyan",
    ) -> None:
        self.table = table
        self.mapper = mapper
        self.ball_radius_m = ball_radius_m
        self.robot_radius_m = robot_radius_m
        self.opponent_goal = opponent_goal
        self.team_marker = team_marker

    def percepts(
        self, seg: Segmentation, *, camera: str, frame_index: int, stamp_s: float, cpu_s: float
    ) -> VisionPercepts:
        ball = None
        r = seg.largest(BALL_CLASS)
        if r is not None:
            xy = self.mapper.ball(np.array([[r.cx_px, r.cy_px]]), self.ball_radius_m)[0]
            ball = _percept("ball", r, r.cx_px, r.cy_px, xy)
        goals = []
        for colour in GOAL_CLASSES:
            g = seg.largest(colour)
            if g is None:
                continue
            kind = "opponent_goal" if colour == self.opponent_goal else "own_goal"
            u, v = g.cx_px, g.y_max + 0.5  # where the goal stands on the floor
            goals.append(_percept(kind, g, u, v, self.mapper.floor(np.array([[u, v]]))[0]))
        robots = []
        for b in seg.regions.get(ROBOT_CLASS, ())[:MAX_ROBOTS]:
            u, v = b.cx_px, b.y_max + 0.5
            xy = self.mapper.floor(np.array([[u, v]]))[0]
            if np.all(np.isfinite(xy)):  # floor contact -> the robot's centre
                d = float(np.hypot(*xy))
                if d > 0.0:
                    xy = xy * (d + self.robot_radius_m) / d
            team = marker_team(b, seg, self.team_marker)
            robots.append(_percept("robot", b, u, v, xy, team))
        return VisionPercepts(
            camera, frame_index, stamp_s, ball, tuple(goals), tuple(robots), cpu_s
        )

    def process(
        self, yuv: npt.NDArray[np.uint8], *, camera: str, frame_index: int, stamp_s: float
    ) -> tuple[Segmentation, VisionPercepts]:
        import time

        t0 = time.thread_time()
        seg = self.table.segment(yuv)
        out = self.percepts(seg, camera=camera, frame_index=frame_index, stamp_s=stamp_s, cpu_s=0.0)
        cpu = time.thread_time() - t0
        return seg, VisionPercepts(
            out.camera, out.frame_index, out.stamp_s, out.ball, out.goals, out.robots, cpu
        )
