"""Action selection per role: the role decides which goals and skills compete (soccer
reference 5.4), an extended behaviour network (csfd.behaviour.network) picks the skill, and
the skill's step makes this cycle's command. The goalkeeper is the fixed controller of
csfd.behaviour.goalkeeper, without a network.

    choice, state = step(world, role, role_target, context, config, state, now_s)

`choice` names the skill run, its activation and executability, every competing module's
activation (for the status) and the skill's output (motion command, kick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from csfd.behaviour import goalkeeper, skills, unstick
from csfd.behaviour.goalkeeper import KeeperState
from csfd.behaviour.network import (
    Activations,
    Effect,
    Literal,
    Module,
    NetGoal,
    Network,
    Propositions,
    decide,
    neg,
    pos,
    zero_activations,
)
from csfd.behaviour.params import BehaviourConfig, GoalImportance
from csfd.behaviour.skills import SkillContext
from csfd.behaviour.unstick import StallReading, StuckWatch
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import Choice, SkillName, SkillOutput
from csfd.model.world import WorldModel

S = SkillName


def _m(skill: SkillName, pre: tuple[Literal, ...], *effects: tuple[Literal, float]) -> Module:
    return Module(skill, pre, tuple(Effect(lit, p) for lit, p in effects))


def active_network(goals: GoalImportance) -> Network:
    """The active player's network (soccer reference 5.3, MoveShootFeint left out)."""
    return Network(
        (
            NetGoal("Score", pos("ballInOppGoal"), goals.score),
            NetGoal("Possess", pos("haveBall"), goals.possess, pos("ballKnown")),
            NetGoal("Find", pos("ballKnown"), goals.find, neg("ballKnown")),
        ),
        (
            _m(S.SEARCH_BALL, (neg("ballKnown"),), (pos("ballKnown"), 0.6)),
            _m(
                S.GO_TO_BALL,
                (pos("ballKnown"), neg("readyToGrasp"), neg("haveBall")),
                (pos("readyToGrasp"), 0.9),
            ),
            _m(S.GET_BALL, (pos("readyToGrasp"), neg("haveBall")), (pos("haveBall"), 0.7)),
            _m(
                S.TURN_BALL,
                (pos("haveBall"), pos("inShootRange"), neg("aimed"), neg("wallAhead")),
                (pos("aimed"), 0.8),
            ),
            _m(S.TURN_AWAY_BALL, (pos("haveBall"), pos("wallAhead")), (neg("wallAhead"), 0.8)),
            _m(
                S.DRIBBLE,
                (pos("haveBall"), neg("inShootRange"), neg("wallAhead")),
                (pos("inShootRange"), 0.7),
            ),
            _m(
                S.SHOOT_GOAL,
                (
                    pos("haveBall"),
                    pos("inShootRange"),
                    pos("freeGoalView"),
                    pos("aimed"),
                    pos("locConfident"),
                ),
                (pos("ballInOppGoal"), 0.5),
                (neg("haveBall"), 1.0),
            ),
            _m(
                S.SHOOT_TO_POS,
                (pos("haveBall"), pos("oppClose"), pos("teammateFree"), pos("locConfident")),
                (pos("ballInOppGoal"), 0.15),
                (neg("haveBall"), 1.0),
            ),
        ),
    )


def _positioning(goals: GoalImportance) -> tuple[tuple[NetGoal, ...], tuple[Module, ...]]:
    return (
        (
            NetGoal("Position", pos("atTarget"), goals.position, neg("clearChance")),
            NetGoal("Watch", pos("facingBall"), goals.watch, pos("ballKnown")),
            NetGoal("Find", pos("ballKnown"), goals.find, neg("ballKnown")),
        ),
        (
            _m(S.GO_TO_POS, (neg("atTarget"), neg("clearChance")), (pos("atTarget"), 0.9)),
            _m(
                S.OBSERVE_BALL,
                (pos("ballKnown"), pos("atTarget"), neg("facingBall")),
                (pos("facingBall"), 0.9),
            ),
            _m(S.SEARCH_BALL, (neg("ballKnown"),), (pos("ballKnown"), 0.6)),
        ),
    )


def support_network(goals: GoalImportance) -> Network:
    """GoToPos (the support target), ObserveBall, SearchBall (reference 5.4)."""
    return Network(*_positioning(goals))


def strategic_network(goals: GoalImportance) -> Network:
    """The support network plus clearing: GoToBall, GetBall and ShootToPos only while a
    clearance chance is true (the ball near, in our half, the active player far from it)."""
    net_goals, modules = _positioning(goals)
    clearing = (
        _m(
            S.GO_TO_BALL,
            (pos("clearChance"), neg("readyToGrasp"), neg("haveBall")),
            (pos("readyToGrasp"), 0.9),
        ),
        _m(
            S.GET_BALL,
            (pos("clearChance"), pos("readyToGrasp"), neg("haveBall")),
            (pos("haveBall"), 0.7),
        ),
        _m(S.SHOOT_TO_POS, (pos("haveBall"),), (pos("ballCleared"), 0.8), (neg("haveBall"), 1.0)),
    )
    return Network(
        (*net_goals, NetGoal("Clear", pos("ballCleared"), goals.clear)), modules + clearing
    )


def network_for(role: Role, goals: GoalImportance) -> Network | None:
    if role is Role.ACTIVE:
        return active_network(goals)
    if role is Role.STRATEGIC:
        return strategic_network(goals)
    if role is Role.SUPPORT:
        return support_network(goals)
    return None  # the goalkeeper: no network


# -- perceptions -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Aims:
    """What the skills of one cycle aim at."""

    grasp: Point  # GoToBall approaches the ball on the line from here
    kick: Point  # ShootToPos: the pass receiver or the clearance point
    target: Pose2D  # GoToPos


def clearance_point(ball: Point, ctx: SkillContext) -> Point:
    """The strategic player clears forward towards the nearer side."""
    side = 1.0 if ball.y_m >= 0.0 else -1.0
    return Point(ball.x_m + 2.5, side * (ctx.field.half_width_m - 0.5))


def _pass_receiver(world: WorldModel, ctx: SkillContext, source: Point) -> Point | None:
    """A teammate nearer the opponent goal with a free corridor from the ball."""
    best: Point | None = None
    for t in world.teammates:
        p = t.pose.pose.point
        if t.name == world.me or t.role == Role.GOALKEEPER or p.x_m < source.x_m + 0.5:
            continue
        if skills.corridor_free(world, ctx, source, p) and (best is None or p.x_m > best.x_m):
            best = p
    return best


def perceive(
    world: WorldModel,
    role_target: Pose2D,
    ctx: SkillContext,
    config: BehaviourConfig,
    have_ball_cycles: int,
    now_s: float,
    running: SkillName | None = None,
) -> tuple[dict[str, float], Aims]:
    """The propositions of the networks (soccer reference 5.3) and the skills' aims.
    `running`: the skill running, for hysteresis: GetBall keeps readyToGrasp over a wider
    angle and reach (or it hands back to GoToBall at the slightest drift); Dribble sees a
    wall or player ahead only nearer, TurnAwayBall until farther (or the two take turns as
    the dribble's path sweeps the heading across a player it goes round)."""
    pc = config.perception
    pose = world.pose.pose
    goal = skills.opponent_goal(ctx.field)
    props: dict[str, float] = {"ballInOppGoal": 0.0, "ballCleared": 0.0}
    props["haveBall"] = 1.0 if have_ball_cycles >= 2 else 0.0
    props["locConfident"] = pc.loc_confident_rad(world.pose.sigma_theta_rad)
    # The role's place, off the other players (the coordination's places ignore opponents).
    role_target = skills.free_place(world, ctx, role_target)
    props["atTarget"] = pc.at_target_m(pose.point.distance_to(role_target.point))
    free_m = skills.free_ahead_m(world, ctx)
    if running is S.DRIBBLE:  # its plan goes round the players: only what is very near
        free_m += pc.dribble_wall_hold_m
    elif running is S.TURN_AWAY_BALL:  # turning away: on until well clear
        free_m = max(free_m - pc.turn_away_hold_m, 0.0)
    props["wallAhead"] = pc.wall_ahead_m(free_m)
    opp = min((o.position.distance_to(pose.point) for o in world.opponents), default=math.inf)
    props["oppClose"] = pc.opp_close_m(opp)
    aims = Aims(goal, goal, role_target)
    if world.ball is None:
        for name in ("ballKnown", "nearBall", "behindBall", "readyToGrasp", "facingBall"):
            props[name] = 0.0
        for name in ("inShootRange", "freeGoalView", "aimed", "teammateFree", "clearChance"):
            props[name] = 0.0
        return props, aims
    ball = world.ball.position
    props["ballKnown"] = pc.ball_known_age_s(now_s - world.ball.stamp_s)
    distance = pose.point.distance_to(ball)
    bearing_err = abs(math.remainder(pose.point.bearing_to(ball) - pose.theta_rad, math.tau))
    props["facingBall"] = pc.facing_ball_rad(bearing_err)
    aim, gap, _tolerance = skills.shot_aim(world, ctx)
    receiver = _pass_receiver(world, ctx, ball)
    props["teammateFree"] = 1.0 if receiver is not None else 0.0
    active = [t for t in world.teammates if t.role == Role.ACTIVE and t.name != world.me]
    active_d = min((t.pose.pose.point.distance_to(ball) for t in active), default=math.inf)
    props["clearChance"] = (
        1.0
        if distance < pc.clear_ball_within_m
        and ball.x_m < 0.0
        and active_d >= distance + pc.clear_active_farther_m
        else 0.0
    )
    grasp = aim
    kick = receiver if receiver is not None else goal
    if props["clearChance"] > 0.0 and world.pose.pose.point.x_m < 0.0:
        grasp = kick = clearance_point(ball, ctx)
    # At a wall nobody gets right behind the ball: the approach nearest to it that one can.
    grasp = skills.reachable_aim(ball, grasp, ctx)
    behind_rad = skills.behind_angle_rad(pose, ball, grasp)
    if running is S.GET_BALL:
        distance = max(distance - pc.grasp_hold_m, 0.0)
        behind_rad = max(behind_rad - pc.grasp_hold_rad, 0.0)
    props["nearBall"] = pc.near_ball_m(distance)
    props["behindBall"] = pc.behind_ball_rad(behind_rad)
    props["readyToGrasp"] = props["nearBall"] * props["behindBall"]
    props["inShootRange"] = pc.in_shoot_range_m(goal.distance_to(ball))
    props["freeGoalView"] = pc.free_goal_view_m(gap)
    aim_err = abs(math.remainder(pose.point.bearing_to(aim) - pose.theta_rad, math.tau))
    props["aimed"] = pc.aimed_rad(aim_err)
    return props, Aims(grasp, kick, role_target)


def run_skill(skill: SkillName, world: WorldModel, ctx: SkillContext, aims: Aims) -> SkillOutput:
    """The skill's step, with its aim."""
    if skill is S.GO_TO_POS:
        return skills.go_to_pos(world, ctx, aims.target)
    if skill is S.GO_TO_BALL:
        return skills.go_to_ball(world, ctx, aims.grasp)
    if skill is S.GET_BALL:
        return skills.get_ball(world, ctx)
    if skill is S.DRIBBLE:
        return skills.dribble(world, ctx, skills.dribble_aim(world, ctx))
    if skill is S.TURN_BALL:
        return skills.turn_ball(world, ctx, skills.shot_aim(world, ctx)[0])
    if skill is S.TURN_AWAY_BALL:
        return skills.turn_away_ball(world, ctx, aims.kick)
    if skill is S.SHOOT_GOAL:
        return skills.shoot_goal(world, ctx)
    if skill is S.SHOOT_TO_POS:
        return skills.shoot_to_pos(world, ctx, aims.kick)
    if skill is S.SEARCH_BALL:
        return skills.search_ball(world, ctx)
    if skill is S.OBSERVE_BALL:
        return skills.observe_ball(world, ctx)
    raise ValueError(f"{skill} is not a field player's skill")


# -- the step ------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SelectionState:
    """What the selection carries between cycles: the role its activations belong to, the
    activations, the skill running and since when, how many cycles the ball has been held,
    and the goalkeeper's memory."""

    role: Role | None = None
    activations: Activations = ()
    current: SkillName | None = None
    since_s: float = -math.inf
    have_ball_cycles: int = 0
    keeper: KeeperState = field(default_factory=KeeperState)
    given_up: tuple[tuple[SkillName, float], ...] = ()  # (skill, until when)
    stuck: StuckWatch = field(default_factory=StuckWatch)  # Unstick's stall watch


# Skills that hold or fight for the ball in place: the ones that can get stuck.
STUCK_PRONE = frozenset({S.GET_BALL, S.TURN_BALL, S.TURN_AWAY_BALL, S.SHOOT_GOAL, S.SHOOT_TO_POS})


def _given_up(
    state: SelectionState, config: BehaviourConfig, now_s: float
) -> tuple[tuple[SkillName, float], ...]:
    """The skills given up on at `now_s`: the running one if it is stuck, and those whose
    cool-down has not ended."""
    kept = tuple((s, until) for s, until in state.given_up if until > now_s)
    current = state.current
    if (
        current in STUCK_PRONE
        and now_s - state.since_s > config.network.give_up_s
        and current not in {s for s, _ in kept}
    ):
        kept += ((current, now_s + config.network.cool_down_s),)
    return kept


def _in_duel(world: WorldModel, within_m: float) -> bool:
    """Whether the ball lies within `within_m` of the robot (the active player at it)."""
    return world.ball is not None and (
        world.ball.position.distance_to(world.pose.pose.point) <= within_m
    )


def _fallback(role: Role, props: Propositions) -> SkillName:
    """When no module qualifies: the active player goes for the ball, the others hold their
    place facing it (or look for it)."""
    if props["ballKnown"] <= 0.0:
        return S.SEARCH_BALL
    if role is Role.ACTIVE:
        return S.GO_TO_BALL if props["haveBall"] <= 0.0 else S.DRIBBLE
    return S.OBSERVE_BALL


def step(
    world: WorldModel,
    role: Role,
    role_target: Pose2D,
    ctx: SkillContext,
    config: BehaviourConfig,
    state: SelectionState,
    now_s: float,
    stall: StallReading | None = None,
) -> tuple[Choice, SelectionState]:
    """One cycle of action selection and the chosen skill. `stall`: the base's stall flags
    (None: unknown, no Unstick); a stuck robot of any role runs Unstick first."""
    held = state.have_ball_cycles + 1 if skills.has_ball(world, ctx) else 0
    trusted = config.perception.loc_confident_rad(world.pose.sigma_theta_rad) > 0.0
    if role is Role.ACTIVE and _in_duel(world, config.unstick.duel_ball_m):
        stall = None  # fighting for the ball is no stall to escape from (an escape runs on)
    stuck = unstick.observe(state.stuck, stall, world, trusted, now_s, config.unstick)
    if unstick.escaping(stuck, config.unstick, now_s):
        out = unstick.step(world, stuck, config.unstick, now_s)
        since = state.since_s if state.current is S.UNSTICK else now_s
        new = replace(state, current=S.UNSTICK, since_s=since, have_ball_cycles=held, stuck=stuck)
        return Choice(S.UNSTICK, 1.0, 1.0, ((S.UNSTICK, 1.0),), out), new
    if role is Role.GOALKEEPER:
        out, keeper = goalkeeper.step(world, ctx, config.keeper, state.keeper, now_s)
        since = state.since_s if state.current is out.skill else now_s
        new = SelectionState(role, (), out.skill, since, held, keeper, stuck=stuck)
        return Choice(out.skill, 1.0, 1.0, ((out.skill, 1.0),), out), new
    net = network_for(role, config.goals)
    if net is None:
        raise ValueError(f"no behaviour network for the role {role}")
    previous = state.activations if state.role is role else zero_activations(net)
    running = state.current if state.role is role else None
    props, aims = perceive(world, role_target, ctx, config, held, now_s, running)
    given_up = _given_up(state, config, now_s) if state.role is role else ()
    excluded = frozenset(s for s, _ in given_up)
    decision = decide(net, props, previous, config.network, excluded)
    names = [m.skill for m in net.modules]
    chosen = names[decision.winner] if decision.winner is not None else _fallback(role, props)
    # Keep a started skill for min_run_s unless its preconditions fell away.
    current = state.current if state.role is role else None
    if (
        current is not None
        and current is not chosen
        and current in names
        and (current not in excluded)
    ):
        young = now_s - state.since_s < config.network.min_run_s
        kept = decision.executability[names.index(current)]
        if young and kept >= config.network.drop_executability:
            chosen = current
    since = state.since_s if chosen is current else now_s
    output = run_skill(chosen, world, ctx, aims)
    index = names.index(chosen) if chosen in names else None
    activation = decision.activation[index] if index is not None else 0.0
    executability = decision.executability[index] if index is not None else 0.0
    activations = tuple(zip(names, decision.activation, strict=True))
    new = SelectionState(role, decision.state, chosen, since, held, state.keeper, given_up, stuck)
    return Choice(chosen, activation, executability, activations, output), new
