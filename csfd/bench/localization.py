"""Laser localization against the truth, beside odometry alone and a particle filter.

In the simulated world (virtual time; csfd.sim.localization_route): each of --robots robots
drives its own route over the whole field at the configured top speed ([planner.motion]
v_max_m_s), figure-eights spread round the figure and tours of straight runs with turns on
the spot at the base's top turn rate ([pioneer] max_omega_rad_s), among 6 other robots that
move, the ball rolling; the world's field 1 cm longer and wider than the model; the
Pioneer's odometry with 3 % scale error, 2 % turn scale error and 0.01 rad/m heading drift;
the LMS200's 361-beam scans swept, stamped at completion and delivered late. The localizer
([localization]), the odometry alone, and a plain likelihood-field Monte Carlo localization
(500 particles, 60 beams; csfd.bench.particle_filter) see the same readings and scans;
every robot's figures are pooled. The kidnap trials (--kidnaps, 1 m and 90 degrees without
odometry each) run separately.

Figures: RMS and largest position error, RMS heading error, `lost_share` (the share of the
time the error exceeds 0.3 m or the localizer says it is lost), CPU time per processed scan
(thread time; the machine's load shows in it, the rest is virtual time and exact), and the
kidnap recovery: the median over the trials of the time until the error stays below 10 cm
for 1 s (null where most trials never do). `--json` prints one object as the last line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from csfd import progress
from csfd.cliargs import add_config_dir, non_negative_int, positive_float, positive_int
from csfd.config import Config, load_config
from csfd.model.geometry import Pose2D
from csfd.modeling.pose import setup_from_config
from csfd.sim.localization_route import (
    LASER_MOUNT,
    LOST_ERROR_M,
    Estimator,
    FigureEight,
    Motion,
    RouteConfig,
    RouteRun,
    Tour,
    drive,
    kidnap_trial,
    plot_route,
)

FloatArray = npt.NDArray[np.float64]
PARTICLE_FILTER = "particle_filter"
ESTIMATORS = ("localization", "odometry", PARTICLE_FILTER)


def _emit(line: str) -> None:
    """Command output (this module is the `csfd bench localization` command)."""
    sys.stdout.write(line + "\n")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robots", type=positive_int, default=4, help="routes, one robot each")
    p.add_argument(
        "--duration", type=positive_float, default=60.0, help="seconds per route (virtual time)"
    )
    p.add_argument("--kidnaps", type=non_negative_int, default=10, help="kidnap trials")
    p.add_argument("--seed", type=non_negative_int, default=0)
    p.add_argument(
        "--plot", type=Path, metavar="DIR", help="write each route's trajectories (PNG) into DIR"
    )
    add_config_dir(p)


def routes(config: Config, robots: int, duration_s: float) -> list[tuple[str, Motion]]:
    """The robots' routes: figure-eights spread round the figure, and tours (every second
    robot) turning on the spot at the base's top rate."""
    field, speed = config.field, config.planner.motion.v_max_m_s
    turn = config.pioneer.max_omega_rad_s
    out: list[tuple[str, Motion]] = []
    for i in range(robots):
        if i % 2 == 0:
            out.append(
                (f"figure-eight {i // 2}", FigureEight(field, speed, phase_share=i / robots))
            )
        else:
            out.append((f"tour {i // 2}", Tour(field, speed, turn, i, duration_s)))
    return out


def _particle_filter(config: Config, seed: int) -> Callable[[Pose2D], Estimator]:
    from csfd.bench.particle_filter import ParticleFilter

    return lambda start: ParticleFilter(config.field, LASER_MOUNT, start, seed)


@dataclass(frozen=True, slots=True)
class Pooled:
    """Every robot's errors at every evaluated instant, one estimator."""

    xy_m: FloatArray
    theta_rad: FloatArray
    lost: npt.NDArray[np.bool_]
    scan_ms: FloatArray | None

    def figures(self, kidnap_recovery_s: float | None) -> dict[str, float | None]:
        cpu = self.scan_ms
        return {
            "rms_xy_m": float(np.sqrt(np.mean(self.xy_m**2))),
            "rms_theta_deg": float(np.degrees(np.sqrt(np.mean(self.theta_rad**2)))),
            "max_xy_m": float(self.xy_m.max()),
            "lost_share": float(np.mean(self.lost | (self.xy_m > LOST_ERROR_M))),
            "scan_ms_mean": None if cpu is None else float(cpu.mean()),
            "scan_ms_p99": None if cpu is None else float(np.percentile(cpu, 99)),
            "kidnap_recovery_s": kidnap_recovery_s,
        }


def _errors(run: RouteRun, estimate: FloatArray) -> tuple[FloatArray, FloatArray]:
    xy = np.hypot(estimate[:, 0] - run.truth[:, 0], estimate[:, 1] - run.truth[:, 1])
    theta = np.abs(np.angle(np.exp(1j * (estimate[:, 2] - run.truth[:, 2]))))
    return xy, theta


def pool(runs: Sequence[RouteRun]) -> dict[str, Pooled]:
    """The runs' errors concatenated, per estimator."""
    out = {}
    for name in ESTIMATORS:
        xy, th, lost, cpu = [], [], [], []
        for run in runs:
            if name == "localization":
                est, lost_run, ms = run.estimate, run.lost, run.scan_ms
            elif name == "odometry":
                est, lost_run, ms = run.dead_reckoning, np.zeros_like(run.lost), None
            else:
                b = run.baselines[name]
                est, lost_run, ms = b.estimate, np.zeros_like(run.lost), b.scan_ms
            e_xy, e_th = _errors(run, est)
            xy.append(e_xy)
            th.append(e_th)
            lost.append(lost_run)
            if ms is not None:
                cpu.append(ms)
        out[name] = Pooled(
            np.concatenate(xy),
            np.concatenate(th),
            np.concatenate(lost),
            np.concatenate(cpu) if cpu else None,
        )
    return out


def median_recovery_s(times: Sequence[float | None]) -> float | None:
    """The median over the trials, a trial that never recovered counting as infinitely
    long (null when half or more never did)."""
    if not times:
        return None
    ordered = sorted(math.inf if t is None else t for t in times)
    median = float(np.median(ordered))
    return median if math.isfinite(median) else None


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir, "alpha")  # any robot: only shared sections are used
    field = config.field
    setup = setup_from_config(config.localization, field, LASER_MOUNT)
    plans = routes(config, args.robots, args.duration)
    route_config = RouteConfig(duration_s=args.duration, speed_m_s=config.planner.motion.v_max_m_s)
    runs: list[RouteRun] = []
    kidnaps: dict[str, list[float | None]] = {name: [] for name in ESTIMATORS}
    total = len(plans) + args.kidnaps
    with progress.steps("localization runs", total) as advance:
        for i, (_, motion) in enumerate(plans):
            seeded = RouteConfig(**{**_fields(route_config), "seed": args.seed + i})
            pf = {PARTICLE_FILTER: _particle_filter(config, args.seed + i)}
            runs.append(drive(field, motion, seeded, setup, pf))
            advance(1)
        for k in range(args.kidnaps):
            seed = args.seed + k
            pf = {PARTICLE_FILTER: _particle_filter(config, seed)}
            trial = kidnap_trial(field, seed, setup=setup, baselines=pf)
            kidnaps["localization"].append(trial.recovery_s)
            kidnaps["odometry"].append(trial.odometry_recovery_s)
            kidnaps[PARTICLE_FILTER].append(trial.baseline_recovery_s[PARTICLE_FILTER])
            advance(1)
    pooled = pool(runs)
    result: dict[str, object] = {
        name: pooled[name].figures(median_recovery_s(kidnaps[name])) for name in ESTIMATORS
    }
    if args.plot is not None:
        args.plot.mkdir(parents=True, exist_ok=True)
        for (label, _), one in zip(plans, runs, strict=True):
            name = label.replace(" ", "-")
            title = f"{label}: truth, estimate, particle filter, odometry alone"
            plot_route(one, field, args.plot / f"localization-{name}.png", title=title)
    _print_table(result, plans, args, kidnaps)
    for (label, _), one in zip(plans, runs, strict=True):
        per = pool([one])
        _emit(f"  {label}: RMS xy " + ", ".join(
            f"{name.replace('_', ' ')} {100 * float(np.sqrt(np.mean(per[name].xy_m ** 2))):.2f} cm"
            for name in ESTIMATORS
        ))  # fmt: skip
    if args.json:
        result["setup"] = {
            "robots": args.robots, "duration_s": args.duration, "kidnaps": args.kidnaps,
            "seed": args.seed, "speed_m_s": route_config.speed_m_s,
            "turn_rad_s": config.pioneer.max_omega_rad_s,
            "field_error_m": route_config.field_error_m,
            "odometry_scale_error": route_config.odometry_scale_error,
            "heading_drift_rad_per_m": route_config.heading_drift_rad_per_m,
            "others": route_config.others,
        }  # fmt: skip
        _emit(json.dumps(result))
    return 0


def _fields(config: RouteConfig) -> dict[str, object]:
    return {name: getattr(config, name) for name in RouteConfig.__dataclass_fields__}


def _print_table(
    result: Mapping[str, object],
    plans: Sequence[tuple[str, Motion]],
    args: argparse.Namespace,
    kidnaps: Mapping[str, Sequence[float | None]],
) -> None:
    _emit(
        f"{len(plans)} routes of {args.duration:.0f} s ({', '.join(label for label, _ in plans)}), "
        f"{args.kidnaps} kidnap trials"
    )
    _emit(f"{'':16s} {'RMS xy':>8s} {'RMS th':>7s} {'max xy':>8s} {'lost':>6s} "
          f"{'ms/scan':>8s} {'p99':>6s} {'kidnap':>7s}")  # fmt: skip
    for name in ESTIMATORS:
        f = result[name]
        assert isinstance(f, dict)
        ms = "" if f["scan_ms_mean"] is None else f"{f['scan_ms_mean']:.2f}"
        p99 = "" if f["scan_ms_p99"] is None else f"{f['scan_ms_p99']:.2f}"
        kid = "never" if f["kidnap_recovery_s"] is None else f"{f['kidnap_recovery_s']:.1f} s"
        _emit(
            f"{name:16s} {100 * f['rms_xy_m']:6.2f}cm {f['rms_theta_deg']:6.2f}° "
            f"{100 * f['max_xy_m']:6.1f}cm {100 * f['lost_share']:5.1f}% {ms:>8s} {p99:>6s} "
            f"{kid:>7s}"
        )
    recovered = sum(t is not None for t in kidnaps["localization"])
    if kidnaps["localization"]:
        _emit(f"kidnaps recovered by the localizer: {recovered} of {len(kidnaps['localization'])}")
