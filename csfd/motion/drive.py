"""One cycle of motion: the request, the world model and the scan's age in, a velocity
command out. Its one piece of memory, the previous path (the planner's hysteresis), is a
value passed in and returned; the planner (planners.registry) is made once, at start."""

from __future__ import annotations

import math
from dataclasses import dataclass

from csfd.model.control import Manoeuvre, MotionCommand, MotionRequest
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, wrap_angle
from csfd.model.world import WorldModel
from csfd.motion import blind
from planners.base import Planner
from planners.errors import PlannerError
from planners.follow import follow_path
from planners.params import MotionModelParams
from planners.snapshot import snapshot_from_world

# Holding at the target: turn to face the ball at this gain (rad/s per rad), within the
# tolerance.
FACE_GAIN_PER_S = 2.0
FACE_TOLERANCE_RAD = 0.15


@dataclass(frozen=True, slots=True)
class Motion:
    """What motion carries from one cycle to the next."""

    previous_path: tuple[Point, ...] = ()


def face(request: MotionRequest, world: WorldModel) -> MotionCommand:
    """Turn on the spot towards the target's heading."""
    err = wrap_angle(request.target.theta_rad - world.pose.pose.theta_rad)
    omega = 0.0 if abs(err) < FACE_TOLERANCE_RAD else FACE_GAIN_PER_S * err
    return MotionCommand(0.0, omega, 0, "at target")


def step(
    request: MotionRequest,
    world: WorldModel,
    scan_age_s: float,
    state: Motion,
    planner: Planner,
    field: FieldGeometry,
    params: MotionModelParams,
) -> tuple[MotionCommand, Motion]:
    """The command of this cycle. Forward motion is limited by the laser scan's age
    (csfd.motion.blind): with no fresh scan the robot may only turn on the spot."""
    if request.manoeuvre is Manoeuvre.FACE:
        return face(request, world), state
    snapshot = snapshot_from_world(world, field, previous_path=state.previous_path)
    try:
        path = planner.plan(snapshot, request.target.point).waypoints
    except PlannerError as e:
        note = f"no plan: {type(e).__name__}: {e}"
        return MotionCommand(0.0, 0.0, 0, note, plan_failed=True), Motion(())
    follow = follow_path(world.pose.pose, path, snapshot.obstacles, field, params)
    factor = blind.speed_factor(scan_age_s)
    v, omega = blind.limit(follow.v_m_s, follow.omega_rad_s, factor)
    note = "driving"
    if factor < 1.0:
        age = "no scan" if not math.isfinite(scan_age_s) else f"scan {scan_age_s:.2f} s old"
        note = f"laser blind ({age}): speed limited to {factor:.0%}"
    return MotionCommand(v, omega, len(path), note), Motion(path)
