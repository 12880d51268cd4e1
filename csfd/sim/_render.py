"""The synthetic camera's frame in one compiled pass (numba): rays, shading, YUV, noise.

The same scene and the same ray arithmetic as the numpy renderer in `render.py` (kept as
the readable reference the tests compare against), one pixel at a time instead of one array
operation per object: a ray stops at its nearest hit, and an object is tested only by rays
that travel far enough to reach it. What never changes for a camera is precomputed once:
every sub-pixel ray in the robot frame (Tsai distortion included), where it meets the floor,
its horizontal length. Per frame only the pose turns the rays. Sensor noise comes from a
bank of Gaussian samples drawn once, read from a random offset each frame (noise that is
fresh in every pixel of a frame but repeats between far-apart frames, which no percept can
tell). Compiled once per machine (cache=True); nogil=True lets camera threads run side by
side.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
F32Array = npt.NDArray[np.float32]
U8Array = npt.NDArray[np.uint8]

# Columns of the object tables the kernel takes.
SEG_X0, SEG_Y0, SEG_X1, SEG_Y1, SEG_HEIGHT, SEG_MATERIAL = range(6)
# Materials: rows of the colour table (the team markers last, so the others keep their rows).
CARPET, LINE, WALL, YELLOW, BLUE, BALL, ROBOT, BACKGROUND, CYAN, MAGENTA = range(10)
# Columns of the robot table.
ROB_X, ROB_Y, ROB_RADIUS, ROB_MARKER = range(4)


@njit(cache=True, nogil=True)
def _on_line(px: float, py: float, field: FloatArray) -> bool:
    """A floor point on a field line (`field`: half length, half width, line width, centre
    circle radius, penalty area depth, penalty area half width)."""
    hl, hw, lw, ccr, pa_depth, pa_hw = field[0], field[1], field[2], field[3], field[4], field[5]
    ax, ay = abs(px), abs(py)
    if ax > hl or ay > hw:
        return False
    half = lw / 2.0
    r2 = px * px + py * py  # on the centre circle: |r - ccr| <= half, without the root
    if ax <= half or (ccr - half) ** 2 <= r2 <= (ccr + half) ** 2:
        return True
    if ax >= hl - lw or ay >= hw - lw:
        return True
    pa_x = hl - pa_depth
    if abs(ax - pa_x) <= half and ay <= pa_hw:
        return True
    return bool(abs(ay - pa_hw) <= half and ax >= pa_x)


# The per-ray helpers are inlined into the pixel loop: called, they cost ~12 % of a frame.
@njit(cache=True, nogil=True, inline="always")
def _hit_walls(
    dx: float, dy: float, dz: float, oz: float, dh_i: float,
    best: float, mat: int, shade: float, segments: FloatArray, seg: FloatArray,
) -> tuple[float, int, float]:  # fmt: skip
    """The nearest of the walls and goal boxes in front of `best` (vertical rectangles from
    the floor; `seg`: each one's least distance, direction and start from the camera)."""
    reach = best * dh_i
    for j in range(seg.shape[0]):
        if reach < seg[j, 0]:
            continue
        ex, ey, wx, wy = seg[j, 1], seg[j, 2], seg[j, 3], seg[j, 4]
        denom = dx * ey - dy * ex
        if abs(denom) <= 1e-12:
            continue
        t = (wx * ey - wy * ex) / denom
        w_ = (wx * dy - wy * dx) / denom
        z = oz + t * dz
        height = segments[j, SEG_HEIGHT]
        if 0 < t < best and 0 <= w_ <= 1 and 0 <= z <= height:
            best, mat, shade = t, int(segments[j, SEG_MATERIAL]), 1.0
            reach = best * dh_i
    return best, mat, shade


@njit(cache=True, nogil=True, inline="always")
def _hit_robots(
    dx: float, dy: float, dz: float, ox: float, oy: float, oz: float, dh_i: float,
    best: float, mat: int, shade: float, robots: FloatArray, rob_min: FloatArray,
    robot_height_m: float, marker_band_m: float,
) -> tuple[float, int, float]:  # fmt: skip
    """The nearest robot in front of `best`: its side (the marker on the top band) or its
    top (the marker)."""
    reach = best * dh_i
    for j in range(robots.shape[0]):
        if reach < rob_min[j]:
            continue
        cx, cy, rr = robots[j, 0] - ox, robots[j, 1] - oy, robots[j, 2]
        qa = dx * dx + dy * dy
        qb = -2.0 * (dx * cx + dy * cy)
        qc = cx * cx + cy * cy - rr * rr
        disc = qb * qb - 4 * qa * qc
        hit_side = False
        if disc >= 0 and qa > 0:
            t = (-qb - math.sqrt(disc)) / (2 * qa)
            z = oz + t * dz
            if t > 0 and 0 <= z <= robot_height_m and t < best:
                band = z >= robot_height_m - marker_band_m
                side = int(robots[j, ROB_MARKER]) if band else ROBOT
                best, mat, shade, hit_side = t, side, 1.0, True
        if not hit_side and dz != 0.0:
            t = (robot_height_m - oz) / dz
            tx, ty = t * dx - cx, t * dy - cy
            if t > 0 and tx * tx + ty * ty <= rr * rr and t < best:
                best, mat, shade = t, int(robots[j, ROB_MARKER]), 1.0
        reach = best * dh_i
    return best, mat, shade


@njit(cache=True, nogil=True)
def _emit_row(
    row: FloatArray, v: int, noise: F32Array, pos: int, out: U8Array
) -> int:  # fmt: skip
    """One row of YUV into `out`: 4:2:2 (horizontal pixel pairs share their chroma), then the
    noise from the bank at `pos` (wrapping) and 8 bits. The bank's next position."""
    width_px = row.shape[0]
    n_noise = noise.shape[0]
    for u in range(0, width_px - 1, 2):
        for ch in (1, 2):
            pair = 0.5 * (row[u, ch] + row[u + 1, ch])
            row[u, ch] = pair
            row[u + 1, ch] = pair
    for u in range(width_px):
        for ch in range(3):
            val = row[u, ch] + noise[pos]
            pos += 1
            if pos == n_noise:
                pos = 0
            out[v, u, ch] = min(max(np.rint(val), 0.0), 255.0)
    return pos


@njit(cache=True, nogil=True)
def _segment_table(segments: FloatArray, ox: float, oy: float) -> FloatArray:
    """Per segment: its least horizontal distance from the camera, its direction e and its
    start w relative to the camera."""
    n_seg = segments.shape[0]
    seg = np.empty((n_seg, 5))
    for j in range(n_seg):
        ex = segments[j, SEG_X1] - segments[j, SEG_X0]
        ey = segments[j, SEG_Y1] - segments[j, SEG_Y0]
        wx, wy = segments[j, SEG_X0] - ox, segments[j, SEG_Y0] - oy
        along = min(max(-(wx * ex + wy * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        seg[j, 0] = math.hypot(wx + along * ex, wy + along * ey)
        seg[j, 1], seg[j, 2], seg[j, 3], seg[j, 4] = ex, ey, wx, wy
    return seg


@njit(cache=True, nogil=True)
def render_yuv(
    dirs: FloatArray,
    t_floor: FloatArray,
    dh: FloatArray,
    origin: FloatArray,
    pose: FloatArray,
    segments: FloatArray,
    robots: FloatArray,
    robot_height_m: float,
    marker_band_m: float,
    ball: FloatArray,
    field: FloatArray,
    colours: FloatArray,
    ball_light: FloatArray,
    rgb_to_yuv: FloatArray,
    yuv_offset: FloatArray,
    width_px: int,
    height_px: int,
    k: int,
    noise: F32Array,
    noise_start: int,
    out: U8Array,
) -> None:
    """Render into `out` (height, width, 3) YUV 4:2:2.

    dirs (N, 3), t_floor (N), dh (N): the robot-frame rays, their floor distance (inf where
    they do not go down) and horizontal length, N = (height k) x (width k) in raster order;
    origin: the camera centre in the robot frame; pose: x, y, theta of the robot; segments
    (S, 6), robots (R, 4: x, y, radius, marker material), ball (x, y, radius): the scene in
    the field frame; a robot wears its marker on its top and on the top `marker_band_m` of
    its side (ROBOT: no marker);
    ball_light: ambient, diffuse, shadow factor; noise: a flat bank of N(0, 1) samples
    already scaled per channel (Y, U, V interleaved), read from noise_start on (wrapping).
    """
    c, s = math.cos(pose[2]), math.sin(pose[2])
    ox = c * origin[0] - s * origin[1] + pose[0]
    oy = s * origin[0] + c * origin[1] + pose[1]
    oz = origin[2]
    # Per frame: how far (horizontally) each object is from the camera at the least.
    seg = _segment_table(segments, ox, oy)
    n_rob = robots.shape[0]
    rob_min = np.empty(n_rob)
    for j in range(n_rob):
        rob_min[j] = max(math.hypot(robots[j, 0] - ox, robots[j, 1] - oy) - robots[j, 2], 0.0)
    bx, by, br = ball[0] - ox, ball[1] - oy, ball[2]
    ball_min = max(math.hypot(bx, by) - br, 0.0)
    bcc = bx * bx + by * by + (br - oz) * (br - oz) - br * br
    shadow_r2 = (0.8 * br) ** 2
    wk = width_px * k
    inv_kk = 1.0 / (k * k)
    pos = noise_start % noise.shape[0]
    row = np.empty((width_px, 3))
    for v in range(height_px):
        for u in range(width_px):
            r_acc, g_acc, b_acc = 0.0, 0.0, 0.0
            for a in range(k):
                for b in range(k):
                    i = (v * k + a) * wk + u * k + b
                    rx, ry = dirs[i, 0], dirs[i, 1]
                    dx, dy, dz = c * rx - s * ry, s * rx + c * ry, dirs[i, 2]
                    best = t_floor[i]
                    mat = BACKGROUND
                    shade = 1.0
                    if best < np.inf:
                        fx, fy = ox + best * dx, oy + best * dy
                        mat = LINE if _on_line(fx, fy, field) else CARPET
                        if (fx - ball[0]) ** 2 + (fy - ball[1]) ** 2 < shadow_r2:
                            shade = ball_light[2]
                    best, mat, shade = _hit_walls(
                        dx, dy, dz, oz, dh[i], best, mat, shade, segments, seg
                    )
                    best, mat, shade = _hit_robots(
                        dx, dy, dz, ox, oy, oz, dh[i], best, mat, shade, robots, rob_min,
                        robot_height_m, marker_band_m,
                    )  # fmt: skip
                    if best * dh[i] >= ball_min:
                        # The ball: a sphere resting on the floor; d is a unit vector.
                        qb = dx * bx + dy * by + dz * (br - oz)
                        disc = qb * qb - bcc
                        if disc >= 0:
                            t = qb - math.sqrt(disc)
                            if 0 < t < best:
                                nz = (oz + t * dz - br) / br
                                best, mat = t, BALL
                                shade = ball_light[0] + ball_light[1] * min(max(nz, 0.0), 1.0)
                    r_acc += colours[mat, 0] * shade
                    g_acc += colours[mat, 1] * shade
                    b_acc += colours[mat, 2] * shade
            r_acc *= inv_kk
            g_acc *= inv_kk
            b_acc *= inv_kk
            for ch in range(3):
                row[u, ch] = (
                    rgb_to_yuv[ch, 0] * r_acc
                    + rgb_to_yuv[ch, 1] * g_acc
                    + rgb_to_yuv[ch, 2] * b_acc
                    + yuv_offset[ch]
                )
        pos = _emit_row(row, v, noise, pos, out)


def warm_up() -> None:
    """Load (or on a cold cache, compile) the renderer before the first frame is due: one
    pixel of one robot, a wall and the ball, in the types `Renderer.render` passes. A camera
    thread that compiles while the loop runs holds numba's compiler lock for seconds."""
    one = np.ones(1)
    render_yuv(
        np.array([[0.0, 0.6, -0.8]]), one, one, np.array([0.0, 0.0, 0.5]), np.zeros(3),
        np.array([[1.0, -1.0, 1.0, 1.0, 0.5, WALL]]), np.array([[0.5, 0.5, 0.2, CYAN]]), 0.4,
        0.1, np.array([0.0, 0.5, 0.1]), np.ones(6), np.ones((MAGENTA + 1, 3)), np.ones(3),
        np.eye(3), np.zeros(3), 1, 1, 1, np.zeros(1, dtype=np.float32), 0,
        np.empty((1, 1, 3), dtype=np.uint8),
    )  # fmt: skip
