"""Drive the localizer through the simulated world and measure it against the truth.

A library for tests and the coming `csfd bench localization`: a robot drives a route over
the whole field (a figure-eight at the configured top speed) among moving robots and a
moving ball, in a world whose field is `field_error_m` larger than the model (as a real
venue is); its odometry has a scale error, a heading drift per metre and noise; the LMS200's
scans (361 beams, range noise, each beam cast from where the laser was when it was
measured) are stamped at their completion and delivered `scan_latency_s` later, after the
next odometry reading, so the filter applies them late. `Tour` drives straight runs and
turns on the spot instead. The kidnap trial drives small circles and displaces the robot
without odometry. Virtual time throughout: the figures do
not depend on the machine, except the CPU time per scan.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.localization import GoalCue, LocalizationStatus
from csfd.model.sensing import LaserScan, OdometryReading
from csfd.modeling.localization.filter import (
    LocalizationSetup,
    Localizer,
    apply_goal_cue,
    correct_scan,
    expected_goal_bearing,
    predict_odometry,
    relative,
)
from csfd.modeling.localization.timing import LMS200_REVOLUTION_S, ScanTiming
from csfd.sim.world import World

FloatArray = npt.NDArray[np.float64]

LASER_MOUNT = Pose2D(0.1, 0.0, 0.0)
# The LMS200's 180 deg at 0.5 deg, in the laser frame.
BEAM_ANGLES_RAD = np.radians(np.arange(-90.0, 90.25, 0.5))
LASER_MAX_RANGE_M = 8.0
# Error above this counts as lost in the figures (the lost_share definition).
LOST_ERROR_M = 0.3


@dataclass(frozen=True, slots=True)
class RouteConfig:
    duration_s: float = 60.0
    speed_m_s: float = 1.5
    others: int = 6
    others_speed_m_s: float = 1.0
    field_error_m: float = 0.01
    # Odometry: translation scale error, turn scale error, heading drift per metre driven,
    # and white noise per reading.
    odometry_scale_error: float = 0.03
    odometry_turn_scale_error: float = 0.02
    heading_drift_rad_per_m: float = 0.01
    odometry_noise_m: float = 0.002
    odometry_noise_rad: float = 0.002
    range_sigma_m: float = 0.005
    odometry_period_s: float = 0.1
    scan_period_s: float = 0.1
    # Scans complete (their stamp) at this offset into each odometry period and are
    # delivered this long after; the world's LMS200 sweeps at this revolution time (0: every
    # beam at the stamp).
    scan_offset_s: float = 0.05
    scan_latency_s: float = 0.07
    laser_revolution_s: float = LMS200_REVOLUTION_S
    # The camera's goal sightings (the cue that settles the field's half): field of view
    # (docs/reference/planning_team.md 6.4: +-60 deg) and bearing noise (ours).
    goal_cues: bool = True
    # (start, end) of a time window in which the laser sees nothing (every beam NaN).
    blind_s: tuple[float, float] | None = None
    camera_half_fov_rad: float = math.radians(60.0)
    cue_sigma_rad: float = math.radians(2.0)
    seed: int = 0


@dataclass(frozen=True, slots=True)
class ErrorFigures:
    rms_xy_m: float
    rms_theta_deg: float
    max_xy_m: float
    lost_share: float


@dataclass(frozen=True, slots=True, eq=False)
class RouteRun:
    """One run: the figures, the odometry baseline's, and the traces behind them."""

    localization: ErrorFigures
    odometry: ErrorFigures
    scan_ms_mean: float
    scan_ms_p99: float
    time_s: FloatArray
    truth: FloatArray  # (N, 3) x, y, theta at each evaluated instant
    estimate: FloatArray
    dead_reckoning: FloatArray
    lost: npt.NDArray[np.bool_]
    scan_ms: FloatArray  # CPU time of each scan's correction
    # Other estimators fed the same readings and scans (`drive(baselines=...)`), by name.
    baselines: dict[str, BaselineRun] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True, slots=True, eq=False)
class BaselineRun:
    """Another estimator's figures and trace on the same route (evaluated at the same
    instants as the localizer)."""

    figures: ErrorFigures
    estimate: FloatArray
    scan_ms: FloatArray


class Estimator(Protocol):
    """A pose estimator fed the route's odometry and scans beside the localizer (the
    benchmark's particle filter): `scan` gets each scan with the odometry pose at its
    measuring time, `pose` answers for the newest odometry pose."""

    def scan(self, scan: LaserScan, measured_s: float, odometry: Pose2D) -> None: ...

    def pose(self, odometry: Pose2D) -> Pose2D: ...


class Motion:
    """A robot's true motion: its pose at any time and the odometry's true increment."""

    def pose(self, t_s: float) -> Pose2D:
        raise NotImplementedError

    def increment(self, t0_s: float, t1_s: float) -> Pose2D:
        return relative(self.pose(t0_s), self.pose(t1_s))


class FigureEight(Motion):
    """A Lissajous figure-eight over the whole field at constant speed, starting
    `phase_share` of the way round (robots on the same figure, spread out)."""

    def __init__(
        self, geometry: FieldGeometry, speed_m_s: float, margin_m: float = 0.7,
        phase_share: float = 0.0,
    ) -> None:  # fmt: skip
        u = np.linspace(0.0, 2.0 * math.pi, 4001)
        ax, ay = geometry.half_length_m - margin_m, geometry.half_width_m - margin_m
        self._xy = np.stack([ax * np.sin(u), ay * np.sin(2.0 * u)], axis=1)
        steps = np.hypot(*np.diff(self._xy, axis=0).T)
        self._s = np.concatenate([[0.0], np.cumsum(steps)])
        self._speed = speed_m_s
        self._phase_m = phase_share * float(self._s[-1])

    def pose(self, t_s: float) -> Pose2D:
        s = (t_s * self._speed + self._phase_m) % self._s[-1]
        arc = self._s
        k = min(int(np.searchsorted(arc, s, side="right")) - 1, len(arc) - 2)
        share = (s - arc[k]) / (arc[k + 1] - arc[k])
        a, b = self._xy[k], self._xy[k + 1]
        p = a + share * (b - a)
        return Pose2D(float(p[0]), float(p[1]), math.atan2(b[1] - a[1], b[0] - a[0]))


class Tour(Motion):
    """Random waypoints over the field: turn in place towards the next one at
    `turn_rad_s`, drive there straight at `speed_m_s`, repeat (the hard case for the
    scan-to-odometry timing: fast turns on the spot)."""

    def __init__(
        self, geometry: FieldGeometry, speed_m_s: float, turn_rad_s: float, seed: int,
        duration_s: float, margin_m: float = 0.7,
    ) -> None:  # fmt: skip
        rng = np.random.default_rng(seed)
        hl, hw = geometry.half_length_m - margin_m, geometry.half_width_m - margin_m
        pose, t = Pose2D(-hl, 0.0, 0.0), 0.0
        # Pieces: (start time, start pose, speed, turn rate, duration).
        self._pieces: list[tuple[float, Pose2D, float, float, float]] = []
        while t < duration_s:
            target = Point(rng.uniform(-hl, hl), rng.uniform(-hw, hw))
            turn = wrap_angle(pose.point.bearing_to(target) - pose.theta_rad)
            dt_turn = abs(turn) / turn_rad_s
            self._pieces.append((t, pose, 0.0, math.copysign(turn_rad_s, turn), dt_turn))
            t += dt_turn
            pose = Pose2D(pose.x_m, pose.y_m, wrap_angle(pose.theta_rad + turn))
            dist = pose.point.distance_to(target)
            self._pieces.append((t, pose, speed_m_s, 0.0, dist / speed_m_s))
            t += dist / speed_m_s
            pose = Pose2D(target.x_m, target.y_m, pose.theta_rad)
        self._starts = np.array([piece[0] for piece in self._pieces])

    def pose(self, t_s: float) -> Pose2D:
        k = max(int(np.searchsorted(self._starts, t_s, side="right")) - 1, 0)
        t0, start, v, w, dur = self._pieces[k]
        dt = min(max(t_s - t0, 0.0), dur)
        moved = start.compose(Pose2D(v * dt, 0.0, 0.0))
        return Pose2D(moved.x_m, moved.y_m, wrap_angle(start.theta_rad + w * dt))


class KidnappedCircle(Motion):
    """Constant speed and turn rate from `start`; at `kidnap_s` the robot is carried
    `shift_m` along the field direction `shift_dir_rad` and turned by `turn_rad`, which the
    odometry does not see."""

    def __init__(
        self, start: Pose2D, v_m_s: float, omega_rad_s: float, kidnap_s: float,
        shift_m: float, shift_dir_rad: float, turn_rad: float,
    ) -> None:  # fmt: skip
        self._start, self._v, self._w, self.kidnap_s = start, v_m_s, omega_rad_s, kidnap_s
        before = self._arc(start, kidnap_s)
        self._after = Pose2D(
            before.x_m + shift_m * math.cos(shift_dir_rad),
            before.y_m + shift_m * math.sin(shift_dir_rad),
            wrap_angle(before.theta_rad + turn_rad),
        )

    def _arc(self, p: Pose2D, dt: float) -> Pose2D:
        th = self._w * dt
        if abs(self._w) < 1e-9:
            return p.compose(Pose2D(self._v * dt, 0.0, 0.0))
        r = self._v / self._w
        return p.compose(Pose2D(r * math.sin(th), r * (1.0 - math.cos(th)), th))

    def pose(self, t_s: float) -> Pose2D:
        if t_s < self.kidnap_s:
            return self._arc(self._start, t_s)
        return self._arc(self._after, t_s - self.kidnap_s)

    def increment(self, t0_s: float, t1_s: float) -> Pose2D:
        if t0_s < self.kidnap_s <= t1_s:
            first = relative(self.pose(t0_s), self._arc(self._start, self.kidnap_s))
            return first.compose(relative(self._after, self.pose(t1_s)))
        return relative(self.pose(t0_s), self.pose(t1_s))


def _others(
    geometry: FieldGeometry, count: int, speed_m_s: float
) -> Callable[[float], list[Point]]:
    """Robots circling at spread-out centres (their positions at a time)."""
    hl, hw = geometry.half_length_m, geometry.half_width_m
    centres = [
        (hl * (-0.7 + 1.4 * (i % 3) / 2.0), hw * (0.45 if i % 2 else -0.45)) for i in range(count)
    ]
    radii = [0.6 + 0.1 * i for i in range(count)]

    def at(t_s: float) -> list[Point]:
        out = []
        for i, ((cx, cy), r) in enumerate(zip(centres, radii, strict=True)):
            phase = (speed_m_s / r) * t_s * (1 if i % 2 else -1) + i
            out.append(Point(cx + r * math.cos(phase), cy + r * math.sin(phase)))
        return out

    return at


# The sweep is simulated in this many groups of beams, each cast from the laser's pose at
# the group's mean time (2 ms apart at most for a 0.5 deg scan).
SWEEP_GROUPS = 10


def swept_scan(
    world: World, motion: Motion, stamp_s: float, timing: ScanTiming, sigma_m: float,
    rng: np.random.Generator,
) -> FloatArray:  # fmt: skip
    """A scan stamped at its completion, each beam cast from where the laser was when the
    LMS200 measured it (`timing`; `ScanTiming(0.0)`: all at the stamp)."""
    offsets = timing.beam_offsets_s(BEAM_ANGLES_RAD)
    order = np.argsort(offsets)
    r = np.full(len(BEAM_ANGLES_RAD), np.inf)
    for group in np.array_split(order, SWEEP_GROUPS if timing.revolution_s > 0.0 else 1):
        laser = motion.pose(stamp_s + float(offsets[group].mean())).compose(LASER_MOUNT)
        hits = world.cast_rays(laser.point, BEAM_ANGLES_RAD[group] + laser.theta_rad,
                               LASER_MAX_RANGE_M, ignore="me")  # fmt: skip
        r[group] = hits.range_m
    noisy = r + rng.normal(0.0, sigma_m, r.shape)
    noisy[~np.isfinite(r)] = np.nan
    return np.asarray(noisy, dtype=np.float64)


def _goal_cues(
    pose: Pose2D, geometry: FieldGeometry, stamp_s: float, config: RouteConfig,
    rng: np.random.Generator,
) -> list[GoalCue]:  # fmt: skip
    """The goals the front camera sees from the true pose, with bearing noise."""
    out = []
    for opponent in (True, False):
        bearing = expected_goal_bearing(pose, opponent, geometry)
        if abs(bearing) <= config.camera_half_fov_rad:
            noisy = bearing + rng.normal(0.0, config.cue_sigma_rad)
            out.append(GoalCue(opponent, noisy, stamp_s))
    return out


def _figures(err_xy: FloatArray, err_th: FloatArray, lost: npt.NDArray[np.bool_]) -> ErrorFigures:
    return ErrorFigures(
        rms_xy_m=float(np.sqrt(np.mean(err_xy**2))),
        rms_theta_deg=float(np.degrees(np.sqrt(np.mean(err_th**2)))),
        max_xy_m=float(err_xy.max()),
        lost_share=float(np.mean(lost | (err_xy > LOST_ERROR_M))),
    )


def drive(
    model_geometry: FieldGeometry,
    motion: Motion,
    config: RouteConfig,
    setup: LocalizationSetup | None = None,
    baselines: Mapping[str, Callable[[Pose2D], Estimator]] | None = None,
) -> RouteRun:
    """Run the localizer on `motion` for `config.duration_s` of virtual time; each of
    `baselines` (a factory taking the start pose) is fed the same odometry and scans."""
    rng = np.random.default_rng(config.seed)
    e = config.field_error_m
    world_geometry = dataclasses.replace(
        model_geometry, length_m=model_geometry.length_m + e, width_m=model_geometry.width_m + e
    )
    world = World(world_geometry)
    start = motion.pose(0.0)
    world.add_robot("me", start)
    others = _others(world_geometry, config.others, config.others_speed_m_s)
    for i, p in enumerate(others(0.0)):
        world.add_robot(f"o{i}", Pose2D(p.x_m, p.y_m, 0.0))
    setup = setup or LocalizationSetup.for_field(model_geometry, LASER_MOUNT)
    odo = Pose2D(0.0, 0.0, 0.0)
    state = Localizer.starting_at(start, 0.05, math.radians(2.0), 0.0, odo)
    others_run = {name: make(start) for name, make in (baselines or {}).items()}
    other_est: dict[str, list[tuple[float, float, float]]] = {n: [] for n in others_run}
    other_cpu: dict[str, list[float]] = {n: [] for n in others_run}
    readings: list[tuple[float, Pose2D]] = [(0.0, odo)]

    events: list[tuple[float, int, float]] = []  # (delivery time, kind 0 odo / 1 scan, stamp)
    n_odo = int(config.duration_s / config.odometry_period_s)
    events += [
        (k * config.odometry_period_s, 0, k * config.odometry_period_s) for k in range(1, n_odo + 1)
    ]
    t = config.scan_offset_s
    while t + config.scan_latency_s <= config.duration_s:
        events.append((t + config.scan_latency_s, 1, t))
        t += config.scan_period_s
    events.sort()

    last_odo_s = 0.0
    times, truth, est, dead, lost, cpu = [], [], [], [], [], []
    for _, kind, stamp in events:
        if kind == 0:
            inc = motion.increment(last_odo_s, stamp)
            dist = math.hypot(inc.x_m, inc.y_m)
            noisy = Pose2D(
                inc.x_m * (1.0 + config.odometry_scale_error)
                + rng.normal(0.0, config.odometry_noise_m),
                inc.y_m * (1.0 + config.odometry_scale_error),
                inc.theta_rad * (1.0 + config.odometry_turn_scale_error)
                + config.heading_drift_rad_per_m * dist
                + rng.normal(0.0, config.odometry_noise_rad),
            )
            odo = odo.compose(noisy)
            last_odo_s = stamp
            readings.append((stamp, odo))
            state = predict_odometry(OdometryReading(odo, stamp), state, setup)
            continue
        here = motion.pose(stamp)
        world.set_robot_pose("me", here)
        for i, p in enumerate(others(stamp)):
            if p.distance_to(here.point) < 0.6:  # keep them off our laser
                away = math.atan2(p.y_m - here.y_m, p.x_m - here.x_m)
                p = Point(here.x_m + 0.6 * math.cos(away), here.y_m + 0.6 * math.sin(away))
            world.set_robot_pose(f"o{i}", Pose2D(p.x_m, p.y_m, 0.0))
        world.ball = Point(1.5 * math.cos(0.8 * stamp), 1.2 * math.sin(0.8 * stamp))
        if config.goal_cues:
            for cue in _goal_cues(here, world_geometry, stamp, config, rng):
                state = apply_goal_cue(cue, state, setup)
        sweep = ScanTiming(config.laser_revolution_s)
        ranges = swept_scan(world, motion, stamp, sweep, config.range_sigma_m, rng)
        if config.blind_s is not None and config.blind_s[0] <= stamp < config.blind_s[1]:
            ranges[:] = np.nan
        began = time.thread_time()
        state = correct_scan(LaserScan(ranges, BEAM_ANGLES_RAD, stamp), state, setup)
        cpu.append((time.thread_time() - began) * 1e3)
        if others_run:
            scan_msg = LaserScan(ranges, BEAM_ANGLES_RAD, stamp)
            measured_s = stamp + float(sweep.beam_offsets_s(BEAM_ANGLES_RAD).mean())
            odo_then = _odometry_between(readings, measured_s)
            for name, estimator in others_run.items():
                began = time.thread_time()
                estimator.scan(scan_msg, measured_s, odo_then)
                other_cpu[name].append((time.thread_time() - began) * 1e3)
                guess = estimator.pose(odo)
                other_est[name].append((guess.x_m, guess.y_m, guess.theta_rad))
        latest = state.latest
        t_now = latest.stamp_s
        true_now = motion.pose(t_now)
        times.append(t_now)
        truth.append((true_now.x_m, true_now.y_m, true_now.theta_rad))
        est.append(latest.mean[:3])
        reckoned = start.compose(latest.odo)  # the odometry frame starts at zero
        dead.append((reckoned.x_m, reckoned.y_m, reckoned.theta_rad))
        lost.append(state.status is LocalizationStatus.LOST)

    tr, es, dr = np.array(truth), np.array(est), np.array(dead)
    lost_arr = np.array(lost, dtype=bool)

    def errors(a: FloatArray) -> tuple[FloatArray, FloatArray]:
        xy = np.hypot(a[:, 0] - tr[:, 0], a[:, 1] - tr[:, 1])
        th = np.abs(np.angle(np.exp(1j * (a[:, 2] - tr[:, 2]))))
        return xy, th

    loc_xy, loc_th = errors(es)
    odo_xy, odo_th = errors(dr)
    cpu_arr = np.array(cpu)
    baseline_runs = {}
    for name in others_run:
        arr = np.array(other_est[name])
        xy, th = errors(arr)
        baseline_runs[name] = BaselineRun(
            _figures(xy, th, np.zeros_like(lost_arr)), arr, np.array(other_cpu[name])
        )
    return RouteRun(
        localization=_figures(loc_xy, loc_th, lost_arr),
        odometry=_figures(odo_xy, odo_th, np.zeros_like(lost_arr)),
        scan_ms_mean=float(cpu_arr.mean()),
        scan_ms_p99=float(np.percentile(cpu_arr, 99)),
        time_s=np.array(times),
        truth=tr,
        estimate=es,
        dead_reckoning=dr,
        lost=lost_arr,
        scan_ms=cpu_arr,
        baselines=baseline_runs,
    )


def _odometry_between(readings: list[tuple[float, Pose2D]], t_s: float) -> Pose2D:
    """The odometry pose at `t_s`, interpolated between the readings around it (the last
    one's past the newest)."""
    for k in range(len(readings) - 1, 0, -1):  # the scan is recent: search from the end
        (t0, a), (t1, b) = readings[k - 1], readings[k]
        if t0 <= t_s <= t1:
            share = (t_s - t0) / (t1 - t0)
            return Pose2D(
                a.x_m + share * (b.x_m - a.x_m),
                a.y_m + share * (b.y_m - a.y_m),
                wrap_angle(a.theta_rad + share * wrap_angle(b.theta_rad - a.theta_rad)),
            )
    return readings[-1][1]


def recovery_time_s(
    run: RouteRun, kidnap_s: float, within_m: float = 0.1, hold_s: float = 1.0,
    estimate: FloatArray | None = None,
) -> float | None:  # fmt: skip
    """Time from the kidnap until the error of the localizer (or of `estimate`, a trace at
    the run's instants) stays below `within_m` for `hold_s` (None if it never does within
    the run)."""
    est = run.estimate if estimate is None else estimate
    err = np.hypot(est[:, 0] - run.truth[:, 0], est[:, 1] - run.truth[:, 1])
    t = run.time_s
    after = np.nonzero(t >= kidnap_s)[0]
    for k in after:
        window = (t >= t[k]) & (t <= t[k] + hold_s)
        if t[-1] < t[k] + hold_s:
            return None
        if np.all(err[window] < within_m):
            return float(t[k] - kidnap_s)
    return None


@dataclass(frozen=True, slots=True)
class KidnapResult:
    # From the kidnap until the error stays below 10 cm for 1 s (None: not within the run).
    recovery_s: float | None
    # From the kidnap until the filter first said it was lost (None: it never did).
    detected_s: float | None
    # The same recovery time for the odometry alone and for each baseline.
    odometry_recovery_s: float | None = None
    baseline_recovery_s: Mapping[str, float | None] = dataclasses.field(default_factory=dict)


def kidnap_trial(
    geometry: FieldGeometry,
    seed: int,
    *,
    kidnap_s: float = 2.0,
    duration_s: float = 8.0,
    shift_m: float = 1.0,
    turn_rad: float = math.pi / 2,
    setup: LocalizationSetup | None = None,
    baselines: Mapping[str, Callable[[Pose2D], Estimator]] | None = None,
) -> KidnapResult:
    """One kidnap: circling at 0.4 m/s from a random pose, displaced at `kidnap_s` by
    `shift_m` in a random direction and turned by `turn_rad`, without odometry."""
    rng = np.random.default_rng(seed)
    begin = Pose2D(
        rng.uniform(-geometry.half_length_m + 2.0, geometry.half_length_m - 2.0),
        rng.uniform(-geometry.half_width_m + 1.5, geometry.half_width_m - 1.5),
        rng.uniform(-math.pi, math.pi),
    )
    direction = rng.uniform(-math.pi, math.pi)
    motion = KidnappedCircle(begin, 0.4, 0.5, kidnap_s, shift_m, direction, turn_rad)
    run = drive(geometry, motion, RouteConfig(duration_s=duration_s, seed=seed), setup, baselines)
    lost = np.nonzero(run.lost & (run.time_s >= kidnap_s))[0]
    detected = float(run.time_s[lost[0]] - kidnap_s) if len(lost) else None
    others = {
        name: recovery_time_s(run, kidnap_s, estimate=b.estimate)
        for name, b in run.baselines.items()
    }
    odometry = recovery_time_s(run, kidnap_s, estimate=run.dead_reckoning)
    return KidnapResult(recovery_time_s(run, kidnap_s), detected, odometry, others)


def summary(
    geometry: FieldGeometry, config: RouteConfig | None = None, kidnaps: int = 10
) -> dict[str, dict[str, float | None]]:
    """The figures of one route run and `kidnaps` kidnap trials, keyed as the issue's
    `csfd bench localization --json` will print them (without the particle-filter baseline)."""
    config = config or RouteConfig()
    run = drive(geometry, FigureEight(geometry, config.speed_m_s), config)
    recoveries = [kidnap_trial(geometry, seed).recovery_s for seed in range(kidnaps)]
    known = sorted(t for t in recoveries if t is not None)
    median = float(np.median(known)) if len(known) * 2 > len(recoveries) else None

    def block(f: ErrorFigures) -> dict[str, float | None]:
        return {
            "rms_xy_m": f.rms_xy_m, "rms_theta_deg": f.rms_theta_deg, "max_xy_m": f.max_xy_m,
            "lost_share": f.lost_share,
        }  # fmt: skip

    return {
        "localization": {
            **block(run.localization),
            "scan_ms_mean": run.scan_ms_mean,
            "scan_ms_p99": run.scan_ms_p99,
            "kidnap_recovery_s": median,
        },
        "odometry": block(run.odometry),
    }


def plot_route(run: RouteRun, geometry: FieldGeometry, out: Path, title: str = "") -> None:
    """The true, estimated and dead-reckoned trajectories over the field, and the
    localization error over time (a PNG at `out`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    hl, hw = geometry.half_length_m, geometry.half_width_m
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 8), gridspec_kw={"height_ratios": [5, 2.4]})
    top.add_patch(Rectangle((-hl, -hw), 2 * hl, 2 * hw, fill=False, lw=1.5))
    gw, gd = geometry.goal_width_m / 2, geometry.goal_depth_m
    for x in (hl, -hl - gd):
        top.add_patch(Rectangle((x, -gw), gd, 2 * gw, alpha=0.2, color="gold"))
    top.plot(run.dead_reckoning[:, 0], run.dead_reckoning[:, 1], color="0.7", lw=0.8,
             label="odometry alone")  # fmt: skip
    top.plot(run.truth[:, 0], run.truth[:, 1], color="black", lw=2.0, label="truth")
    colours = ("tab:orange", "tab:green")
    for (name, baseline), colour in zip(run.baselines.items(), colours, strict=False):
        top.plot(baseline.estimate[:, 0], baseline.estimate[:, 1], color=colour, lw=0.6,
                 label=name.replace("_", " "))  # fmt: skip
    top.plot(run.estimate[:, 0], run.estimate[:, 1], color="tab:red", lw=0.8, label="estimate")
    top.set_xlim(-hl - gd - 0.2, hl + gd + 0.2)
    top.set_ylim(-hw - 0.2, hw + 0.2)
    top.set_aspect("equal")
    top.legend(loc="upper right", fontsize=8)
    top.set_title(title or "laser localization on the simulated route")
    err_cm = 100 * np.hypot(
        run.estimate[:, 0] - run.truth[:, 0], run.estimate[:, 1] - run.truth[:, 1]
    )
    err_deg = np.degrees(np.abs(np.angle(np.exp(1j * (run.estimate[:, 2] - run.truth[:, 2])))))
    bottom.plot(run.time_s, err_cm, color="tab:red", lw=0.8, label="position error (cm)")
    bottom.plot(run.time_s, err_deg, color="tab:blue", lw=0.8, label="heading error (deg)")
    for name, baseline in run.baselines.items():
        b_cm = 100 * np.hypot(
            baseline.estimate[:, 0] - run.truth[:, 0], baseline.estimate[:, 1] - run.truth[:, 1]
        )
        bottom.plot(run.time_s, b_cm, color="tab:orange", lw=0.6,
                    label=f"{name.replace('_', ' ')} position error (cm)")  # fmt: skip
    bottom.set_xlabel("time (s)")
    bottom.set_ylim(bottom=0.0)
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
