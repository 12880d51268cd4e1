"""The synthetic camera's renderer: what a calibrated camera on a robot sees of the World.

Per-pixel ray casting through the camera's Tsai model (exact, distortion included; no cubic
solve, because Tsai's distortion maps distorted to undistorted), with k x k supersampling for
realistic partial-coverage edge pixels (docs/reference/vision.md section 6.1). The scene:
green carpet with white lines, white walls, the yellow and blue goals as coloured boxes, the
orange ball as a shaded sphere with a contact shadow, and the robots as black cylinders. The
sensor: BT.601 studio YUV, chroma shared by pixel pairs (4:2:2), Gaussian noise, 8 bits. The
frame is rendered in one compiled pass (csfd.sim._render); `render_reference` is the readable
numpy version the tests compare it against.

The robot frame is the world frame of the camera model (metres; x forward, y left, z up,
origin on the floor under the robot's centre), so a calibration of the real camera against a
target laid out around the robot is used unchanged here.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Pose2D
from csfd.sim import _render
from csfd.sim.world import HitKind, World
from csfd.vision.tsai import TsaiCamera
from drivers.camera.colour import RGB_TO_YUV, YUV_OFFSET, quantize, rgb_float_to_yuv, subsample_422

FloatArray = npt.NDArray[np.float64]

# Reflectances (R, G, B in 0..1) of the scene, from the reference's table of 2001 colours.
CARPET_RGB = (50 / 255, 120 / 255, 60 / 255)
LINE_RGB = (225 / 255, 225 / 255, 225 / 255)
WALL_RGB = LINE_RGB
YELLOW_RGB = (225 / 255, 200 / 255, 40 / 255)
BLUE_RGB = (40 / 255, 70 / 255, 160 / 255)
BALL_RGB = (230 / 255, 110 / 255, 30 / 255)
ROBOT_RGB = (30 / 255, 30 / 255, 35 / 255)
# Team markers (the 2001 rules' cyan and magenta): each robot wears its team's colour on its
# top and the top MARKER_BAND_M of its side. In the simulated world team "us" is cyan and
# "them" magenta; a daemon's `[vision] team_marker` says which one is its own.
CYAN_RGB = (13 / 255, 180 / 255, 190 / 255)
MAGENTA_RGB = (205 / 255, 40 / 255, 155 / 255)
MARKER_BAND_M = 0.15
TEAM_MARKER_RGB = {"us": CYAN_RGB, "them": MAGENTA_RGB}
BACKGROUND_RGB = (0.45, 0.45, 0.45)  # the hall above the walls: grey, in no colour class
BALL_AMBIENT = 0.75  # ball shading: ambient + diffuse from overhead lights
BALL_DIFFUSE = 0.3
SHADOW_FACTOR = 0.7  # floor darkening under the ball
# The compiled renderer's tables, rows in the order of its material numbers.
_COLOURS = np.array(
    [CARPET_RGB, LINE_RGB, WALL_RGB, YELLOW_RGB, BLUE_RGB, BALL_RGB, ROBOT_RGB, BACKGROUND_RGB,
     CYAN_RGB, MAGENTA_RGB]
)  # fmt: skip
_MARKER_MATERIAL = {"us": _render.CYAN, "them": _render.MAGENTA}
_BALL_LIGHT = np.array([BALL_AMBIENT, BALL_DIFFUSE, SHADOW_FACTOR])
_RGB_TO_YUV = np.asarray(RGB_TO_YUV, dtype=np.float64)
_YUV_OFFSET = np.asarray(YUV_OFFSET, dtype=np.float64)
_NO_NOISE = np.zeros(1, dtype=np.float32)
# Sensor noise is read from a bank this many frames long, at a random offset per frame.
NOISE_BANK_FRAMES = 4


class Renderer:
    """Renders a World for one camera. Pixel rays are computed once; each frame moves them
    with the robot's pose. `kappa2` is an extra distortion term the Tsai model lacks (to make
    the truth imperfect for the accuracy evaluation)."""

    def __init__(
        self,
        camera: TsaiCamera,
        width_px: int,
        height_px: int,
        *,
        robot_height_m: float,
        supersample: int = 2,
        kappa2_per_mm4: float = 0.0,
        opponent_goal: str = "yellow",
    ) -> None:
        if opponent_goal not in ("yellow", "blue"):
            raise ValueError("the opponent goal is yellow or blue")
        self.opponent_goal = opponent_goal
        self.camera = camera
        self.robot_height_m = robot_height_m
        self.k = supersample
        w, h = width_px, height_px
        self.width_px, self.height_px = w, h
        offs = (np.arange(supersample) + 0.5) / supersample - 0.5
        us = (np.arange(w)[:, None] + offs[None, :]).ravel()
        vs = (np.arange(h)[:, None] + offs[None, :]).ravel()
        uu, vv = np.meshgrid(us, vs)  # (h k, w k)
        pix = np.stack([uu.ravel(), vv.ravel()], axis=1)
        xd = camera.constants.dpx_mm * (pix[:, 0] - camera.cx_px) / camera.sx
        yd = camera.constants.dpy_mm * (pix[:, 1] - camera.cy_px)
        rho2 = xd * xd + yd * yd
        fac = 1.0 + camera.kappa1_per_mm2 * rho2 + kappa2_per_mm4 * rho2 * rho2
        d_cam = np.stack([xd * fac, yd * fac, np.full_like(xd, camera.f_mm)], axis=1)
        d = d_cam @ camera.rotation
        self._dirs = d / np.linalg.norm(d, axis=1, keepdims=True)  # robot frame
        self._origin = camera.centre
        # Where each ray meets the floor does not depend on the pose (the camera's height is
        # fixed), nor does its horizontal length: both are computed once.
        with np.errstate(divide="ignore"):
            down = self._dirs[:, 2] < -1e-9
            self._t_floor = np.where(down, -self._origin[2] / self._dirs[:, 2], np.inf)
        self._dh = np.hypot(self._dirs[:, 0], self._dirs[:, 1])
        self._cache: tuple[object, tuple[FloatArray, ...]] | None = None
        self._segments: tuple[World, FloatArray] | None = None
        self._noise_bank: tuple[tuple[float, float], npt.NDArray[np.float32]] | None = None

    def render(
        self,
        world: World,
        pose: Pose2D,
        *,
        ignore: str | None = None,
        rng: np.random.Generator | None = None,
        noise_y: float = 0.0,
        noise_uv: float = 0.0,
    ) -> npt.NDArray[np.uint8]:
        """The YUV image the camera sees with the robot at `pose` (`ignore`: its own body).

        One compiled pass (`_render.render_yuv`); `render_reference` is the same scene in
        numpy, the readable specification the tests compare this with."""
        robots = [b for b in world.robots() if b.name != ignore]
        robot_table = np.array([
            [b.pose.x_m, b.pose.y_m, b.radius_m, _MARKER_MATERIAL.get(b.team, _render.ROBOT)]
            for b in robots
        ])  # fmt: skip
        out = np.empty((self.height_px, self.width_px, 3), dtype=np.uint8)
        noise, start = self._noise(rng, noise_y, noise_uv)
        _render.render_yuv(
            self._dirs, self._t_floor, self._dh, self._origin,
            np.array([pose.x_m, pose.y_m, pose.theta_rad]), self._segment_table(world),
            robot_table.reshape(-1, 4), self.robot_height_m, MARKER_BAND_M,
            np.array([world.ball.x_m, world.ball.y_m, world.geometry.ball_radius_m]),
            self._field_table(world), _COLOURS, _BALL_LIGHT, _RGB_TO_YUV, _YUV_OFFSET,
            self.width_px, self.height_px, self.k, noise, start, out,
        )  # fmt: skip
        return out

    def _noise(
        self, rng: np.random.Generator | None, noise_y: float, noise_uv: float
    ) -> tuple[npt.NDArray[np.float32], int]:
        """The bank of scaled sensor noise and this frame's offset into it (drawn from `rng`,
        so a seeded camera is deterministic)."""
        if rng is None or (noise_y <= 0.0 and noise_uv <= 0.0):
            return _NO_NOISE, 0
        key = (noise_y, noise_uv)
        if self._noise_bank is None or self._noise_bank[0] != key:
            # A few frames' worth plus an odd extra, so offsets do not line up with rows.
            n = NOISE_BANK_FRAMES * self.width_px * self.height_px + 7
            sigma = np.array([noise_y, noise_uv, noise_uv], dtype=np.float32)
            bank = (rng.standard_normal(size=(n, 3), dtype=np.float32) * sigma).ravel()
            self._noise_bank = (key, bank)
        bank = self._noise_bank[1]
        return bank, int(rng.integers(0, len(bank)))

    def _segment_table(self, world: World) -> FloatArray:
        if self._segments is None or self._segments[0] is not world:
            g = world.geometry
            yellow = self.opponent_goal == "yellow"
            material = {
                HitKind.WALL: _render.WALL,
                HitKind.OPPONENT_GOAL: _render.YELLOW if yellow else _render.BLUE,
                HitKind.OWN_GOAL: _render.BLUE if yellow else _render.YELLOW,
            }
            rows = [
                [s.x0_m, s.y0_m, s.x1_m, s.y1_m,
                 g.wall_height_m if s.kind == HitKind.WALL else g.goal_height_m,
                 material[s.kind]]
                for s in world.segments
            ]  # fmt: skip
            self._segments = (world, np.array(rows, dtype=np.float64))
        return self._segments[1]

    @staticmethod
    def _field_table(world: World) -> FloatArray:
        g = world.geometry
        return np.array([
            g.half_length_m, g.half_width_m, g.line_width_m, g.centre_circle_radius_m,
            g.penalty_area_depth_m, g.penalty_area_width_m / 2.0,
        ])  # fmt: skip

    def render_reference(
        self,
        world: World,
        pose: Pose2D,
        *,
        ignore: str | None = None,
        rng: np.random.Generator | None = None,
        noise_y: float = 0.0,
        noise_uv: float = 0.0,
    ) -> npt.NDArray[np.uint8]:
        """`render` in numpy, one array operation per object (the specification)."""
        # The static scene (floor, walls, goals, robots) is cached per pose and robot layout:
        # a moving ball alone re-shades only the ball and its shadow.
        key = (pose, ignore, tuple((b.name, b.pose, b.radius_m, b.team) for b in world.robots()))
        if self._cache is None or self._cache[0] != key:
            c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            d = self._dirs @ rot.T
            o = rot @ self._origin + np.array([pose.x_m, pose.y_m, 0.0])
            static = _shade_static(
                world, o, d, ignore, self.robot_height_m, self.opponent_goal == "yellow"
            )
            self._cache = (key, (o, d, *static))
        o, d, best, rgb0, floor_xy = self._cache[1]
        rgb = _add_ball(world, o, d, best, rgb0, floor_xy)
        k, w, h = self.k, self.width_px, self.height_px
        img = rgb.reshape(h, w, 3) if k == 1 else rgb.reshape(h, k, w, k, 3).mean(axis=(1, 3))
        yuv = subsample_422(rgb_float_to_yuv(img))
        if rng is not None and (noise_y > 0.0 or noise_uv > 0.0):
            sigma = np.array([noise_y, noise_uv, noise_uv], dtype=np.float32)
            yuv += rng.standard_normal(size=yuv.shape, dtype=np.float32) * sigma
        return quantize(yuv)


def _shade_static(
    world: World,
    o: FloatArray,
    d: FloatArray,
    ignore: str | None,
    robot_h: float,
    opponent_yellow: bool,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Nearest hit distance, colour and floor point (NaN where not floor) of every ray,
    without the ball."""
    n = len(d)
    best = np.full(n, np.inf)
    rgb = np.empty((n, 3))
    rgb[:] = BACKGROUND_RGB
    t_floor, floor_xy = _shade_floor(world, o, d, best, rgb)
    # A ray can reach an object only if it travels at least the object's horizontal distance
    # before its current nearest hit: most rays hit the floor first and are skipped.
    dh = np.hypot(d[:, 0], d[:, 1])

    def candidates(dist_min: float) -> npt.NDArray[np.intp]:
        with np.errstate(invalid="ignore"):
            return np.nonzero(best * dh >= dist_min)[0]

    _shade_walls(world, o, d, best, rgb, candidates, opponent_yellow)
    _shade_robots(world, o, d, best, rgb, candidates, ignore, robot_h)
    floor_xy[best < t_floor] = np.nan  # something stands in front of the floor
    return best, rgb, floor_xy


def _shade_floor(
    world: World, o: FloatArray, d: FloatArray, best: FloatArray, rgb: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The carpet and its lines into `best` and `rgb`; each ray's floor distance and point."""
    n = len(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[:, 2] < -1e-9, -o[2] / d[:, 2], np.inf)
    hit = np.isfinite(t_floor)
    best[hit] = t_floor[hit]
    px = o[0] + t_floor[hit] * d[hit, 0]
    py = o[1] + t_floor[hit] * d[hit, 1]
    floor = np.empty((len(px), 3))
    floor[:] = CARPET_RGB
    floor[_on_line(px, py, world.geometry)] = LINE_RGB
    rgb[hit] = floor
    floor_xy = np.full((n, 2), np.nan)
    floor_xy[hit, 0], floor_xy[hit, 1] = px, py
    return t_floor, floor_xy


def _shade_walls(
    world: World,
    o: FloatArray,
    d: FloatArray,
    best: FloatArray,
    rgb: FloatArray,
    candidates: Callable[[float], npt.NDArray[np.intp]],
    opponent_yellow: bool,
) -> None:
    """Walls and goal boxes: vertical rectangles from the floor."""
    g = world.geometry
    for seg in world.segments:
        height = g.goal_height_m if seg.kind != HitKind.WALL else g.wall_height_m
        colour = WALL_RGB
        if seg.kind == HitKind.OPPONENT_GOAL:
            colour = YELLOW_RGB if opponent_yellow else BLUE_RGB
        elif seg.kind == HitKind.OWN_GOAL:
            colour = BLUE_RGB if opponent_yellow else YELLOW_RGB
        ex, ey = seg.x1_m - seg.x0_m, seg.y1_m - seg.y0_m
        wx, wy = seg.x0_m - o[0], seg.y0_m - o[1]
        along = np.clip(-(wx * ex + wy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        idx = candidates(math.hypot(wx + along * ex, wy + along * ey))
        di = d[idx]
        denom = di[:, 0] * ey - di[:, 1] * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * ey - wy * ex) / denom
            u = (wx * di[:, 1] - wy * di[:, 0]) / denom
        z = o[2] + t * di[:, 2]
        ok = (np.abs(denom) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1) & (z >= 0) & (z <= height)
        ok &= t < best[idx]
        best[idx[ok]] = t[ok]
        rgb[idx[ok]] = colour


def _shade_robots(
    world: World,
    o: FloatArray,
    d: FloatArray,
    best: FloatArray,
    rgb: FloatArray,
    candidates: Callable[[float], npt.NDArray[np.intp]],
    ignore: str | None,
    robot_h: float,
) -> None:
    """Robots: vertical cylinders with their team's marker on the top and the top band."""
    for body in world.robots():
        if body.name == ignore:
            continue
        cx, cy, r = body.pose.x_m - o[0], body.pose.y_m - o[1], body.radius_m
        idx = candidates(max(math.hypot(cx, cy) - r, 0.0))
        di = d[idx]
        a = di[:, 0] ** 2 + di[:, 1] ** 2
        b = -2.0 * (di[:, 0] * cx + di[:, 1] * cy)
        cc = cx * cx + cy * cy - r * r
        disc = b * b - 4 * a * cc
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-b - np.sqrt(disc)) / (2 * a)
        z = o[2] + t * di[:, 2]
        ok = (disc >= 0) & (t > 0) & (z >= 0) & (z <= robot_h) & (t < best[idx])
        # seen from above: the robot's top cap
        with np.errstate(invalid="ignore", divide="ignore"):
            t_top = (robot_h - o[2]) / di[:, 2]
        tx, ty = t_top * di[:, 0] - cx, t_top * di[:, 1] - cy
        top = (t_top > 0) & (tx * tx + ty * ty <= r * r) & (t_top < best[idx]) & ~ok
        marker = TEAM_MARKER_RGB.get(body.team, ROBOT_RGB)
        band = ok & (z >= robot_h - MARKER_BAND_M)
        for m, tt, colour in ((ok, t, ROBOT_RGB), (band, t, marker), (top, t_top, marker)):
            best[idx[m]] = tt[m]
            rgb[idx[m]] = colour


def _add_ball(
    world: World,
    o: FloatArray,
    d: FloatArray,
    best_static: FloatArray,
    rgb_static: FloatArray,
    floor_xy: FloatArray,
) -> FloatArray:
    rgb = rgb_static.copy()
    bx, by, br = world.ball.x_m, world.ball.y_m, world.geometry.ball_radius_m
    with np.errstate(invalid="ignore"):
        shadow = (floor_xy[:, 0] - bx) ** 2 + (floor_xy[:, 1] - by) ** 2 < (0.8 * br) ** 2
    rgb[shadow] *= SHADOW_FACTOR
    best = best_static  # read only: it is the cache's
    # The ball: a sphere resting on the floor.
    centre = np.array([bx, by, br]) - o
    b = d @ centre
    cc = float(centre @ centre) - br * br
    disc = b * b - cc
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    ok = (disc >= 0) & (t > 0) & (t < best)
    if np.any(ok):
        p = t[ok, None] * d[ok] - centre
        normal_z = p[:, 2] / br
        light = BALL_AMBIENT + BALL_DIFFUSE * np.clip(normal_z, 0.0, 1.0)
        rgb[ok] = np.array(BALL_RGB)[None, :] * light[:, None]
    return rgb


def _on_line(px: FloatArray, py: FloatArray, g: object) -> npt.NDArray[np.bool_]:
    from csfd.model.field import FieldGeometry

    assert isinstance(g, FieldGeometry)
    hw_line = g.line_width_m / 2.0
    hl, hwid = g.half_length_m, g.half_width_m
    inside = (np.abs(px) <= hl) & (np.abs(py) <= hwid)
    centre = np.abs(px) <= hw_line
    circle = np.abs(np.hypot(px, py) - g.centre_circle_radius_m) <= hw_line
    boundary = (np.abs(px) >= hl - g.line_width_m) | (np.abs(py) >= hwid - g.line_width_m)
    pa_x = hl - g.penalty_area_depth_m
    pa_y = g.penalty_area_width_m / 2.0
    pa_front = (np.abs(np.abs(px) - pa_x) <= hw_line) & (np.abs(py) <= pa_y)
    pa_side = (np.abs(np.abs(py) - pa_y) <= hw_line) & (np.abs(px) >= pa_x)
    return np.asarray(inside & (centre | circle | boundary | pa_front | pa_side))
