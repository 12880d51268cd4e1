"""A camera's percepts straight from the ground truth, for fast matches where rendering every
frame would dominate: the same `VisionPercepts` the vision pipeline makes from a frame.

What the model keeps of a real camera (rendering, segmentation, mapping):
- the field of view through the camera's own Tsai model: an object is seen where enough of
  it projects into the image (a ball cut by the image's edge is still seen, as the pipeline
  sees the part of it that is in view), and no farther than the colour class' smallest
  region allows;
- occlusion: another robot between the camera and the object hides it;
- a detection probability (1 by default: on rendered frames the pipeline misses no ball in
  view; set it lower to play with real cameras' misses);
- noise growing with distance: the image -> floor mapping's error grows with the square of
  the distance (a pixel covers d^2 / (f h) metres of floor along the line of sight), and
  its bearing error is a fixed fraction of a degree.

`tests/sim/test_camera_model.py` holds the model against rendering + segmentation + mapping
on the same random scenes, with the bounds it must meet. Positions are in the robot frame
(x forward, y left), as the pipeline gives them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim.world import Body, WorldSnapshot
from csfd.vision.config import CameraMount
from csfd.vision.mount import mount_camera
from csfd.vision.pipeline import MAX_ROBOTS, Percept, VisionPercepts

FloatArray = npt.NDArray[np.float64]

# A ball disc is sampled on this grid to measure how much of it is in the image.
_DISC_SAMPLES = 24


@dataclass(frozen=True, slots=True)
class CameraModelParams:
    """The model's numbers. The defaults are fitted to the pipeline on rendered 320 x 240
    frames of the shipped camera mount (tests/sim/test_camera_model.py measures both)."""

    # Radial (along the line of sight) position noise: sigma = base + per_m2 * d^2.
    radial_sigma_m: float = 0.003
    radial_sigma_per_m2: float = 0.0022
    bearing_sigma_rad: float = math.radians(0.25)
    # Chance that an object in view is reported (per frame, independent).
    detection_probability: float = 1.0
    # Robots farther than this are not reported (the laser sees them better anyway).
    robot_range_m: float = 7.0


class CameraModel:
    """Percepts of one camera on robot `robot` from ground-truth snapshots."""

    def __init__(
        self,
        mount: CameraMount,
        field: FieldGeometry,
        *,
        ball_min_area_px: int,
        opponent_goal_at_positive_x: bool = True,
        params: CameraModelParams | None = None,
        seed: int = 0,
    ) -> None:
        self.mount = mount
        self.field = field
        self.camera = mount_camera(mount)
        self.params = params if params is not None else CameraModelParams()
        self.ball_min_area_px = ball_min_area_px
        self.opponent_goal_at_positive_x = opponent_goal_at_positive_x
        self._rng = np.random.default_rng(seed)
        self._origin = self.camera.centre  # robot frame
        # Unit disc sample offsets, for the share of a ball that is in the image.
        g = (np.arange(_DISC_SAMPLES) + 0.5) / _DISC_SAMPLES * 2.0 - 1.0
        gx, gy = np.meshgrid(g, g)
        inside = gx * gx + gy * gy <= 1.0
        self._disc = np.stack([gx[inside], gy[inside]], axis=1)

    # -- geometry ---------------------------------------------------------------------------

    def _project(self, local_xyz: FloatArray) -> FloatArray:
        """Pixels of robot-frame points (N, 3); NaN where behind the camera."""
        return self.camera.world_to_image(local_xyz)

    def _in_image(self, uv: FloatArray) -> npt.NDArray[np.bool_]:
        m = self.mount
        finite = np.all(np.isfinite(uv), axis=1)
        u, v = uv[:, 0], uv[:, 1]
        with np.errstate(invalid="ignore"):
            inside = finite & (u >= 0) & (u < m.width_px) & (v >= 0) & (v < m.height_px)
        return np.asarray(inside, dtype=np.bool_)

    def _hidden(
        self, me: Pose2D, target: Point, target_name: str, others: tuple[Body, ...]
    ) -> bool:
        """Whether a robot stands between the camera and `target` (field frame, in the floor
        plane: robots are taller than the camera, so a crossing in the plane hides)."""
        cam = me.to_field(Point(float(self._origin[0]), float(self._origin[1])))
        dx, dy = target.x_m - cam.x_m, target.y_m - cam.y_m
        length2 = dx * dx + dy * dy
        if length2 <= 0.0:
            return False
        for b in others:
            if b.name == target_name:
                continue
            cx, cy = b.pose.x_m - cam.x_m, b.pose.y_m - cam.y_m
            t = min(max((cx * dx + cy * dy) / length2, 0.0), 1.0)
            if math.hypot(cx - t * dx, cy - t * dy) < b.radius_m and t < 1.0:
                return True
        return False

    def _noisy(self, local: Point) -> Point:
        d = math.hypot(local.x_m, local.y_m)
        p = self.params
        radial = d + self._rng.normal(0.0, p.radial_sigma_m + p.radial_sigma_per_m2 * d * d)
        bearing = math.atan2(local.y_m, local.x_m) + self._rng.normal(0.0, p.bearing_sigma_rad)
        return Point(radial * math.cos(bearing), radial * math.sin(bearing))

    def _detected(self) -> bool:
        p = self.params.detection_probability
        return p >= 1.0 or bool(self._rng.random() < p)

    def _percept(
        self, kind: str, local: Point, uv: FloatArray, area_px: int, team: str | None = None
    ) -> Percept:
        seen = self._noisy(local)
        return Percept(
            kind, seen, math.hypot(seen.x_m, seen.y_m), math.atan2(seen.y_m, seen.x_m),
            float(uv[0]), float(uv[1]), area_px, team,
        )  # fmt: skip

    # -- objects ----------------------------------------------------------------------------

    def _ball(
        self, me: Body, snap: WorldSnapshot, others: tuple[Body, ...], local: Point,
        uv: FloatArray, side_uv: FloatArray,
    ) -> Percept | None:  # fmt: skip
        """The ball, given the pixels of its centre and of a point a ball radius above it."""
        r = snap.ball_radius_m
        if not np.all(np.isfinite(uv)):
            return None
        # The ball's image: a disc of the radius a ball-sized offset across the view makes.
        r_px = float(np.linalg.norm(side_uv - uv))
        if not math.isfinite(r_px) or r_px <= 0.0:
            return None
        points = uv[None, :] + self._disc * r_px
        visible = self._in_image(points)
        share = float(np.mean(visible))
        area_px = int(round(share * math.pi * r_px * r_px))
        if area_px < self.ball_min_area_px:
            return None
        if self._hidden(me.pose, snap.ball, "", others) or not self._detected():
            return None
        # A ball cut by the image's edge is located where its visible part's centroid maps,
        # as the pipeline does: off towards the image, the further the more is cut away.
        centroid = points[visible].mean(axis=0)
        xy = self.camera.image_to_plane(centroid[None, :], r)[0]
        if not np.all(np.isfinite(xy)):
            return None
        return self._percept("ball", Point(float(xy[0]), float(xy[1])), centroid, area_px)

    def _robots(
        self, me: Body, others: tuple[Body, ...], near: list[tuple[float, Body, Point]],
        uv: FloatArray,
    ) -> tuple[Percept, ...]:  # fmt: skip
        """The robots in range (`near`: distance, body, robot-frame centre), given the pixels
        of their floor contacts nearest to the camera."""
        seen: list[tuple[float, Percept]] = []
        inside = self._in_image(uv)
        for (d, b, local), point_uv, in_view in zip(near, uv, inside, strict=True):
            if not in_view:
                continue
            if self._hidden(me.pose, b.pose.point, b.name, others) or not self._detected():
                continue
            # The marker tells the team, as the pipeline reads it: ours, theirs, or none.
            team = None if not b.team else "us" if b.team == me.team else "them"
            seen.append((d, self._percept("robot", local, point_uv, 0, team)))
        seen.sort(key=lambda x: x[0])
        return tuple(p for _, p in seen[:MAX_ROBOTS])

    def _goals(self, mouths: list[tuple[float, Point]], uv: FloatArray) -> tuple[Percept, ...]:
        """The goals (`mouths`: side, robot-frame mouth centre), given their pixels."""
        goals = []
        inside = self._in_image(uv)
        for (sign, local), point_uv, in_view in zip(mouths, uv, inside, strict=True):
            if not in_view or not self._detected():
                continue
            opponents = (sign > 0) == self.opponent_goal_at_positive_x
            kind = "opponent_goal" if opponents else "own_goal"
            goals.append(self._percept(kind, local, point_uv, 0))
        return tuple(goals)

    def percepts(
        self, snap: WorldSnapshot, robot: str, *, camera: str, frame_index: int, stamp_s: float
    ) -> VisionPercepts:
        """What this camera on `robot` reports for the world as `snap` shows it."""
        me = snap.robot(robot)
        others = tuple(b for b in snap.robots if b.name != me.name)
        ball = me.pose.to_local(snap.ball)
        r = snap.ball_radius_m
        near: list[tuple[float, Body, Point]] = []
        for b in others:
            local = me.pose.to_local(b.pose.point)
            d = math.hypot(local.x_m, local.y_m)
            if b.radius_m < d <= self.params.robot_range_m:
                near.append((d, b, local))
        mouths = [(sign, me.pose.to_local(Point(sign * self.field.half_length_m, 0.0)))
                  for sign in (1.0, -1.0)]  # fmt: skip
        # Every point of the frame is projected in one call (the lens' distortion is solved
        # iteratively per call): the ball's centre and a ball radius above it, each robot's
        # floor contact nearest to the camera (where the pipeline looks), the goal mouths.
        half_height = self.field.goal_height_m / 2.0
        points = [(ball.x_m, ball.y_m, r), (ball.x_m, ball.y_m, 2.0 * r)]
        points += [(p.x_m * (d - b.radius_m) / d, p.y_m * (d - b.radius_m) / d, 0.0)
                   for d, b, p in near]  # fmt: skip
        points += [(p.x_m, p.y_m, half_height) for _, p in mouths]
        uv = self._project(np.array(points, dtype=np.float64))
        n = len(near)
        return VisionPercepts(
            camera, frame_index, stamp_s,
            self._ball(me, snap, others, ball, uv[0], uv[1]),
            self._goals(mouths, uv[2 + n :]),
            self._robots(me, others, near, uv[2 : 2 + n]),
            0.0,
        )  # fmt: skip
