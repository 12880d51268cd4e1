"""The soccer skills, each a pure step: the world model (and what the skill aims at) in, one
SkillOutput out (the motion command with the kicker pulse, and whether the skill runs,
succeeded or failed). No memory: what must last across cycles (which skill runs, since when)
is the action selection's state.

The field frame has the opponent goal at +x. Every skill that moves drives through the
planner (PLAN) or, for the last centimetres with the ball, by direct velocities that the
motion stage still limits by the clearance ahead (DIRECT); none drives blind.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from csfd.behaviour.params import SkillParams
from csfd.model.control import KickRequest
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.skill import MotionKind, SkillCommand, SkillName, SkillOutput, SkillStatus
from csfd.model.world import WorldModel

# Keep targets this far inside the walls (beyond the robot's radius).
WALL_MARGIN_M = 0.05
# free_place: passes over the players (a place pushed off one may land on another).
PLACE_PASSES = 3
# reachable_aim: the approach direction is turned in these steps, up to a half turn.
APPROACH_STEP_RAD = math.radians(5.0)
APPROACH_STEPS = 36
# ... so that the pre-grasp point keeps this gap to the walls: a ball against a wall is
# taken pressing it into the wall at about 30 degrees (along the wall, the flippers met the
# goal's side wall beside our goal) ...
APPROACH_WALL_GAP_M = 0.25
# ... and never along a line into our own goal's mouth widened by this.
OWN_MOUTH_MARGIN_M = 0.3


@dataclass(frozen=True, slots=True)
class SkillContext:
    """What every skill is handed besides the world model."""

    field: FieldGeometry
    params: SkillParams
    # The ball sensor's reading (the daemon's haveBall); None: judged from the world
    # model's ball (the simulator's ground truth).
    have_ball: bool | None = None


# -- geometry the skills and the perceptions share ---------------------------------------------


def opponent_goal(field: FieldGeometry) -> Point:
    return Point(field.half_length_m, 0.0)


def clamp_inside(p: Point, field: FieldGeometry, margin_m: float) -> Point:
    mx, my = field.half_length_m - margin_m, field.half_width_m - margin_m
    return Point(min(max(p.x_m, -mx), mx), min(max(p.y_m, -my), my))


def ball_local(world: WorldModel) -> Point | None:
    """The ball in the robot's frame (None when the world model has no ball)."""
    if world.ball is None:
        return None
    return world.pose.pose.to_local(world.ball.position)


def has_ball(world: WorldModel, ctx: SkillContext) -> bool:
    """The ball between the flippers. On the robot this is the ball sensor
    (`ctx.have_ball`, csfd.modeling.have_ball: the camera does not see that close); without
    one, the world model's ball: its surface within `have_ball_gap_m` of the front and within
    the contact zone's bearing."""
    if ctx.have_ball is not None:
        return ctx.have_ball
    local = ball_local(world)
    if local is None:
        return False
    f, p = ctx.field, ctx.params
    reach = f.robot_radius_m + f.ball_radius_m + p.have_ball_gap_m
    distance = math.hypot(local.x_m, local.y_m)
    return distance <= reach and abs(math.atan2(local.y_m, local.x_m)) <= (
        p.have_ball_half_angle_rad
    )


def pre_grasp_point(ball: Point, aim: Point, ctx: SkillContext) -> Point:
    """The point `behind_m` behind the ball on the line aim -> ball, inside the field."""
    ux, uy = _unit(aim.x_m - ball.x_m, aim.y_m - ball.y_m)
    p = Point(ball.x_m - ux * ctx.params.behind_m, ball.y_m - uy * ctx.params.behind_m)
    return clamp_inside(p, ctx.field, ctx.field.robot_radius_m + WALL_MARGIN_M)


def reachable_aim(ball: Point, aim: Point, ctx: SkillContext) -> Point:
    """The aim to approach the ball for: `aim` itself when the point behind the ball on the
    line aim -> ball lies inside the field; for a ball at a wall (where that point lies
    beyond it) the direction nearest to the one towards `aim` whose pre-grasp point is
    inside, so the robot takes the ball obliquely along the wall, never towards our own goal
    mouth; of two turns the one heading more towards the opponent goal (+x). A ball in a
    corner, with no such direction, keeps `aim` (the pre-grasp point then clamped)."""
    inset = ctx.field.robot_radius_m + APPROACH_WALL_GAP_M
    mx, my = ctx.field.half_length_m - inset, ctx.field.half_width_m - inset
    behind = ctx.params.behind_m
    heading = ball.bearing_to(aim) if ball.distance_to(aim) > 1e-9 else 0.0
    for step in range(APPROACH_STEPS + 1):
        turns = sorted(
            {step * APPROACH_STEP_RAD, -step * APPROACH_STEP_RAD},
            key=lambda t: -math.cos(heading + t),
        )
        for turn in turns:
            a = heading + turn
            x, y = ball.x_m - behind * math.cos(a), ball.y_m - behind * math.sin(a)
            if abs(x) <= mx and abs(y) <= my and (step == 0 or not _towards_own_goal(ball, a, ctx)):
                if step == 0:
                    return aim
                return Point(ball.x_m + math.cos(a), ball.y_m + math.sin(a))
    return aim


def _towards_own_goal(ball: Point, heading_rad: float, ctx: SkillContext) -> bool:
    """Whether a ball pushed along `heading_rad` heads for our goal's mouth (widened by
    OWN_MOUTH_MARGIN_M)."""
    f = ctx.field
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    if c >= -1e-9:
        return False
    along = (-f.half_length_m - ball.x_m) / c
    return abs(ball.y_m + along * s) < f.goal_width_m / 2.0 + OWN_MOUTH_MARGIN_M


def behind_angle_rad(pose: Pose2D, ball: Point, aim: Point) -> float:
    """The angle between robot -> ball and ball -> aim (0: the robot is right behind it)."""
    return abs(wrap_angle(pose.point.bearing_to(ball) - ball.bearing_to(aim)))


def free_ahead_m(world: WorldModel, ctx: SkillContext) -> float:
    """Free distance from the robot's front (the held ball's far side) along its heading to
    the first wall or player, inf when the ray leaves through the opponent goal mouth."""
    f = ctx.field
    pose = world.pose.pose
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    start = f.robot_radius_m + 2.0 * f.ball_radius_m
    hits: list[float] = []
    hl, hw = f.half_length_m, f.half_width_m
    if c > 1e-9:
        t = (hl - pose.x_m) / c
        if abs(pose.y_m + t * s) > f.goal_width_m / 2.0:
            hits.append(t)
    if c < -1e-9:
        hits.append((-hl - pose.x_m) / c)
    if s > 1e-9:
        hits.append((hw - pose.y_m) / s)
    if s < -1e-9:
        hits.append((-hw - pose.y_m) / s)
    for centre, r in _players(world, f):
        local = pose.to_local(centre)
        radius = r + f.ball_radius_m
        if local.x_m > 0.0 and abs(local.y_m) < radius:
            hits.append(local.x_m - math.sqrt(radius * radius - local.y_m**2))
    return max(min(hits, default=math.inf) - start, 0.0)


def _players(world: WorldModel, field: FieldGeometry) -> Iterable[tuple[Point, float]]:
    """Every other player as (centre, radius): opponents from the laser, teammates' reports."""
    for o in world.opponents:
        if o.teammate != world.me:
            yield o.position, o.radius_m
    for t in world.teammates:
        if t.name != world.me:
            yield t.pose.pose.point, field.robot_radius_m


def goal_gap(world: WorldModel, ctx: SkillContext, source: Point) -> tuple[Point, float]:
    """The centre of the widest part of the opponent goal mouth that no player covers as seen
    from `source`, and its width in metres on the goal line (0 when it is all covered)."""
    f = ctx.field
    x_goal = f.half_length_m
    low, high = -f.goal_width_m / 2.0 + f.ball_radius_m, f.goal_width_m / 2.0 - f.ball_radius_m
    blocked: list[tuple[float, float]] = []
    depth = x_goal - source.x_m
    if depth <= 1e-6:
        return Point(x_goal, 0.0), 0.0
    for centre, radius in _players(world, ctx.field):
        along = centre.x_m - source.x_m
        if along <= 0.0 or centre.x_m > x_goal + radius:
            continue
        # The shadow on the goal line of the disc grown by the ball's radius.
        d = source.distance_to(centre)
        r = radius + f.ball_radius_m
        if d <= r:
            return Point(x_goal, 0.0), 0.0
        mid = source.bearing_to(centre)
        half = math.asin(r / d)
        ys = [source.y_m + depth * math.tan(a) for a in (mid - half, mid + half)]
        blocked.append((min(ys), max(ys)))
    best_y, best_w = 0.0, 0.0
    cursor = low
    for lo, hi in sorted(blocked) + [(high, high)]:
        if lo > cursor:
            end = min(lo, high)
            if end - cursor > best_w:
                best_w, best_y = end - cursor, (cursor + end) / 2.0
        cursor = max(cursor, hi)
        if cursor >= high:
            break
    return Point(x_goal, best_y), best_w


def free_place(world: WorldModel, ctx: SkillContext, place: Pose2D) -> Pose2D:
    """`place` moved out of the other players' way: at least `place_gap_m` between this
    robot's body and each other player's (away from the player, along the line from it to
    the place), inside the walls. A few passes settle places between several players."""
    f = ctx.field
    p = place.point
    for _ in range(PLACE_PASSES):
        moved = False
        for centre, radius in _players(world, f):
            need = radius + f.robot_radius_m + ctx.params.place_gap_m
            d = centre.distance_to(p)
            if d >= need:
                continue
            # A place right on the player: step back towards this robot.
            ux, uy = _unit(p.x_m - centre.x_m, p.y_m - centre.y_m)
            if d < 1e-6:
                pose = world.pose.pose
                ux, uy = _unit(pose.x_m - centre.x_m, pose.y_m - centre.y_m)
            p = clamp_inside(
                Point(centre.x_m + ux * need, centre.y_m + uy * need),
                f,
                f.robot_radius_m + WALL_MARGIN_M,
            )
            moved = True
        if not moved:
            break
    return place if p == place.point else Pose2D(p.x_m, p.y_m, place.theta_rad)


def corridor_free(world: WorldModel, ctx: SkillContext, start: Point, end: Point) -> bool:
    """No player within `corridor_half_width_m` (plus its radius) of the segment."""
    dx, dy = end.x_m - start.x_m, end.y_m - start.y_m
    n2 = max(dx * dx + dy * dy, 1e-12)
    for centre, radius in _players(world, ctx.field):
        t = ((centre.x_m - start.x_m) * dx + (centre.y_m - start.y_m) * dy) / n2
        t = min(max(t, 0.0), 1.0)
        near = Point(start.x_m + t * dx, start.y_m + t * dy)
        if t > 0.0 and near.distance_to(centre) < radius + ctx.params.corridor_half_width_m:
            return False
    return True


def _unit(dx: float, dy: float) -> tuple[float, float]:
    n = math.hypot(dx, dy)
    return (dx / n, dy / n) if n > 1e-9 else (1.0, 0.0)


def _clip(x: float, limit: float) -> float:
    return min(max(x, -limit), limit)


def _out(
    skill: SkillName, cmd: SkillCommand, status: SkillStatus = SkillStatus.RUNNING, note: str = ""
) -> SkillOutput:
    return SkillOutput(skill, cmd, status, note)


def _stay(world: WorldModel) -> SkillCommand:
    return SkillCommand(MotionKind.FACE, world.pose.pose, 0.0)


def _turn_with_ball(world: WorldModel, ctx: SkillContext, bearing_rad: float) -> SkillCommand:
    """Turn on the spot to `bearing_rad` with the ball held, creeping forward to keep it."""
    p = ctx.params
    err = wrap_angle(bearing_rad - world.pose.pose.theta_rad)
    omega = _clip(p.turn_gain_per_s * err, p.with_ball_turn_rad_s)
    return SkillCommand(
        MotionKind.DIRECT,
        world.pose.pose,
        p.with_ball_speed_m_s,
        v_m_s=p.turn_creep_m_s,
        omega_rad_s=omega,
        omega_limit_rad_s=p.with_ball_turn_rad_s,
    )


def _lost(skill: SkillName, world: WorldModel) -> SkillOutput:
    return _out(skill, _stay(world), SkillStatus.FAILED, "ball lost")


# -- the skills ----------------------------------------------------------------------------------


def go_to_pos(world: WorldModel, ctx: SkillContext, target: Pose2D) -> SkillOutput:
    """Drive to `target` through the planner; there, turn to its heading. Succeeds there."""
    pose = world.pose.pose
    if pose.point.distance_to(target.point) > ctx.params.at_target_m:
        cmd = SkillCommand(MotionKind.PLAN, target, ctx.params.v_max_m_s)
        return _out(SkillName.GO_TO_POS, cmd)
    face = SkillCommand(MotionKind.FACE, Pose2D(pose.x_m, pose.y_m, target.theta_rad), 0.0)
    done = abs(wrap_angle(target.theta_rad - pose.theta_rad)) < ctx.params.observe_tolerance_rad
    status = SkillStatus.SUCCEEDED if done else SkillStatus.RUNNING
    return _out(SkillName.GO_TO_POS, face, status)


def go_to_ball(world: WorldModel, ctx: SkillContext, aim: Point) -> SkillOutput:
    """Reach the pre-grasp point behind the ball on the line aim -> ball, the ball an
    obstacle on the way (so the robot goes round it, not through it), and face the ball
    there. Succeeds within `behind_done_m` and `behind_done_rad`; fails without a ball."""
    if world.ball is None:
        return _lost(SkillName.GO_TO_BALL, world)
    p, pose, ball = ctx.params, world.pose.pose, world.ball.position
    point = pre_grasp_point(ball, aim, ctx)
    bearing = pose.point.bearing_to(ball)
    there = pose.point.distance_to(point) <= p.behind_done_m
    facing = abs(wrap_angle(bearing - pose.theta_rad)) < p.behind_done_rad
    if there and facing:
        face = SkillCommand(MotionKind.FACE, Pose2D(pose.x_m, pose.y_m, bearing), 0.0)
        return _out(SkillName.GO_TO_BALL, face, SkillStatus.SUCCEEDED)
    # Planned all the way (the follower brakes into the point), then turned to the ball.
    target = Pose2D(point.x_m, point.y_m, point.bearing_to(ball))
    cmd = SkillCommand(MotionKind.PLAN, target, p.v_max_m_s, avoid_ball=True)
    return _out(SkillName.GO_TO_BALL, cmd)


def get_ball(world: WorldModel, ctx: SkillContext) -> SkillOutput:
    """The final approach: turn to the ball, then drive slowly straight at it until it is
    between the flippers (then they close on it). Succeeds with the ball held; fails when
    the ball has got away (farther than the pre-grasp distance plus `get_ball_lost_m`)."""
    local = ball_local(world)
    if local is None:
        return _lost(SkillName.GET_BALL, world)
    p = ctx.params
    if has_ball(world, ctx):
        return _out(SkillName.GET_BALL, _stay(world), SkillStatus.SUCCEEDED)
    if math.hypot(local.x_m, local.y_m) > p.behind_m + p.get_ball_lost_m:
        return _out(SkillName.GET_BALL, _stay(world), SkillStatus.FAILED, "ball got away")
    err = math.atan2(local.y_m, local.x_m)
    # Drive only when facing it: at the ball, a turn while driving sweeps it away.
    v = p.get_ball_speed_m_s * max(math.cos(err), 0.0) ** 4 if abs(err) < 0.35 else 0.0
    cmd = SkillCommand(
        MotionKind.DIRECT,
        world.pose.pose,
        p.get_ball_speed_m_s,
        v_m_s=v,
        omega_rad_s=_clip(p.turn_gain_per_s * err, p.with_ball_turn_rad_s),
    )
    return _out(SkillName.GET_BALL, cmd)


def dribble(world: WorldModel, ctx: SkillContext, aim: Point) -> SkillOutput:
    """Drive with the ball to `aim` through the planner, no faster and turning no faster
    than the flippers hold it (turns sharper than the follower's limit are taken on the spot).
    Succeeds at `aim` (as near the goal as it is); fails when the ball is no longer held."""
    if not has_ball(world, ctx):
        return _lost(SkillName.DRIBBLE, world)
    p, pose, goal = ctx.params, world.pose.pose, opponent_goal(ctx.field)
    if goal.distance_to(pose.point) <= goal.distance_to(aim) + p.at_target_m:
        return _out(SkillName.DRIBBLE, _stay(world), SkillStatus.SUCCEEDED)
    target = Pose2D(aim.x_m, aim.y_m, pose.point.bearing_to(aim))
    cmd = SkillCommand(
        MotionKind.PLAN,
        target,
        p.with_ball_speed_m_s,
        omega_limit_rad_s=p.with_ball_turn_rad_s,
    )
    return _out(SkillName.DRIBBLE, cmd)


def dribble_aim(world: WorldModel, ctx: SkillContext) -> Point:
    """Where Dribble heads: `dribble_goal_distance_m` in front of the goal, level with the
    robot but inside the goal's width."""
    f, pose = ctx.field, world.pose.pose
    y = _clip(pose.y_m, f.goal_width_m / 2.0)
    return Point(f.half_length_m - ctx.params.dribble_goal_distance_m, y)


def turn_ball(world: WorldModel, ctx: SkillContext, aim: Point) -> SkillOutput:
    """Turn with the ball until it faces `aim`. Succeeds aimed within the pass tolerance."""
    if not has_ball(world, ctx):
        return _lost(SkillName.TURN_BALL, world)
    pose = world.pose.pose
    bearing = pose.point.bearing_to(aim)
    if abs(wrap_angle(bearing - pose.theta_rad)) < ctx.params.pass_aim_tolerance_rad:
        return _out(SkillName.TURN_BALL, _stay(world), SkillStatus.SUCCEEDED)
    return _out(SkillName.TURN_BALL, _turn_with_ball(world, ctx, bearing))


def turn_away_ball(world: WorldModel, ctx: SkillContext, aim: Point) -> SkillOutput:
    """With the ball at a wall or a player: back off slowly while turning, the ball taken
    along, towards the free side nearest the direction of `aim`. Succeeds once the way ahead
    is free for `blocked_ahead_m`; fails when the ball is lost."""
    if not has_ball(world, ctx):
        return _lost(SkillName.TURN_AWAY_BALL, world)
    p, pose = ctx.params, world.pose.pose
    if free_ahead_m(world, ctx) > p.blocked_ahead_m:
        return _out(SkillName.TURN_AWAY_BALL, _stay(world), SkillStatus.SUCCEEDED)
    # Turn the shorter way towards the aim; towards the field's centre if the aim is behind.
    err = wrap_angle(pose.point.bearing_to(aim) - pose.theta_rad)
    if abs(err) > 0.75 * math.pi:
        err = wrap_angle(pose.point.bearing_to(Point(0.0, 0.0)) - pose.theta_rad)
    omega = math.copysign(p.with_ball_turn_rad_s, err if err != 0.0 else 1.0)
    cmd = SkillCommand(
        MotionKind.DIRECT,
        pose,
        p.with_ball_speed_m_s,
        v_m_s=-p.back_off_m_s,
        omega_rad_s=omega,
    )
    return _out(SkillName.TURN_AWAY_BALL, cmd)


def shot_aim(world: WorldModel, ctx: SkillContext) -> tuple[Point, float, float]:
    """ShootGoal's aim: the free gap's centre, its width, and the heading tolerance for it
    ((gap/2 - aim_margin_m) / distance)."""
    pose = world.pose.pose
    source = world.ball.position if world.ball is not None else pose.point
    aim, gap = goal_gap(world, ctx, source)
    distance = max(pose.point.distance_to(aim), 0.1)
    tolerance = max(gap / 2.0 - ctx.params.aim_margin_m, 0.0) / distance
    return aim, gap, tolerance


def shoot_goal(world: WorldModel, ctx: SkillContext) -> SkillOutput:
    """Aim at the widest open part of the goal (other players' shadows left out) and kick
    when the heading is within its tolerance and the goal within range. Succeeds with the
    kick; fails without the ball or without a gap of `min_gap_m`."""
    if not has_ball(world, ctx):
        return _lost(SkillName.SHOOT_GOAL, world)
    p, pose = ctx.params, world.pose.pose
    aim, gap, tolerance = shot_aim(world, ctx)
    if gap < p.min_gap_m:
        return _out(SkillName.SHOOT_GOAL, _stay(world), SkillStatus.FAILED, "goal covered")
    bearing = pose.point.bearing_to(aim)
    err = abs(wrap_angle(bearing - pose.theta_rad))
    if err < tolerance and pose.point.distance_to(aim) <= p.shoot_range_m:
        cmd = SkillCommand(MotionKind.FACE, pose, 0.0, kick=KickRequest(aim, tolerance))
        return _out(SkillName.SHOOT_GOAL, cmd, SkillStatus.SUCCEEDED, "kick")
    return _out(SkillName.SHOOT_GOAL, _turn_with_ball(world, ctx, bearing))


def shoot_to_pos(world: WorldModel, ctx: SkillContext, target: Point) -> SkillOutput:
    """Pass or clear: turn with the ball towards `target` and kick once aimed within
    `pass_aim_tolerance_rad` and the corridor to it is free. Succeeds with the kick."""
    if not has_ball(world, ctx):
        return _lost(SkillName.SHOOT_TO_POS, world)
    pose = world.pose.pose
    bearing = pose.point.bearing_to(target)
    aimed = abs(wrap_angle(bearing - pose.theta_rad)) < ctx.params.pass_aim_tolerance_rad
    if aimed and corridor_free(world, ctx, pose.point, target):
        kick = KickRequest(target, ctx.params.pass_aim_tolerance_rad)
        cmd = SkillCommand(MotionKind.FACE, pose, 0.0, kick=kick)
        return _out(SkillName.SHOOT_TO_POS, cmd, SkillStatus.SUCCEEDED, "kick")
    return _out(SkillName.SHOOT_TO_POS, _turn_with_ball(world, ctx, bearing))


def search_ball(world: WorldModel, ctx: SkillContext) -> SkillOutput:
    """Turn on the spot so that the camera sweeps the field. Succeeds once a ball is known."""
    if world.ball is not None:
        return _out(SkillName.SEARCH_BALL, _stay(world), SkillStatus.SUCCEEDED)
    pose = world.pose.pose
    cmd = SkillCommand(MotionKind.DIRECT, pose, 0.0, omega_rad_s=ctx.params.search_turn_rad_s)
    return _out(SkillName.SEARCH_BALL, cmd)


def observe_ball(world: WorldModel, ctx: SkillContext) -> SkillOutput:
    """Turn on the spot to keep the ball's bearing within `observe_tolerance_rad`."""
    if world.ball is None:
        return _lost(SkillName.OBSERVE_BALL, world)
    pose = world.pose.pose
    bearing = pose.point.bearing_to(world.ball.position)
    face = SkillCommand(MotionKind.FACE, Pose2D(pose.x_m, pose.y_m, bearing), 0.0)
    done = abs(wrap_angle(bearing - pose.theta_rad)) < ctx.params.observe_tolerance_rad
    status = SkillStatus.SUCCEEDED if done else SkillStatus.RUNNING
    return _out(SkillName.OBSERVE_BALL, face, status)
