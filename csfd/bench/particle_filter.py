"""The benchmark's baseline: a plain likelihood-field Monte Carlo localization (Thrun,
Burgard and Fox, Probabilistic Robotics, ch. 6.4 and 8.3), written for `csfd bench
localization` to measure the line-matching localizer against.

500 particles, predicted with the odometry motion model (rotation, translation, rotation,
each with noise growing with the motion); weighted by 60 of the scan's beams looked up in a
likelihood field: the distance from each beam's end point to the nearest model wall
(scipy's Euclidean distance transform of the rasterized field model, 2 cm cells), scored as
a Gaussian hit (sigma 5 cm) mixed with uniform noise; resampled (low variance) when the
effective sample size falls below half; uniform random particles injected as the augmented
MCL does when the short-term mean likelihood falls below the long-term one (the kidnap
recovery). The estimate is the weighted mean. Vectorised numpy; no sweep model, no late-scan
replay: each scan is taken at its measuring time with the odometry interpolated there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import distance_transform_edt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Pose2D, wrap_angle
from csfd.model.sensing import LaserScan
from csfd.modeling.localization.field_model import field_model

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ParticleFilterParams:
    """The textbook's parameters, values ours (chosen for the simulated LMS200 and base)."""

    particles: int = 500
    beams: int = 60
    cell_m: float = 0.02
    hit_sigma_m: float = 0.05
    # Mixture weights of a hit and of a random return (over the laser's range).
    z_hit: float = 0.9
    z_random: float = 0.1
    max_range_m: float = 8.0
    min_range_m: float = 0.05
    # Odometry motion model (Probabilistic Robotics table 5.6): rotation noise per radian
    # turned and per metre driven, translation noise per metre and per radian; the floors
    # keep the particles spread while standing.
    alpha_rot_rot: float = 0.05
    alpha_rot_trans: float = 0.02
    alpha_trans_trans: float = 0.05
    alpha_trans_rot: float = 0.01
    floor_trans_m: float = 0.002
    floor_rot_rad: float = math.radians(0.2)
    # Augmented MCL: long- and short-term averages of the mean likelihood.
    alpha_slow: float = 0.001
    alpha_fast: float = 0.1
    start_sigma_xy_m: float = 0.05
    start_sigma_theta_rad: float = math.radians(2.0)


class LikelihoodField:
    """Log-likelihood of a beam end point, on a grid over the field and its goals."""

    def __init__(self, geometry: FieldGeometry, mount: Pose2D, p: ParticleFilterParams) -> None:
        model = field_model(geometry)
        margin = 0.5
        self.x0 = -geometry.half_length_m - geometry.goal_depth_m - margin
        self.y0 = -geometry.half_width_m - margin
        nx = int(math.ceil(2 * (-self.x0) / p.cell_m)) + 1
        ny = int(math.ceil(2 * (-self.y0) / p.cell_m)) + 1
        walls = np.zeros((nx, ny), dtype=bool)
        for start, direction, length in zip(
            model.start, model.direction, model.length_m, strict=True
        ):
            t = np.arange(0.0, length + p.cell_m / 2, p.cell_m / 2)
            pts = start + t[:, None] * direction
            ix = np.round((pts[:, 0] - self.x0) / p.cell_m).astype(np.int64)
            iy = np.round((pts[:, 1] - self.y0) / p.cell_m).astype(np.int64)
            walls[ix, iy] = True
        distance_m = distance_transform_edt(~walls) * p.cell_m
        hit = np.exp(-0.5 * (distance_m / p.hit_sigma_m) ** 2)
        self.random_log = math.log(p.z_random / p.max_range_m)
        self.log_p = np.log(p.z_hit * hit + p.z_random / p.max_range_m)
        self.cell_m = p.cell_m
        self.mount = mount

    def score(self, particles: FloatArray, local: FloatArray) -> FloatArray:
        """Each particle's (K x 3) summed log-likelihood of the end points (N x 2, robot
        frame)."""
        c, s = np.cos(particles[:, 2:3]), np.sin(particles[:, 2:3])
        fx = particles[:, 0:1] + c * local[None, :, 0] - s * local[None, :, 1]
        fy = particles[:, 1:2] + s * local[None, :, 0] + c * local[None, :, 1]
        ix = np.round((fx - self.x0) / self.cell_m).astype(np.int64)
        iy = np.round((fy - self.y0) / self.cell_m).astype(np.int64)
        inside = (ix >= 0) & (ix < self.log_p.shape[0]) & (iy >= 0) & (iy < self.log_p.shape[1])
        logs = np.full(ix.shape, self.random_log)
        logs[inside] = self.log_p[ix[inside], iy[inside]]
        return np.asarray(logs.sum(axis=1), dtype=np.float64)


class ParticleFilter:
    """The benchmark's MCL (the route's `Estimator`): `scan` with the odometry pose at the
    scan's measuring time, `pose` for the newest odometry pose."""

    def __init__(
        self,
        geometry: FieldGeometry,
        mount: Pose2D,
        start: Pose2D,
        seed: int,
        params: ParticleFilterParams | None = None,
    ) -> None:
        self.p = p = params or ParticleFilterParams()
        self.geometry = geometry
        self.field = LikelihoodField(geometry, mount, p)
        self.rng = np.random.default_rng(seed)
        n = p.particles
        self.particles = np.column_stack([
            start.x_m + self.rng.normal(0.0, p.start_sigma_xy_m, n),
            start.y_m + self.rng.normal(0.0, p.start_sigma_xy_m, n),
            start.theta_rad + self.rng.normal(0.0, p.start_sigma_theta_rad, n),
        ])  # fmt: skip
        self.weights = np.full(n, 1.0 / n)
        self.odometry = Pose2D(0.0, 0.0, 0.0)
        self.w_slow = self.w_fast = 0.0
        self.mean = start

    def _predict(self, odometry: Pose2D) -> None:
        """Sample the motion model for the odometry's motion since the last scan."""
        p, a, b = self.p, self.odometry, odometry
        dx, dy = b.x_m - a.x_m, b.y_m - a.y_m
        trans = math.hypot(dx, dy)
        rot1 = wrap_angle(math.atan2(dy, dx) - a.theta_rad) if trans > 1e-6 else 0.0
        if abs(rot1) > math.pi / 2:  # driving backwards: a half-turn rotation would be noise
            rot1, trans = wrap_angle(rot1 + math.pi), -trans
        rot2 = wrap_angle(b.theta_rad - a.theta_rad - rot1)
        n = len(self.particles)
        sd_rot1 = p.alpha_rot_rot * abs(rot1) + p.alpha_rot_trans * abs(trans) + p.floor_rot_rad
        sd_trans = (
            p.alpha_trans_trans * abs(trans)
            + p.alpha_trans_rot * (abs(rot1) + abs(rot2))
            + p.floor_trans_m
        )
        sd_rot2 = p.alpha_rot_rot * abs(rot2) + p.alpha_rot_trans * abs(trans) + p.floor_rot_rad
        r1 = rot1 + self.rng.normal(0.0, sd_rot1, n)
        t = trans + self.rng.normal(0.0, sd_trans, n)
        r2 = rot2 + self.rng.normal(0.0, sd_rot2, n)
        th = self.particles[:, 2] + r1
        self.particles[:, 0] += t * np.cos(th)
        self.particles[:, 1] += t * np.sin(th)
        self.particles[:, 2] = np.angle(np.exp(1j * (th + r2)))
        self.odometry = odometry

    def _end_points(self, scan: LaserScan) -> FloatArray:
        """The end points of `beams` evenly spread beams with a return (robot frame)."""
        p, m = self.p, self.field.mount
        r = np.asarray(scan.range_m, dtype=np.float64)
        a = np.asarray(scan.angle_rad, dtype=np.float64)
        pick = np.linspace(0, len(r) - 1, min(p.beams, len(r))).round().astype(np.int64)
        r, a = r[pick], a[pick]
        ok = np.isfinite(r) & (r >= p.min_range_m) & (r < p.max_range_m)
        r, a = r[ok], a[ok] + m.theta_rad
        return np.column_stack([
            m.x_m + r * np.cos(a), m.y_m + r * np.sin(a)
        ])  # fmt: skip

    def scan(self, scan: LaserScan, measured_s: float, odometry: Pose2D) -> None:
        del measured_s  # taken at its measuring time: `odometry` is the pose there
        self._predict(odometry)
        local = self._end_points(scan)
        if len(local) == 0:
            return
        log_w = self.field.score(self.particles, local)
        per_beam = float(np.exp(np.mean(log_w) / len(local)))
        w = np.exp(log_w - log_w.max()) * self.weights
        w /= w.sum()
        self.weights = w
        self._update_mean()
        p = self.p
        self.w_slow += p.alpha_slow * (per_beam - self.w_slow) if self.w_slow else per_beam
        self.w_fast += p.alpha_fast * (per_beam - self.w_fast) if self.w_fast else per_beam
        if 1.0 / float(np.sum(w * w)) < len(w) / 2:
            self._resample(max(0.0, 1.0 - self.w_fast / self.w_slow))

    def _resample(self, random_share: float) -> None:
        n = len(self.particles)
        positions = (self.rng.random() + np.arange(n)) / n
        index = np.minimum(np.searchsorted(np.cumsum(self.weights), positions), n - 1)
        self.particles = self.particles[index]
        injected = int(round(random_share * n))
        if injected:
            g = self.geometry
            self.particles[:injected] = np.column_stack([
                self.rng.uniform(-g.half_length_m, g.half_length_m, injected),
                self.rng.uniform(-g.half_width_m, g.half_width_m, injected),
                self.rng.uniform(-math.pi, math.pi, injected),
            ])  # fmt: skip
        self.weights = np.full(n, 1.0 / n)

    def _update_mean(self) -> None:
        w, x = self.weights, self.particles
        th = math.atan2(float(np.sum(w * np.sin(x[:, 2]))), float(np.sum(w * np.cos(x[:, 2]))))
        self.mean = Pose2D(float(np.sum(w * x[:, 0])), float(np.sum(w * x[:, 1])), th)

    def pose(self, odometry: Pose2D) -> Pose2D:
        """The weighted mean, moved on by the odometry since the last scan."""
        local = self.odometry.to_local(odometry.point)
        step = Pose2D(
            local.x_m, local.y_m, wrap_angle(odometry.theta_rad - self.odometry.theta_rad)
        )
        return self.mean.compose(step)
