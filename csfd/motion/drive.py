"""One cycle of motion: the request, the world model, the scan's age and whether the ball is
held in, a command out (velocities, the kicker pulse, the flippers). Its one piece of memory,
the previous path (the planner's hysteresis), is a value passed in and returned; the planner
(planners.registry) is made once, at start.

- DRIVE: plan a path (the ball an obstacle with `avoid_ball`) and follow it with the
  clearance-speed follower; arrived, turn to the target's heading;
- FACE: turn on the spot to the target's heading;
- DIRECT: the request's velocities, the forward speed limited by the clearance ahead (the
  follower's ramp) as DRIVE's is by its path's.
Every manoeuvre then keeps the request's speed and turn limits, and goes through the blind
guard (csfd.motion.blind): no manoeuvre drives blind. The kicker fires only as
csfd.motion.kicker allows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from csfd.model.control import Manoeuvre, MotionCommand, MotionRequest
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.world import WorldModel
from csfd.motion import blind, kicker
from planners.base import Planner
from planners.errors import PlannerError
from planners.follow import follow_path
from planners.params import MotionModelParams
from planners.snapshot import snapshot_from_world

# Holding at the target: turn to face the ball at this gain (rad/s per rad), within the
# tolerance.
FACE_GAIN_PER_S = 2.0
FACE_TOLERANCE_RAD = 0.15
# A robot beyond the field's rectangle (in a goal's mouth: the planner covers the field only)
# plans from the nearest point this far inside it, and drives there first.
FIELD_EDGE_INSET_M = 0.01


@dataclass(frozen=True, slots=True)
class Motion:
    """What motion carries from one cycle to the next."""

    previous_path: tuple[Point, ...] = ()


def face(request: MotionRequest, world: WorldModel) -> MotionCommand:
    """Turn on the spot towards the target's heading."""
    err = wrap_angle(request.target.theta_rad - world.pose.pose.theta_rad)
    omega = 0.0 if abs(err) < FACE_TOLERANCE_RAD else FACE_GAIN_PER_S * err
    return MotionCommand(0.0, omega, 0, "at target")


def within_limits(
    v_m_s: float, omega_rad_s: float, speed_limit_m_s: float, omega_limit_rad_s: float
) -> tuple[float, float]:
    """The velocities within the limits, both scaled so that a curve keeps its radius; a turn
    on the spot keeps its own rate within the turn limit."""
    if v_m_s == 0.0:
        return 0.0, min(max(omega_rad_s, -omega_limit_rad_s), omega_limit_rad_s)
    scale = 1.0
    if abs(v_m_s) > speed_limit_m_s:
        scale = speed_limit_m_s / abs(v_m_s)
    if abs(omega_rad_s) * scale > omega_limit_rad_s:
        scale = omega_limit_rad_s / abs(omega_rad_s)
    return v_m_s * scale, omega_rad_s * scale


def clearance_ahead_m(world: WorldModel, field: FieldGeometry, *, backwards: bool = False) -> float:
    """Distance from the robot's outline to the nearest player in its way (a robot-wide
    corridor ahead, or behind with `backwards`); inf when none."""
    pose = world.pose.pose
    if backwards:
        pose = Pose2D(pose.x_m, pose.y_m, pose.theta_rad + math.pi)
    nearest = math.inf
    others = [(o.position, o.radius_m) for o in world.opponents if o.teammate != world.me]
    others += [(t.pose.pose.point, field.robot_radius_m) for t in world.teammates]
    for centre, radius in others:
        local = pose.to_local(centre)
        if local.x_m > 0.0 and abs(local.y_m) < radius + field.robot_radius_m:
            nearest = min(nearest, local.x_m - radius - field.robot_radius_m)
    return max(nearest, 0.0)


def wall_behind_m(world: WorldModel, field: FieldGeometry) -> float:
    """Distance from the robot's outline straight back to the field's walls (the laser does
    not see behind; the walls are known)."""
    pose = world.pose.pose
    c, s = -math.cos(pose.theta_rad), -math.sin(pose.theta_rad)
    hits = [math.inf]
    for d, x, half in ((c, pose.x_m, field.half_length_m), (s, pose.y_m, field.half_width_m)):
        if abs(d) > 1e-9:
            hits.append((math.copysign(half, d) - x) / d)
    return max(min(hits) - field.robot_radius_m, 0.0)


def clearance_speed_m_s(clearance_m: float, params: MotionModelParams) -> float:
    """The follower's speed for a clearance: v_min below clearance_slow_m, v_max from
    clearance_fast_m on, linear between."""
    span = params.clearance_fast_m - params.clearance_slow_m
    frac = min(max((clearance_m - params.clearance_slow_m) / span, 0.0), 1.0)
    return params.v_min_m_s + (params.v_max_m_s - params.v_min_m_s) * frac


def _direct(
    request: MotionRequest, world: WorldModel, field: FieldGeometry, params: MotionModelParams
) -> MotionCommand:
    v = request.v_m_s
    if v > 0.0:
        v = min(v, clearance_speed_m_s(clearance_ahead_m(world, field), params))
    elif v < 0.0:  # backing off (Unstick): the players behind and the walls
        behind = min(clearance_ahead_m(world, field, backwards=True), wall_behind_m(world, field))
        v = max(v, -clearance_speed_m_s(behind, params))
    return MotionCommand(v, request.omega_rad_s, 0, "direct")


def _drive(
    request: MotionRequest,
    world: WorldModel,
    state: Motion,
    planner: Planner,
    field: FieldGeometry,
    params: MotionModelParams,
) -> tuple[MotionCommand, Motion]:
    snapshot = snapshot_from_world(
        world, field, avoid_ball=request.avoid_ball, previous_path=state.previous_path
    )
    start = world.pose.pose
    inside = _inside_field(start.point, field)
    if inside != start.point:
        snapshot = replace(snapshot, robot=Pose2D(inside.x_m, inside.y_m, start.theta_rad))
    try:
        path = planner.plan(snapshot, request.target.point).waypoints
    except PlannerError as e:
        note = f"no plan: {type(e).__name__}: {e}"
        return MotionCommand(0.0, 0.0, 0, note, plan_failed=True), Motion(())
    follow = follow_path(world.pose.pose, path, snapshot.obstacles, field, params)
    if follow.arrived:
        return replace(face(request, world), waypoints=len(path)), Motion(path)
    return MotionCommand(follow.v_m_s, follow.omega_rad_s, len(path), "driving"), Motion(path)


def _inside_field(p: Point, field: FieldGeometry) -> Point:
    """`p`, or the nearest point `FIELD_EDGE_INSET_M` inside the field if it is beyond."""
    hl, hw = field.half_length_m, field.half_width_m
    if abs(p.x_m) <= hl and abs(p.y_m) <= hw:
        return p
    mx, my = hl - FIELD_EDGE_INSET_M, hw - FIELD_EDGE_INSET_M
    return Point(min(max(p.x_m, -mx), mx), min(max(p.y_m, -my), my))


def step(
    request: MotionRequest,
    world: WorldModel,
    scan_age_s: float,
    state: Motion,
    planner: Planner,
    field: FieldGeometry,
    params: MotionModelParams,
    *,
    have_ball: bool = False,
) -> tuple[MotionCommand, Motion]:
    """The command of this cycle. Forward motion is limited by the laser scan's age
    (csfd.motion.blind): with no fresh scan the robot may only turn on the spot. `have_ball`
    (the ball sensor) lets a requested kick fire."""
    if request.manoeuvre is Manoeuvre.FACE:
        command, motion = face(request, world), state
    elif request.manoeuvre is Manoeuvre.DIRECT:
        command, motion = _direct(request, world, field, params), state
    else:
        command, motion = _drive(request, world, state, planner, field, params)
    v, omega = within_limits(
        command.v_m_s, command.omega_rad_s, request.speed_limit_m_s, request.omega_limit_rad_s
    )
    factor = blind.speed_factor(scan_age_s)
    v, omega = blind.limit(v, omega, factor)
    note = command.note
    if factor < 1.0 and request.manoeuvre is not Manoeuvre.FACE and not command.plan_failed:
        age = "no scan" if not math.isfinite(scan_age_s) else f"scan {scan_age_s:.2f} s old"
        note = f"laser blind ({age}): speed limited to {factor:.0%}"
    kick = kicker.fires(request.kick, world.pose.pose, have_ball)
    closed = request.flippers_closed and not kick  # open for the kick: the ball goes free
    command = replace(
        command, v_m_s=v, omega_rad_s=omega, note=note, kick=kick, flippers_closed=closed
    )
    return command, motion
