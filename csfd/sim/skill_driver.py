"""Our team's skills and action selection played in the match world (csfd.sim.world), from
ground truth: the adapter between the world's snapshot and csfd.behaviour's pure steps.

- `world_model_for(snap, name, ...)`: the WorldModel robot `name` would have, built from
  the ground truth (small fixed uncertainties, every ball and player known).
- `Driver`: a skill's command as velocities and the kick through the daemon's own motion
  stage (csfd.motion.drive.step: the planner, the clearance-speed follower, the limits, the
  kicker's guard), the ball sensor being the ball in the kicker's zone.
- `SkillTeam`: a run_match policy: the first robot keeps goal, the field player nearest
  the ball (with hysteresis) is active, of the others the one nearer our goal strategic and
  the other support; each robot runs csfd.behaviour.selection.step every control period.
  It counts skill starts and durations for the match statistics.

The role assignment here is a stand-in for the team coordination (csfd.coordination), which
the daemons run; the skills and the selection are the daemon's own.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from csfd.behaviour import goalkeeper, selection
from csfd.behaviour.goalkeeper import KeeperState
from csfd.behaviour.params import BehaviourConfig, KeeperParams
from csfd.behaviour.play import SkillUse
from csfd.behaviour.selection import SelectionState
from csfd.behaviour.skills import SkillContext, opponent_goal, pre_grasp_point
from csfd.config import build_section, read_toml
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import Choice, SkillCommand, SkillName
from csfd.model.world import (
    BallEstimate,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
    WorldModel,
)
from csfd.motion import drive
from csfd.sim.match_config import Team
from csfd.sim.opponents import Command
from csfd.sim.physics import in_kick_zone
from csfd.sim.referee import RefereeState
from csfd.sim.world import World, WorldSnapshot
from planners.base import Planner
from planners.params import MotionModelParams

# Ground truth given the uncertainties of a well-localized robot.
SIGMA_XY_M = 0.02
SIGMA_THETA_RAD = 0.01
# A teammate "has the ball" (its report's has_ball) in this contact zone: the skills' own.
HAS_BALL_GAP_M = 0.06
HAS_BALL_HALF_ANGLE_RAD = 0.2618
# The active role moves to another player only if it is this much nearer the ball.
ACTIVE_HYSTERESIS_M = 0.3
# The ground truth's "scan" is as fresh as a scan gets.
FRESH_SCAN_AGE_S = 0.0


def load_behaviour_config(config_dir: Path) -> BehaviourConfig:
    """etc/behaviour.toml's `[behaviour]` on its own (the daemons' Config.behaviour is the
    same table, with team.toml and the robot file layered on it)."""
    path = config_dir / "behaviour.toml"
    table = read_toml(path).get("behaviour", {})
    config: BehaviourConfig = build_section(BehaviourConfig, table, f"{path} [behaviour]")
    return config


def world_model_for(
    snap: WorldSnapshot,
    name: str,
    geometry: FieldGeometry,
    roles: Mapping[str, Role] | None = None,
    *,
    attack_sign: float = 1.0,
) -> WorldModel:
    """What robot `name` would know, from the ground truth, in its team's field frame
    (`attack_sign` -1: the team attacks towards -x, so everything is turned by 180 deg)."""
    roles = roles or {}
    t = snap.time_s

    def turn(p: Point) -> Point:
        return p if attack_sign > 0 else Point(-p.x_m, -p.y_m)

    def turn_pose(p: Pose2D) -> Pose2D:
        if attack_sign > 0:
            return p
        return Pose2D(-p.x_m, -p.y_m, math.remainder(p.theta_rad + math.pi, math.tau))

    me = snap.robot(name)
    pose = PoseEstimate(turn_pose(me.pose), SIGMA_XY_M, SIGMA_THETA_RAD, t)
    v = turn(snap.ball_velocity)
    ball = BallEstimate(turn(snap.ball), v.x_m, v.y_m, 0.02, t)
    mates: list[TeammateState] = []
    opponents: list[ObstacleEstimate] = []
    for b in snap.robots:
        if b.name == name:
            continue
        if b.team == me.team:
            role = roles.get(b.name)
            holds = in_kick_zone(
                b.pose,
                b.radius_m,
                snap.ball,
                snap.ball_radius_m,
                HAS_BALL_GAP_M,
                HAS_BALL_HALF_ANGLE_RAD,
            )
            est = PoseEstimate(turn_pose(b.pose), SIGMA_XY_M, SIGMA_THETA_RAD, t)
            mates.append(TeammateState(b.name, est, role.value if role else None, holds, t))
        else:
            opponents.append(ObstacleEstimate(turn(b.pose.point), b.radius_m, 0.03, t))
    return WorldModel(name, pose, ball, tuple(mates), tuple(opponents), t)


def sensed_ball(world: WorldModel, geometry: FieldGeometry) -> bool:
    """The ball sensor of the simulator's robots: the ball in the kicker's contact zone."""
    if world.ball is None:
        return False
    return in_kick_zone(
        world.pose.pose,
        geometry.robot_radius_m,
        world.ball.position,
        geometry.ball_radius_m,
        HAS_BALL_GAP_M,
        HAS_BALL_HALF_ANGLE_RAD,
    )


@dataclass(slots=True)
class Driver:
    """The daemon's motion stage (csfd.motion.drive.step) for one robot: the planner and its
    memory. The scan is always fresh here (the ground truth sees everything)."""

    planner: Planner
    geometry: FieldGeometry
    params: MotionModelParams
    motion: drive.Motion = field(default_factory=drive.Motion)

    def command(self, cmd: SkillCommand, world: WorldModel) -> Command:
        have_ball = sensed_ball(world, self.geometry)
        request = cmd.motion_request(have_ball=have_ball)
        out, self.motion = drive.step(
            request, world, FRESH_SCAN_AGE_S, self.motion, self.planner, self.geometry,
            self.params, have_ball=have_ball,
        )  # fmt: skip
        return Command(out.v_m_s, out.omega_rad_s, out.kick)


def keeper_cycle(
    world: World,
    name: str,
    drive: Driver,
    ctx: SkillContext,
    params: KeeperParams,
    state: KeeperState,
) -> KeeperState:
    """One control decision of goalkeeper `name`, applied to the world (the world does not
    step): its command set, its kick pulsed."""
    snap = world.snapshot()
    wm = world_model_for(snap, name, ctx.field)
    out, state = goalkeeper.step(wm, ctx, params, state, snap.time_s)
    cmd = drive.command(out.command, wm)
    world.set_command(name, cmd.v_m_s, cmd.omega_rad_s)
    if cmd.kick:
        world.kick(name)
    return state


def role_targets(ball: Point, geometry: FieldGeometry) -> dict[Role, Pose2D]:
    """The strategic and support players' places, in the team's frame (a stand-in for the
    coordination's targets): strategic between the ball and our goal, support up-field on
    the other side of the ball."""
    own = Point(-geometry.half_length_m, 0.0)
    share = 0.4
    sx = max(own.x_m + share * (ball.x_m - own.x_m), own.x_m + 1.2)
    sy = own.y_m + share * (ball.y_m - own.y_m)
    strategic = Pose2D(min(sx, -0.5), sy, own.bearing_to(ball))
    side = -1.0 if ball.y_m > 0.0 else 1.0
    ux = min(max(ball.x_m + 1.0, -1.0), geometry.half_length_m - 1.5)
    support = Pose2D(ux, side * 1.3, 0.0)
    return {Role.STRATEGIC: strategic, Role.SUPPORT: support}


@dataclass(slots=True)
class SkillTeam:
    """Our team as a run_match policy (see the module's text)."""

    geometry: FieldGeometry
    config: BehaviourConfig
    planner: Planner
    motion: MotionModelParams
    control_period_s: float
    team: Team = Team.US
    # The baseline of issue 15: field players only position (GoToPos, ObserveBall,
    # SearchBall: the support network), the active one at the pre-grasp point behind the
    # ball; nobody takes the ball. The goalkeeper is the same.
    positioning_only: bool = False
    states: dict[str, SelectionState] = field(default_factory=dict)
    drivers: dict[str, Driver] = field(default_factory=dict)
    roles: dict[str, Role] = field(default_factory=dict)
    use: dict[SkillName, SkillUse] = field(default_factory=dict)
    choices: dict[str, Choice] = field(default_factory=dict)

    def _assign(self, snap: WorldSnapshot) -> None:
        players = snap.team(self.team.value)
        previous = [n for n, r in self.roles.items() if r is Role.ACTIVE]
        if not players:
            return
        self.roles = {players[0].name: Role.GOALKEEPER}
        field_players = list(players[1:])
        if not field_players:
            return
        ball = snap.ball

        def d(name: str) -> float:
            return snap.robot(name).pose.point.distance_to(ball)

        active = min(field_players, key=lambda b: (d(b.name), b.name)).name
        if previous and previous[0] != active and d(previous[0]) < d(active) + ACTIVE_HYSTERESIS_M:
            active = previous[0]
        self.roles[active] = Role.ACTIVE
        rest = sorted(
            (b for b in field_players if b.name != active),
            key=lambda b: (b.pose.x_m * self.team.attack_sign, b.name),
        )
        for b, role in zip(rest, (Role.STRATEGIC, Role.SUPPORT), strict=False):
            self.roles[b.name] = role
        for b in rest[2:]:
            self.roles[b.name] = Role.SUPPORT

    def __call__(self, snap: WorldSnapshot, referee: RefereeState) -> dict[str, Command]:
        self._assign(snap)
        ctx = SkillContext(self.geometry, self.config.skills)
        out: dict[str, Command] = {}
        closed = referee.circle_closed_to is self.team
        for b in snap.team(self.team.value):
            role = self.roles[b.name]
            world = world_model_for(
                snap, b.name, self.geometry, self.roles, attack_sign=self.team.attack_sign
            )
            ball = world.ball.position if world.ball else Point(0.0, 0.0)
            target = role_targets(ball, self.geometry).get(role, world.pose.pose)
            acting = role
            if self.positioning_only and role is not Role.GOALKEEPER:
                acting = Role.SUPPORT
                if role is Role.ACTIVE:
                    p = pre_grasp_point(ball, opponent_goal(self.geometry), ctx)
                    target = Pose2D(p.x_m, p.y_m, p.bearing_to(ball))
            state = self.states.get(b.name, SelectionState())
            choice, state = selection.step(
                world, acting, target, ctx, self.config, state, snap.time_s
            )
            self._count(b.name, choice.skill)
            self.states[b.name] = state
            self.choices[b.name] = choice
            driver = self.drivers.get(b.name)
            if driver is None:
                driver = Driver(self.planner, self.geometry, self.motion)
                self.drivers[b.name] = driver
            cmd = driver.command(choice.output.command, world)
            if closed and role is not Role.GOALKEEPER:
                cmd = Command(0.0, 0.0)  # their kick-off: stay out of the circle
            out[b.name] = cmd
        return out

    def _count(self, name: str, skill: SkillName) -> None:
        before = self.choices.get(name)
        use = self.use.setdefault(skill, SkillUse())
        if before is None or before.skill is not skill:
            use.starts += 1
        use.seconds += self.control_period_s
