"""What the view knows of the team, as the scene's records: pure steps from teamnet's data
(a teammate's observation and utilities, its last status snapshot) and the world's truth
lines.

What comes from where (docs/view.md):

| shown | from |
|---|---|
| pose, uncertainty | the robot's `obs` (its covariance if sent, else a 1-sigma circle) |
| its own ball, the opponents it sees | the robot's `obs` (obstacles not tagged as a teammate) |
| the fused ball | the inverse-variance mean of the robots' own balls (the view's own fusion) |
| role | `util` (the role held), else the status' `control.role` |
| skill | `util` when it carries one, else the status' `control.skill.name`, else "-" |
| target, path | the status' `control.target` and `control.path` (1 Hz; a path if sent) |
| ground truth | the world host's truth socket (csfd.sim.truth) |
| the match's state | the referee's key `csf/<team>/referee` (teamnet.referee) |
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from csfd.model.geometry import Point, Pose2D
from csfd.model.reports import UtilityReport
from csfd.model.world import Observation, PoseEstimate
from csfd.view.errors import ViewError
from csfd.view.scene import RobotRecord, TeamFrame, TruthBody, TruthRecord


def position_covariance(pose: PoseEstimate) -> tuple[float, float, float]:
    """(xx, xy, yy) in m^2 of the estimate's covariance (the estimator's, or a circle of the
    1-sigma radius where only that is known)."""
    c = pose.covariance_3x3
    return (c[0], c[1], c[4])


def covariance_of(pose: Mapping[str, Any]) -> tuple[float, float, float]:
    """The same of a logged pose record (`covariance` row-major 3 x 3, or `sigma_xy_m`)."""
    c = pose.get("covariance")
    if isinstance(c, list) and len(c) == 9:
        return (float(c[0]), float(c[1]), float(c[4]))
    s2 = float(pose.get("sigma_xy_m", 0.0)) ** 2
    return (s2, 0.0, s2)


def _pose(value: Any) -> Pose2D | None:
    if not isinstance(value, Mapping):
        return None
    try:
        return Pose2D(float(value["x_m"]), float(value["y_m"]), float(value.get("theta_rad", 0.0)))
    except (KeyError, TypeError, ValueError):
        return None


def _point(value: Any) -> Point | None:
    if isinstance(value, Mapping):
        pose = _pose(value)
        return None if pose is None else pose.point
    if isinstance(value, list | tuple) and len(value) >= 2:
        try:
            return Point(float(value[0]), float(value[1]))
        except (TypeError, ValueError):
            return None
    return None


def _text(value: Any) -> str | None:
    return value if isinstance(value, str) and value else None


def _skill(value: Any) -> str | None:
    """The skill's name in the status' `control.skill` ({"name": ..., "mode": ...}, or a
    plain name)."""
    if isinstance(value, Mapping):
        return _text(value.get("name"))
    return _text(value)


def robot_record(
    name: str,
    observation: Observation,
    util: UtilityReport | None,
    status: Mapping[str, Any] | None,
) -> RobotRecord:
    """One robot as the view shows it (see the module doc for what comes from where)."""
    control = status.get("control") if status is not None else None
    control = control if isinstance(control, Mapping) else {}
    role = util.role_held if util is not None and util.role_held else _text(control.get("role"))
    skill = _text(getattr(util, "skill", None)) or _skill(control.get("skill"))
    raw_path = control.get("path")
    path = (
        tuple(p for p in map(_point, raw_path) if p is not None)
        if isinstance(raw_path, list)
        else ()
    )
    ball = observation.ball
    return RobotRecord(
        name,
        observation.pose.pose,
        position_covariance(observation.pose),
        role=role,
        skill=skill,
        ball=None if ball is None else ball.position,
        target=_pose(control.get("target")),
        path=path,
        opponents=tuple(o.position for o in observation.obstacles if o.teammate is None),
    )


def fused_ball(balls: Iterable[tuple[Point, float]]) -> tuple[Point, float] | None:
    """The inverse-variance weighted mean of the robots' ball estimates (position, 1-sigma)
    and its 1-sigma, or None when nobody sees the ball."""
    wx = wy = wsum = 0.0
    for position, sigma_m in balls:
        w = 1.0 / max(sigma_m, 1e-3) ** 2  # a zero sigma would take all the weight
        wx, wy, wsum = wx + w * position.x_m, wy + w * position.y_m, wsum + w
    if wsum == 0.0:
        return None
    return Point(wx / wsum, wy / wsum), 1.0 / math.sqrt(wsum)


def frame_of(
    records: Iterable[RobotRecord],
    balls: Iterable[tuple[Point, float]],
    truth: TruthRecord | None,
    match: str | None = None,
) -> TeamFrame:
    """A frame of these robots (by name), with the fusion of `balls`."""
    fused = fused_ball(balls)
    return TeamFrame(
        tuple(sorted(records, key=lambda r: r.name)),
        None if fused is None else fused[0],
        None if fused is None else fused[1],
        truth,
        match,
    )


def team_frame(
    robots: Mapping[str, tuple[Observation, UtilityReport | None, Mapping[str, Any] | None]],
    truth: TruthRecord | None = None,
    match: str | None = None,
) -> TeamFrame:
    """The frame of the robots with a fresh observation (name -> its observation, its
    utilities, its last status)."""
    records = [robot_record(n, *v) for n, v in robots.items()]
    balls = [(o.ball.position, o.ball.sigma_m) for o, _, _ in robots.values() if o.ball is not None]
    return frame_of(records, balls, truth, match)


def truth_record(line: Mapping[str, Any]) -> TruthRecord:
    """A truth line of csfd.sim.truth (`{"t_s", "robots": [[name, team, x, y, th, r], ...],
    "ball": [x, y]}`); ViewError if it is not one."""
    try:
        robots = tuple(
            TruthBody(str(n), str(team), Pose2D(float(x), float(y), float(th)), float(r))
            for n, team, x, y, th, r in line["robots"]
        )
        ball = line.get("ball")
        return TruthRecord(
            float(line["t_s"]),
            robots,
            None if ball is None else Point(float(ball[0]), float(ball[1])),
        )
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise ViewError(f"not a ground-truth line ({type(e).__name__}: {e})") from None
