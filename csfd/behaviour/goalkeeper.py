"""The goalkeeper as one pure step (soccer reference 4.4): keep a line in front of our goal,
stand where the ball's path crosses it, clear a ball that lies still in the penalty area,
and never leave the area.

Per cycle:
1. The keeper line is `line_m` in front of our goal line; its lateral target stays
   `post_margin_m` inside the posts.
2. By default the keeper stands where the line from the ball to a point `aim_behind_m`
   behind the goal centre crosses the keeper line (between the ball and the goal's middle).
3. A ball rolling faster than `intercept_speed_m_s` towards the goal mouth (widened by
   `mouth_margin_m`): the crossing of its velocity ray with the keeper line.
4. No ball: the goal centre.
5. Clear: a ball inside the penalty area, slower than `clear_ball_speed_m_s`, which the
   keeper is `clear_lead_m` nearer than every opponent: get behind it, take it and kick it
   towards the nearer side line (only facing the field).
6. The keeper faces along the goal line, always towards +y (`KEEPER_HEADING_RAD`), and
   drives forward or backward: a differential drive moves sideways by driving, and the
   keeper's field camera (etc/robots/goalie.toml, panned 90 degrees to its right) then looks
   at the field. Facing either way (whichever was nearer) left the ball to the front camera,
   which looks along the line: in a fast match it saw the ball in 1 % of the cycles.
7. A reversal of its lateral motion waits `reversal_s` after the last (against jitter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from csfd.behaviour import skills
from csfd.behaviour.params import KeeperParams
from csfd.behaviour.skills import SkillContext
from csfd.model.control import KickRequest
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.skill import MotionKind, SkillCommand, SkillName, SkillOutput, SkillStatus
from csfd.model.world import WorldModel

# On the line the keeper faces +y, so its field camera (panned -90 degrees) sees the field.
KEEPER_HEADING_RAD = math.pi / 2.0


@dataclass(frozen=True, slots=True)
class KeeperState:
    """The lateral direction the keeper last moved in and when it last reversed it."""

    direction: float = 0.0
    reversed_s: float = -math.inf


def line_x_m(ctx: SkillContext, params: KeeperParams) -> float:
    return -ctx.field.half_length_m + params.line_m


def in_penalty_area(p: Point, ctx: SkillContext, margin_m: float = 0.0) -> bool:
    """Whether `p` lies in our penalty area, `margin_m` inside its edges (not the goal line)."""
    f = ctx.field
    depth = -f.half_length_m + f.penalty_area_depth_m - margin_m
    return p.x_m <= depth and abs(p.y_m) <= f.penalty_area_width_m / 2.0 - margin_m


def target_y_m(world: WorldModel, ctx: SkillContext, params: KeeperParams) -> tuple[float, bool]:
    """Where on the keeper line to stand, and whether that is an interception."""
    f = ctx.field
    limit = f.goal_width_m / 2.0 - params.post_margin_m
    line_x = line_x_m(ctx, params)
    if world.ball is None:
        return 0.0, False
    b = world.ball
    ball = b.position
    speed = math.hypot(b.vx_m_s, b.vy_m_s)
    if b.vx_m_s < 0.0 and speed > params.intercept_speed_m_s and ball.x_m > line_x:
        # Where the ball's ray crosses the goal line, and the keeper line on the way.
        at_goal = ball.y_m + (-f.half_length_m - ball.x_m) * b.vy_m_s / b.vx_m_s
        if abs(at_goal) <= f.goal_width_m / 2.0 + params.mouth_margin_m:
            at_line = ball.y_m + (line_x - ball.x_m) * b.vy_m_s / b.vx_m_s
            return min(max(at_line, -limit), limit), True
    aim = Point(-f.half_length_m - params.aim_behind_m, 0.0)
    if ball.x_m <= line_x + 1e-6:
        return min(max(ball.y_m, -limit), limit), False
    t = (line_x - aim.x_m) / (ball.x_m - aim.x_m)
    return min(max(aim.y_m + t * (ball.y_m - aim.y_m), -limit), limit), False


def _may_clear(world: WorldModel, ctx: SkillContext, params: KeeperParams) -> bool:
    if world.ball is None:
        return False
    ball = world.ball
    if not in_penalty_area(ball.position, ctx):
        return False
    if math.hypot(ball.vx_m_s, ball.vy_m_s) >= params.clear_ball_speed_m_s:
        return False
    mine = world.pose.pose.point.distance_to(ball.position)
    theirs = min(
        (o.position.distance_to(ball.position) for o in world.opponents if o.teammate is None),
        default=math.inf,
    )
    return mine + params.clear_lead_m <= theirs


def clear_target(ball: Point, ctx: SkillContext) -> Point:
    """Towards the nearer side line, forward into the field."""
    side = 1.0 if ball.y_m >= 0.0 else -1.0
    return Point(ball.x_m + 1.5, side * ctx.field.half_width_m)


def _clear(world: WorldModel, ctx: SkillContext, params: KeeperParams) -> SkillOutput:
    if world.ball is None:  # _may_clear said there is one
        raise ValueError("clearing needs a ball")
    pose, ball = world.pose.pose, world.ball.position
    aim = clear_target(ball, ctx)
    approach = skills.reachable_aim(ball, aim, ctx)  # a ball at the end wall: along it
    if skills.has_ball(world, ctx):
        if math.cos(pose.theta_rad) >= params.clear_facing_cos:
            # Anywhere within acos(clear_facing_cos) of the field's direction (+x) will do.
            ahead = Point(pose.x_m + 1.0, pose.y_m)
            kick = KickRequest(ahead, math.acos(params.clear_facing_cos))
            cmd = SkillCommand(MotionKind.FACE, pose, 0.0, kick=kick)
            return SkillOutput(SkillName.CLEAR_BALL, cmd, SkillStatus.SUCCEEDED, "kick")
        turned = skills.turn_ball(world, ctx, aim)
        return SkillOutput(SkillName.CLEAR_BALL, turned.command, SkillStatus.RUNNING, "turn")
    near = pose.point.distance_to(ball) < ctx.params.behind_m + ctx.params.behind_done_m
    behind = skills.behind_angle_rad(pose, ball, approach) < 2.0 * ctx.params.behind_done_rad
    if near and behind:
        got = skills.get_ball(world, ctx)
        if got.status is not SkillStatus.FAILED:
            return SkillOutput(SkillName.CLEAR_BALL, got.command, SkillStatus.RUNNING, "take")
    cmd = skills.go_to_ball(world, ctx, approach).command
    if cmd.kind is MotionKind.PLAN:
        cmd = _in_area(cmd, ctx)
    return SkillOutput(SkillName.CLEAR_BALL, cmd, SkillStatus.RUNNING, "approach")


def _in_area(cmd: SkillCommand, ctx: SkillContext) -> SkillCommand:
    """The command with its target moved into the penalty area (the robot's centre)."""
    f, t = ctx.field, cmd.target
    x = min(t.x_m, -f.half_length_m + f.penalty_area_depth_m)
    half = f.penalty_area_width_m / 2.0
    y = min(max(t.y_m, -half), half)
    return SkillCommand(
        cmd.kind, Pose2D(x, y, t.theta_rad), cmd.speed_limit_m_s, avoid_ball=cmd.avoid_ball
    )


def step(
    world: WorldModel,
    ctx: SkillContext,
    params: KeeperParams,
    state: KeeperState,
    now_s: float,
) -> tuple[SkillOutput, KeeperState]:
    """One cycle of the goalkeeper."""
    pose = world.pose.pose
    if _may_clear(world, ctx, params) and in_penalty_area(pose.point, ctx):
        return _clear(world, ctx, params), state
    y, intercept = target_y_m(world, ctx, params)
    line_x = line_x_m(ctx, params)
    heading = KEEPER_HEADING_RAD
    if abs(pose.x_m - line_x) > params.off_line_m or not in_penalty_area(pose.point, ctx):
        target = Pose2D(line_x, y, heading)
        cmd = SkillCommand(MotionKind.PLAN, target, ctx.params.v_max_m_s)
        return SkillOutput(SkillName.KEEP_GOAL, cmd, SkillStatus.RUNNING, "back to the line"), state
    error = wrap_angle(heading - pose.theta_rad)
    forward = (y - pose.y_m) * math.sin(heading)
    direction = 0.0 if abs(forward) < params.deadband_m else math.copysign(1.0, forward)
    reversing = direction != 0.0 and state.direction != 0.0 and direction != state.direction
    if reversing and not intercept and now_s - state.reversed_s < params.reversal_s:
        forward, direction = 0.0, state.direction
    elif reversing:
        state = KeeperState(direction, now_s)
    elif direction != 0.0:
        state = KeeperState(direction, state.reversed_s)
    v_max = ctx.params.v_max_m_s
    v = min(max(params.gain_per_s * forward, -v_max), v_max) * max(math.cos(error), 0.0)
    omega = params.gain_per_s * error
    cmd = SkillCommand(MotionKind.DIRECT, Pose2D(line_x, y, heading), v_max, v, omega)
    note = "intercept" if intercept else "on the line"
    status = SkillStatus.SUCCEEDED if abs(y - pose.y_m) < params.deadband_m else SkillStatus.RUNNING
    return SkillOutput(SkillName.KEEP_GOAL, cmd, status, note), state
