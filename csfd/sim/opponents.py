"""Opponents played inside the world from ground truth (and the placeholder for our team).

`decide(policy, team, snapshot, ...)` is a pure function from a ground-truth snapshot to one
velocity command (and kick request) per robot of `team`; it works for either side (the team's
attack direction comes from `Team`). `OpponentTeam` adds what makes a preset an opponent: it
decides every `decision_period_s`, on the world as it was a random reaction delay ago, with
Gaussian heading noise, all drawn from its seed.

Policies (the first robot of a team is its goalkeeper):
- swarm: every field player attacks the ball (gets behind it and pushes or kicks it toward the
  goal it attacks); the goalkeeper follows the ball's y on its goal line.
- zonal: the field player nearest the ball attacks; the one nearest the defence point stands
  between the ball and its own goal; the third holds a zone in its own half shifted with the
  ball; the goalkeeper as in swarm.
- none: no commands (the driver adds no robots for it).
Both keep out of the centre circle while the referee closes it to their team.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.sim.match_config import KickerConfig, OpponentPreset, Team
from csfd.sim.physics import in_kick_zone
from csfd.sim.world import Body, WorldSnapshot

# Steering: turn rate per radian of heading error, and the distance over which a robot slows
# down to its target.
_TURN_GAIN_PER_S = 3.0
_ARRIVE_M = 0.4
_TURN_IN_PLACE_RAD = math.radians(60.0)
# An attacker this close behind the ball and within this angle of the ball-goal line pushes.
_ALIGNED_DISTANCE_M = 0.25
_ALIGNED_ANGLE_RAD = math.radians(25.0)
_BEHIND_M = 0.25  # approach point: this far behind the ball's outline
_AROUND_M = 0.6  # going round a ball that is between the robot and its target
_PUSH_THROUGH_M = 0.5  # pushing aims this far beyond the ball
_KICK_RANGE_M = 4.0  # kick at the goal only from this close
_KEEPER_LINE_M = 0.35  # the goalkeeper's line in front of its goal line ...
_KEEPER_POST_MARGIN_M = 0.25  # ... and its lateral target inside the posts
_KEEPER_OFF_LINE_M = 0.2  # farther from the line: drive back to it first
_KEEPER_CLEAR_COS = 0.5  # the keeper kicks only facing within 60 degrees of the field
_DEFENCE_DISTANCE_M = 1.5  # the defender at most this far out from its goal
_ZONE_X_M = 1.0  # the midfielder's zone centre, in its own half
_ZONE_SHIFT = 0.5  # ... shifted by this share of the ball's offset from it
_CIRCLE_MARGIN_M = 0.05


@dataclass(frozen=True, slots=True)
class Command:
    v_m_s: float
    omega_rad_s: float
    kick: bool = False


STOP = Command(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class PolicyLimits:
    """What the decisions need to know besides the snapshot."""

    geometry: FieldGeometry
    kicker: KickerConfig
    v_max_m_s: float
    omega_max_rad_s: float
    decel_m_s2: float  # the robots' braking
    lookahead_s: float  # longest time from a world state to the end of the command based on it


def drive_to(
    pose: Pose2D, target: Point, v_max: float, omega_max: float, aim_noise_rad: float = 0.0
) -> Command:
    """Turn toward `target` and drive there, slowing down over the last `_ARRIVE_M`; turn on
    the spot while it is more than `_TURN_IN_PLACE_RAD` off the heading."""
    distance = pose.point.distance_to(target)
    if distance < 1e-3:
        return STOP
    error = wrap_angle(pose.point.bearing_to(target) + aim_noise_rad - pose.theta_rad)
    omega = max(-omega_max, min(omega_max, _TURN_GAIN_PER_S * error))
    if abs(error) > _TURN_IN_PLACE_RAD:
        return Command(0.0, omega)  # turn first: pushing on while turning jams at walls
    v = v_max * math.cos(error) ** 2 * min(1.0, distance / _ARRIVE_M)
    return Command(v, omega)


def _unit(dx: float, dy: float) -> tuple[float, float]:
    n = math.hypot(dx, dy)
    return (dx / n, dy / n) if n > 1e-9 else (1.0, 0.0)


def _outside_circle(p: Point, radius_m: float) -> Point:
    d = math.hypot(p.x_m, p.y_m)
    if d >= radius_m:
        return p
    ux, uy = _unit(p.x_m, p.y_m) if d > 1e-9 else (-1.0, 0.0)
    return Point(ux * radius_m, uy * radius_m)


def _aims_into_goal(pose: Pose2D, goal_x: float, half_mouth_m: float) -> bool:
    c = math.cos(pose.theta_rad)
    if c * goal_x <= 0.0 or abs(goal_x - pose.x_m) < 1e-9:
        return False
    along = (goal_x - pose.x_m) / c
    return abs(pose.y_m + along * math.sin(pose.theta_rad)) < half_mouth_m


def attack(body: Body, team: Team, snap: WorldSnapshot, lim: PolicyLimits, noise: float) -> Command:
    """Get behind the ball as seen from the goal `team` attacks, then push it there; kick when
    the ball is in the kicker's zone and the heading points into the goal mouth."""
    g, pose, ball = lim.geometry, body.pose, snap.ball
    goal_x = team.attack_sign * g.half_length_m
    reach = body.radius_m + snap.ball_radius_m
    if abs(ball.y_m) > g.half_width_m - reach - _BEHIND_M:
        dx, dy = team.attack_sign, 0.0  # at a side wall nobody gets behind it: push along it
    else:
        dx, dy = _unit(goal_x - ball.x_m, -ball.y_m)  # ball to goal
    behind = Point(ball.x_m - dx * (reach + _BEHIND_M), ball.y_m - dy * (reach + _BEHIND_M))
    rx, ry = ball.x_m - pose.x_m, ball.y_m - pose.y_m  # robot to ball
    along = rx * dx + ry * dy  # > 0: the robot is behind the ball
    lateral = rx * dy - ry * dx
    angle_off = abs(math.atan2(lateral, along))
    if along > 0.0 and along < reach + _ALIGNED_DISTANCE_M and angle_off < _ALIGNED_ANGLE_RAD:
        through = Point(ball.x_m + dx * _PUSH_THROUGH_M, ball.y_m + dy * _PUSH_THROUGH_M)
        cmd = drive_to(pose, through, lim.v_max_m_s, lim.omega_max_rad_s, noise)
        kick = (
            in_kick_zone(
                pose,
                body.radius_m,
                ball,
                snap.ball_radius_m,
                lim.kicker.zone_gap_m,
                lim.kicker.zone_half_angle_rad,
            )
            and abs(goal_x - ball.x_m) <= _KICK_RANGE_M
            and _aims_into_goal(pose, goal_x, g.goal_width_m / 2.0 - snap.ball_radius_m)
        )
        return Command(cmd.v_m_s, cmd.omega_rad_s, kick)
    target = behind
    if along < reach:  # beside or in front of the ball: go round it on the robot's side
        left = dx * (pose.y_m - ball.y_m) - dy * (pose.x_m - ball.x_m) > 0.0
        side = 1.0 if left else -1.0
        target = Point(
            ball.x_m - dx * _AROUND_M - side * dy * _AROUND_M,
            ball.y_m - dy * _AROUND_M + side * dx * _AROUND_M,
        )
    return drive_to(
        pose, _inside(target, g, body.radius_m), lim.v_max_m_s, lim.omega_max_rad_s, noise
    )


def _inside(p: Point, g: FieldGeometry, radius_m: float) -> Point:
    mx, my = g.half_length_m - radius_m, g.half_width_m - radius_m
    return Point(max(-mx, min(mx, p.x_m)), max(-my, min(my, p.y_m)))


def keep_goal(body: Body, team: Team, snap: WorldSnapshot, lim: PolicyLimits) -> Command:
    """Follow the ball's y on the keeper line, facing along it (driving is moving sideways)."""
    g, pose = lim.geometry, body.pose
    line_x = -team.attack_sign * (g.half_length_m - _KEEPER_LINE_M)
    limit = g.goal_width_m / 2.0 - _KEEPER_POST_MARGIN_M
    target_y = max(-limit, min(limit, snap.ball.y_m))
    if abs(pose.x_m - line_x) > _KEEPER_OFF_LINE_M:
        return drive_to(pose, Point(line_x, target_y), lim.v_max_m_s, lim.omega_max_rad_s)
    up = abs(wrap_angle(math.pi / 2.0 - pose.theta_rad)) <= math.pi / 2.0
    heading = math.pi / 2.0 if up else -math.pi / 2.0
    error = wrap_angle(heading - pose.theta_rad)
    omega = max(-lim.omega_max_rad_s, min(lim.omega_max_rad_s, _TURN_GAIN_PER_S * error))
    forward = (target_y - pose.y_m) * (1.0 if up else -1.0)
    v = max(-lim.v_max_m_s, min(lim.v_max_m_s, 2.0 * forward)) * max(math.cos(error), 0.0)
    kick = (
        in_kick_zone(
            pose,
            body.radius_m,
            snap.ball,
            snap.ball_radius_m,
            lim.kicker.zone_gap_m,
            lim.kicker.zone_half_angle_rad,
        )
        and math.cos(pose.theta_rad) * team.attack_sign >= _KEEPER_CLEAR_COS
    )
    return Command(v, omega, kick)


def _defence_point(team: Team, ball: Point, g: FieldGeometry) -> Point:
    own = Point(-team.attack_sign * g.half_length_m, 0.0)
    ux, uy = _unit(ball.x_m - own.x_m, ball.y_m - own.y_m)
    out = min(_DEFENCE_DISTANCE_M, own.distance_to(ball) / 2.0)
    return Point(own.x_m + ux * out, own.y_m + uy * out)


def _zone_point(team: Team, ball: Point) -> Point:
    centre = Point(-team.attack_sign * _ZONE_X_M, 0.0)
    return Point(
        centre.x_m + _ZONE_SHIFT * (ball.x_m - centre.x_m),
        centre.y_m + _ZONE_SHIFT * (ball.y_m - centre.y_m),
    )


def _hold(body: Body, target: Point, ball: Point, lim: PolicyLimits, noise: float) -> Command:
    """Go to `target`; once there, face the ball."""
    if body.pose.point.distance_to(target) > 0.15:
        return drive_to(body.pose, target, lim.v_max_m_s, lim.omega_max_rad_s, noise)
    error = wrap_angle(body.pose.point.bearing_to(ball) - body.pose.theta_rad)
    return Command(
        0.0, max(-lim.omega_max_rad_s, min(lim.omega_max_rad_s, _TURN_GAIN_PER_S * error))
    )


def decide(
    policy: str,
    team: Team,
    snap: WorldSnapshot,
    lim: PolicyLimits,
    *,
    circle_closed: bool = False,
    noise_rad: Mapping[str, float] | None = None,
) -> dict[str, Command]:
    """One command per robot of `team` in `snap` (its first robot keeps goal)."""
    players = snap.team(team)
    if policy == "none" or not players:
        return {}
    noise = noise_rad or {}
    keeper, field = players[0], players[1:]
    out = {keeper.name: keep_goal(keeper, team, snap, lim)}
    ball = snap.ball
    if policy == "swarm":
        for b in field:
            out[b.name] = attack(b, team, snap, lim, noise.get(b.name, 0.0))
    elif policy == "zonal":
        by_ball = sorted(field, key=lambda b: (b.pose.point.distance_to(ball), b.name))
        rest: Sequence[Body] = by_ball[1:]
        if by_ball:
            a = by_ball[0]
            out[a.name] = attack(a, team, snap, lim, noise.get(a.name, 0.0))
        defence = _defence_point(team, ball, lim.geometry)
        rest = sorted(rest, key=lambda b: (b.pose.point.distance_to(defence), b.name))
        for b, target in zip(rest, (defence, _zone_point(team, ball)), strict=False):
            out[b.name] = _hold(b, target, ball, lim, noise.get(b.name, 0.0))
        for b in rest[2:]:
            out[b.name] = _hold(b, _zone_point(team, ball), ball, lim, noise.get(b.name, 0.0))
    else:
        raise ValueError(f"unknown policy {policy!r}")
    if circle_closed:
        out = {name: _keep_out(snap.robot(name), cmd, lim) for name, cmd in out.items()}
    return out


def _keep_out(body: Body, cmd: Command, lim: PolicyLimits) -> Command:
    """At the other team's kick-off: a robot at or inside the centre circle backs out of it,
    and one outside brakes before it could roll in (reaction time and braking distance)."""
    radius = lim.geometry.centre_circle_radius_m + body.radius_m + _CIRCLE_MARGIN_M
    pose = body.pose
    d = math.hypot(pose.x_m, pose.y_m)
    if d < radius:
        return drive_to(
            pose, _outside_circle(pose.point, radius + 0.1), lim.v_max_m_s, lim.omega_max_rad_s
        )
    v = max(body.v_m_s, cmd.v_m_s, 0.0)
    reach = v * lim.lookahead_s + v * v / (2.0 * lim.decel_m_s2) + _CIRCLE_MARGIN_M
    ahead = Point(
        pose.x_m + math.cos(pose.theta_rad) * reach, pose.y_m + math.sin(pose.theta_rad) * reach
    )
    if _segment_enters_circle(pose.point, ahead, radius):
        return Command(0.0, cmd.omega_rad_s, False)
    return Command(cmd.v_m_s, cmd.omega_rad_s, False)


def _segment_enters_circle(a: Point, b: Point, radius_m: float) -> bool:
    """Whether the segment from `a` to `b` comes within `radius_m` of the centre spot."""
    dx, dy = b.x_m - a.x_m, b.y_m - a.y_m
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 < 1e-12 else max(0.0, min(1.0, -(a.x_m * dx + a.y_m * dy) / n2))
    return math.hypot(a.x_m + t * dx, a.y_m + t * dy) < radius_m


class OpponentTeam:
    """A preset played in the world: decisions on delayed ground truth with heading noise."""

    def __init__(
        self,
        preset: OpponentPreset,
        team: Team,
        geometry: FieldGeometry,
        kicker: KickerConfig,
        decel_m_s2: float,
        seed: int,
    ) -> None:
        self.preset = preset
        self.team = team
        self.limits = PolicyLimits(
            geometry,
            kicker,
            preset.v_max_m_s,
            preset.omega_max_rad_s,
            decel_m_s2,
            preset.reaction_delay_max_s + preset.decision_period_s,
        )
        self._rng = np.random.default_rng(seed)
        depth = int(math.ceil(preset.reaction_delay_max_s / preset.decision_period_s)) + 20
        self._history: collections.deque[WorldSnapshot] = collections.deque(maxlen=depth)
        self._next_s = -math.inf
        self._commands: dict[str, Command] = {}
        self.last_reaction_s = 0.0  # age of the snapshot the last decision saw

    def commands(self, snap: WorldSnapshot, *, circle_closed: bool) -> dict[str, Command]:
        """This control cycle's commands; a kick is requested once per decision."""
        self._history.append(snap)
        if snap.time_s + 1e-9 < self._next_s:
            held = {n: Command(c.v_m_s, c.omega_rad_s) for n, c in self._commands.items()}
            return held
        self._next_s = snap.time_s + self.preset.decision_period_s
        delay = float(self._rng.uniform(0.0, self.preset.reaction_delay_max_s))
        # The world as it was `delay` ago: the recorded snapshot nearest that instant.
        seen = min(self._history, key=lambda p: (abs(p.time_s - (snap.time_s - delay)), -p.time_s))
        self.last_reaction_s = snap.time_s - seen.time_s
        names = [b.name for b in snap.team(self.team)]
        sigma = self.preset.heading_noise_rad
        noise = {n: float(self._rng.normal(0.0, sigma)) if sigma > 0 else 0.0 for n in names}
        self._commands = decide(
            self.preset.policy,
            self.team,
            seen,
            self.limits,
            circle_closed=circle_closed,
            noise_rad=noise,
        )
        return self._commands
