"""A planner scenario: one situation for the path planners, read from its JSON value, planned
with one planner of planners.registry or all of them ("both"), and driven with the motion
model. Used by `csfd plan`, its figures (csfd.plotting.planner) and `csfd bench planner`.

A scenario is one JSON object (all lengths in metres, angles in radians, field frame with
the origin at the centre spot):

    {"name": "fig6b",
     "field": {"length_m": 8.1},                  # optional: overrides of the [field] config
     "robot": {"x_m": -3.2, "y_m": -0.8, "theta_rad": 0.0},
     "target": {"x_m": 3.2, "y_m": -0.8},
     "obstacles": [{"x_m": 0.0, "y_m": 0.44, "radius_m": 0.25,
                    "teammate": "bravo", "theta_rad": 0.0}],   # radius_m..theta_rad optional
     "ball": {"x_m": 1.0, "y_m": 0.0, "owner": "bravo", "avoid": false},  # optional
     "previous_path": [[-3.1, -0.8], [0.0, 1.3], [3.2, -0.8]],            # optional
     "algorithm": "potential_field" | "visibility" | "both",  # a registry name, or "both"
     "planner": {"potential": {"k_rep": 2.0}, "motion": {...}}}           # optional overrides

The ball's owner names a teammate among the obstacles; the virtual lane goes in front of it.
Bad input raises UsageError naming where in the scenario it is.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

from csfd.config import build_section
from csfd.errors import ConfigError, UsageError
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from planners.base import Plan
from planners.errors import PlannerError
from planners.motion import DriveProfile, drive_time
from planners.params import PlannerConfig
from planners.registry import PLANNER_NAMES, make_planner
from planners.snapshot import Obstacle, PlanningSnapshot

# "both": every planner of the registry, for the comparison (figure 6b).
ALGORITHMS = (*PLANNER_NAMES, "both")


@dataclasses.dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    snapshot: PlanningSnapshot
    target: Point
    algorithm: str
    config: PlannerConfig


@dataclasses.dataclass(frozen=True, slots=True)
class Outcome:
    """What one planner made of a scenario."""

    algorithm: str
    time_ms: float  # of a warm call (tables built, compiled code loaded)
    plan: Plan | None = None
    drive: DriveProfile | None = None
    error: PlannerError | None = None
    cold_time_ms: float | None = None  # the first call in this process


def _num(d: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise UsageError(f"{where}.{key}: expected a finite number, got {v!r}")
    return float(v)


def _obj(d: Any, where: str) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise UsageError(f"{where}: expected a JSON object, got {type(d).__name__}")
    return d


_KNOWN = {
    "name",
    "field",
    "robot",
    "target",
    "obstacles",
    "ball",
    "previous_path",
    "algorithm",
    "planner",
}


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def parse_scenario(raw: Any, defaults: dict[str, Any], where: str) -> Scenario:
    """A scenario from its JSON value; `defaults` holds the config's [field] and [planner]."""
    d = _obj(raw, where)
    unknown = sorted(set(d) - _KNOWN)
    if unknown:
        raise UsageError(f"{where}: unknown keys {unknown} (known: {sorted(_KNOWN)})")
    try:
        field = build_section(
            FieldGeometry,
            _merge(defaults["field"], _obj(d.get("field", {}), f"{where}.field")),
            f"{where}.field",
        )
        config = build_section(
            PlannerConfig,
            _merge(defaults["planner"], _obj(d.get("planner", {}), f"{where}.planner")),
            f"{where}.planner",
        )
    except ConfigError as e:
        raise UsageError(str(e)) from None
    robot = _obj(d.get("robot"), f"{where}.robot")
    target = _obj(d.get("target"), f"{where}.target")
    obstacles = _obstacles(d.get("obstacles", []), field, where)
    ball, avoid, owner = _ball(d.get("ball"), obstacles, where)
    previous = []
    for i, q in enumerate(d.get("previous_path", [])):
        if not (isinstance(q, list) and len(q) == 2):
            raise UsageError(f"{where}.previous_path[{i}]: expected [x_m, y_m]")
        previous.append(Point(*(_num({"v": v}, "v", f"{where}.previous_path[{i}]") for v in q)))
    algorithm = d.get("algorithm", config.algorithm)
    if algorithm not in ALGORITHMS:
        raise UsageError(f"{where}.algorithm: expected one of {ALGORITHMS}, got {algorithm!r}")
    snapshot = PlanningSnapshot(
        field=field,
        robot=Pose2D(
            _num(robot, "x_m", f"{where}.robot"),
            _num(robot, "y_m", f"{where}.robot"),
            _num(robot, "theta_rad", f"{where}.robot", 0.0),
        ),
        obstacles=tuple(obstacles),
        ball=ball,
        avoid_ball=avoid,
        ball_owner=owner,
        previous_path=tuple(previous),
    )
    return Scenario(
        name=str(d.get("name", where)),
        snapshot=snapshot,
        target=Point(
            _num(target, "x_m", f"{where}.target"), _num(target, "y_m", f"{where}.target")
        ),
        algorithm=algorithm,
        config=config,
    )


def _obstacles(raw: Any, field: FieldGeometry, where: str) -> list[Obstacle]:
    if not isinstance(raw, list):
        raise UsageError(f"{where}.obstacles: expected a list")
    obstacles = []
    for i, o in enumerate(raw):
        w = f"{where}.obstacles[{i}]"
        o = _obj(o, w)
        mate = o.get("teammate")
        if mate is not None and not isinstance(mate, str):
            raise UsageError(f"{w}.teammate: expected a robot name")
        theta = _num(o, "theta_rad", w) if "theta_rad" in o else None
        radius = _num(o, "radius_m", w, field.robot_radius_m)
        if radius < 0.0:
            raise UsageError(f"{w}.radius_m: expected >= 0, got {radius}")
        obstacles.append(Obstacle(_num(o, "x_m", w), _num(o, "y_m", w), radius, mate, theta))
    return obstacles


def _ball(
    raw: Any, obstacles: list[Obstacle], where: str
) -> tuple[Point | None, bool, Pose2D | None]:
    """The ball, whether to avoid it, and the pose of the teammate who owns it."""
    if raw is None:
        return None, False, None
    b = _obj(raw, f"{where}.ball")
    ball = Point(_num(b, "x_m", f"{where}.ball"), _num(b, "y_m", f"{where}.ball"))
    avoid = bool(b.get("avoid", False))
    name = b.get("owner")
    owner = None
    if name is not None:
        mates = [o for o in obstacles if o.teammate == name]
        if not mates:
            raise UsageError(f"{where}.ball.owner: no obstacle is teammate {name!r}")
        if mates[0].theta_rad is None:
            raise UsageError(f"{where}.ball.owner: teammate {name!r} needs theta_rad")
        owner = Pose2D(mates[0].x_m, mates[0].y_m, mates[0].theta_rad)
    return ball, avoid, owner


def run_scenario(sc: Scenario) -> list[Outcome]:
    """Plan with the scenario's planner(s) and drive the path(s) with the motion model."""
    out = []
    names = PLANNER_NAMES if sc.algorithm == "both" else (sc.algorithm,)
    snap = sc.snapshot
    for name in names:
        planner = make_planner(snap.field, sc.config, name)
        # The first plan of a process loads compiled code and builds tables; the figure of
        # interest is the warm time, as in every later 100 ms cycle.
        t0 = time.perf_counter()
        try:
            planner.plan(snap, sc.target)
        except PlannerError:
            pass
        cold = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        try:
            p = planner.plan(snap, sc.target)
        except PlannerError as e:
            out.append(Outcome(name, (time.perf_counter() - t0) * 1e3, error=e, cold_time_ms=cold))
            continue
        ms = (time.perf_counter() - t0) * 1e3
        drive = drive_time(
            p.waypoints, snap.obstacles, snap.field, snap.robot.theta_rad, sc.config.motion
        )
        out.append(Outcome(name, ms, plan=p, drive=drive, cold_time_ms=cold))
    return out


def _xy(points: tuple[Point, ...]) -> list[list[float]]:
    return [[round(p.x_m, 4), round(p.y_m, 4)] for p in points]


def outcome_json(o: Outcome) -> dict[str, Any]:
    d: dict[str, Any] = {"algorithm": o.algorithm, "plan_time_ms": round(o.time_ms, 4)}
    if o.cold_time_ms is not None:
        d["first_plan_time_ms"] = round(o.cold_time_ms, 3)
    if o.error is not None:
        d["error"] = {"type": type(o.error).__name__, "message": str(o.error)}
        return d
    if o.plan is not None:
        p = o.plan
        d.update(
            reached_target=p.reached_target,
            requested_target=_xy((p.requested_target,))[0],
            target=_xy((p.target,))[0],
            target_adjusted=p.target_adjusted,
            start_in_collision=p.start_in_collision,
            waypoints=_xy(p.waypoints),
            length_m=round(p.length_m, 4),
            min_clearance_m=round(p.min_clearance_m, 4),
            **p.search.counters(),
        )
    if o.drive is not None:
        d["drive_time_s"] = round(o.drive.time_s, 3)
        d["drive_min_clearance_m"] = round(o.drive.min_clearance_m, 4)
        d["drive_mean_speed_m_s"] = round(o.drive.mean_speed_m_s, 3)
    return d
