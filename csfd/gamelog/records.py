"""A robot's cycle record and the world's state as channel messages (runs on the writer
thread, never on the control loop: this is where the encoding's CPU goes).

    expand = RobotMessages("alpha", laser_mount, scan_every=5, clock_offset_s=offset)
    for topic, log_time_ns, data in expand(record): ...

Times: `t_s` in every JSON record is the writer's clock (monotonic seconds, the same on
every process of one machine); the MCAP log time is that plus `clock_offset_s` (the epoch
offset the recorder measured at its start), in ns, so that Foxglove shows wall-clock times
and the files of one match merge by time.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import foxglove.messages as fg
import numpy as np

from csfd.gamelog.channels import FIELD_FRAME, FIELD_TOPIC, WORLD_PREFIX, robot_topic
from csfd.gamelog.writer import Message
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import BallEstimate, ObstacleEstimate, PoseEstimate, WorldModel
from csfd.robot import CycleRecord
from csfd.view import foxglove_scene


def encode(value: Mapping[str, Any]) -> bytes:
    """One JSON record (compact; NaN and infinities become null, JSON has none)."""
    try:
        return json.dumps(value, separators=(",", ":"), allow_nan=False).encode()
    except ValueError:
        return json.dumps(_finite(value), separators=(",", ":")).encode()


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def ns(t_s: float, offset_s: float) -> int:
    return max(0, round((t_s + offset_s) * 1e9))


def _r(x: float, digits: int = 4) -> float:
    return round(x, digits)


def point(p: Point) -> dict[str, float]:
    return {"x_m": _r(p.x_m), "y_m": _r(p.y_m)}


def pose(p: Pose2D) -> dict[str, float]:
    return {"x_m": _r(p.x_m), "y_m": _r(p.y_m), "theta_rad": _r(p.theta_rad)}


def pose_estimate(e: PoseEstimate) -> dict[str, Any]:
    return pose(e.pose) | {
        "sigma_xy_m": _r(e.sigma_xy_m, 5),
        "sigma_theta_rad": _r(e.sigma_theta_rad, 5),
        "covariance": [_r(c, 7) for c in e.covariance_3x3],
        "stamp_s": _r(e.stamp_s),
    }


def ball_estimate(b: BallEstimate) -> dict[str, Any]:
    return point(b.position) | {
        "vx_m_s": _r(b.vx_m_s),
        "vy_m_s": _r(b.vy_m_s),
        "sigma_m": _r(b.sigma_m, 5),
        "covariance": [_r(c, 7) for c in b.covariance_2x2],
        "stamp_s": _r(b.stamp_s),
    }


def obstacle(o: ObstacleEstimate) -> dict[str, Any]:
    return point(o.position) | {
        "radius_m": _r(o.radius_m),
        "sigma_m": _r(o.sigma_m),
        "teammate": o.teammate,
    }


def world_model(m: WorldModel) -> dict[str, Any]:
    return {
        "pose": pose_estimate(m.pose),
        "ball": None if m.ball is None else ball_estimate(m.ball),
        "teammates": [
            pose(t.pose.pose)
            | {
                "name": t.name,
                "sigma_xy_m": _r(t.pose.sigma_xy_m),
                "role": t.role,
                "has_ball": t.has_ball,
                "stamp_s": _r(t.stamp_s),
            }
            for t in m.teammates
        ],  # fmt: skip
        "opponents": [obstacle(o) for o in m.opponents],
    }


def _fg_pose(p: Pose2D) -> fg.Pose:
    return foxglove_scene.pose(p.x_m, p.y_m, 0.0, p.theta_rad)


def field_scene(field: FieldGeometry) -> Any:
    """A preamble for every file: the field as one foxglove.SceneUpdate (the live view's
    own field entities, csfd.view.scene)."""
    from csfd.view.scene import Scene, field_entities

    entities = field_entities(field)

    def preamble(t_ns: int) -> Sequence[Message]:
        return [(FIELD_TOPIC, t_ns, foxglove_scene.to_scene_update(Scene(entities), t_ns).encode())]

    return preamble


@dataclass(frozen=True, slots=True)
class HealthSample:
    """The daemon's status snapshot of one moment (loop figures, tasks, devices)."""

    t_s: float
    snapshot: Mapping[str, Any]
    recorder: Mapping[str, int]


class RobotMessages:
    """A robot's records as its channels' messages (see the module doc). Keeps the one
    piece of state the encoding needs: which laser scans were logged."""

    def __init__(
        self, robot: str, laser_mount: Pose2D, *, scan_every: int, clock_offset_s: float
    ) -> None:
        self.robot = robot
        self.mount = laser_mount
        self.scan_every = scan_every
        self.offset_s = clock_offset_s
        self._topics = {
            c: robot_topic(robot, c)
            for c in ("world_model", "percepts", "plan", "role", "command", "loop", "health",
                      "pose", "scan")
        }  # fmt: skip
        self._last_scan_stamp: float | None = None
        self._scans = 0

    def __call__(self, item: CycleRecord | HealthSample) -> Iterator[Message]:
        if isinstance(item, HealthSample):
            yield self._health(item)
            return
        yield from self.cycle(item)

    def _health(self, h: HealthSample) -> Message:
        snap = h.snapshot
        body = {
            "t_s": _r(h.t_s),
            "state": str(snap.get("state", "")),
            "loop": dict(snap.get("loop", {})),
            "tasks": dict(snap.get("tasks", {})),
            "devices": {k: v for k, v in snap.get("devices", {}).items() if k != "gamelog"},
            # The control cycle's own part (localization state, referee, skill, counters).
            "control": dict(snap.get("control", {})),
            "recorder": dict(h.recorder),
        }
        return self._topics["health"], ns(h.t_s, self.offset_s), encode(body)

    def cycle(self, rec: CycleRecord) -> Iterator[Message]:
        t_ns = ns(rec.t_s, self.offset_s)
        head = {"t_s": _r(rec.t_s), "cycle": rec.cycle}
        topics = self._topics
        yield topics["loop"], t_ns, encode(head | {"lateness_s": _r(rec.lateness_s, 6)})
        yield topics["percepts"], t_ns, encode(head | self._percepts(rec))
        c = rec.command
        yield topics["command"], t_ns, encode(
            head | {"v_m_s": _r(c.v_m_s), "omega_rad_s": _r(c.omega_rad_s),
                    "waypoints": c.waypoints, "note": c.note, "plan_failed": c.plan_failed}
        )  # fmt: skip
        if rec.model is None:
            return
        yield topics["world_model"], t_ns, encode(head | world_model(rec.model))
        goal, request, decision = rec.goal, rec.request, rec.decision
        at_target = goal.at_target if goal is not None else False
        target = None if goal is None else pose(goal.target)
        yield topics["plan"], t_ns, encode(
            head | {
                "manoeuvre": None if request is None else request.manoeuvre.value,
                "target": target, "at_target": at_target,
                "waypoints": [point(p) for p in rec.path],
            }
        )  # fmt: skip
        role = None if goal is None or goal.role is None else goal.role.value
        body: dict[str, Any] = {
            "role": role, "wanted": None, "at_target": at_target, "target": target,
            "utilities": {}, "positions": {}, "assignment": {},
            "skill": rec.skill,
        }  # fmt: skip
        if decision is not None:
            body |= {
                "wanted": decision.wanted.value,
                "utilities": {r.value: _r(u) for r, u in decision.utilities.items()},
                "positions": {r.value: point(p) for r, p in decision.positions.items()},
                "assignment": {n: r.value for n, r in decision.assignment.items()},
            }
        yield topics["role"], t_ns, encode(head | body)
        me = rec.model.pose.pose
        yield (
            topics["pose"],
            t_ns,
            fg.PoseInFrame(
                timestamp=foxglove_scene.timestamp(t_ns), frame_id=FIELD_FRAME, pose=_fg_pose(me)
            ).encode(),
        )
        scan = rec.scan
        if scan is not None and scan.stamp_s != self._last_scan_stamp:
            self._last_scan_stamp = scan.stamp_s
            self._scans += 1
            if (self._scans - 1) % self.scan_every == 0 and len(scan.angle_rad) > 1:
                laser = me.compose(self.mount)
                ranges = np.round(np.asarray(scan.range_m, dtype=float), 3)
                yield topics["scan"], t_ns, fg.LaserScan(
                    timestamp=foxglove_scene.timestamp(ns(scan.stamp_s, self.offset_s)),
                    frame_id=FIELD_FRAME,
                    pose=_fg_pose(laser), start_angle=float(scan.angle_rad[0]),
                    end_angle=float(scan.angle_rad[-1]), ranges=ranges.tolist(),
                ).encode()  # fmt: skip

    @staticmethod
    def _percepts(rec: CycleRecord) -> dict[str, Any]:
        odo, scan = rec.odometry, rec.scan
        return {
            "odometry": None if odo is None else pose(odo.pose) | {"stamp_s": _r(odo.stamp_s)},
            "ball_sightings": [
                point(s.position) | {"distance_m": _r(s.distance_m), "stamp_s": _r(s.stamp_s)}
                for s in rec.sightings
            ],
            "scan": None
            if scan is None
            else {
                "stamp_s": _r(scan.stamp_s),
                "beams": len(scan.range_m),
                "returns": int(np.count_nonzero(np.isfinite(scan.range_m))),
            },
        }


def world_topic(channel: str) -> str:
    return f"{WORLD_PREFIX}/{channel}"


def truth_record(
    t_s: float, world_s: float, played_s: float, phase: str, ball: Point,
    robots: Sequence[tuple[str, str, Pose2D]],
) -> dict[str, Any]:  # fmt: skip
    """The world's ground truth of one control period (robots: name, team, pose)."""
    return {
        "t_s": _r(t_s), "world_s": _r(world_s), "played_s": _r(played_s, 2), "phase": phase,
        "ball": point(ball),
        "robots": [{"name": n, "team": team} | pose(p) for n, team, p in robots],
    }  # fmt: skip
