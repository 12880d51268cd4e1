"""Role assignment (paper section 5.2): one pure step per control cycle.

Each field player computes the three role positions and its utilities from its own world
model, and receives its teammates' latest utility reports. It then

1. finds the assignment of roles to the field players that are up (its own fresh utilities,
   the teammates' reported ones) that maximises the team's summed utility, with a hysteresis
   on every player's established role (`optimal_assignment`);
2. takes the role that assignment gives it only if no teammate pursues that role, or every
   teammate pursuing it signals that it wants to change (the paper's rule, `may_take`);
   a swap with such a teammate happens swap_delay_s after the later of the two wishes, a
   moment both compute from the report stamps (`swap_due`), and a new role is kept for
   min_role_time_s;
3. if a teammate pursues the same role and wants to keep it, the one of the two whose
   published utility for it is lower yields to the best free role: both see the same two
   published numbers, so exactly one yields (this ends double roles that world-model
   disagreement or lost messages created);
4. publishes its utilities, the role it holds and the role it wants.

A teammate whose last report is older than `report_timeout_s` is lost: its role counts as
free and it is left out of the assignment, so its role is taken over within the timeout plus
a cycle or two. Reports that are malformed (a field role missing, a non-finite utility) are
ignored. No asyncio, no I/O: the daemon calls `decide` once per cycle.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from csfd.coordination.params import CoordinationConfig
from csfd.coordination.positions import (
    Situation,
    goalkeeper_target,
    reach_tolerance_m,
    role_fields,
)
from csfd.coordination.utility import criteria, utility, with_hysteresis
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle

# One value for what a field player publishes (teamnet's `util` topic carries it as is);
# re-exported here for coordination's callers.
from csfd.model.reports import UtilityReport as UtilityReport
from csfd.model.roles import FIELD_ROLES, Role, parse_role
from csfd.model.world import WorldModel

# Where the ball is assumed to be before anyone has seen it: the kick-off spot.
_KICKOFF_SPOT = Point(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class TeammateView:
    """A teammate's held and wanted role as its reports show them, each with the stamp of
    the first report that showed it."""

    role: Role | None
    role_since_s: float
    wanted: Role | None
    wanted_since_s: float


@dataclass(frozen=True, slots=True)
class CoordinationState:
    """What `decide` carries from one cycle to the next for one robot."""

    robot: str
    goalkeeper: bool
    role: Role | None
    role_since_s: float
    # The target the robot drives to (kept while new targets stay within the tolerance).
    committed: Point | None
    last_ball: Point | None
    last_report: UtilityReport | None
    # The role this robot's assignment wants, and since when.
    wanted: Role | None = None
    wanted_since_s: float = 0.0
    # What each fresh teammate reported, with since when (its reports' stamps).
    teammates: Mapping[str, TeammateView] = field(default_factory=dict)
    # The three role targets of the previous cycle (the fields' persistence).
    positions: Mapping[Role, Point] = field(default_factory=dict)

    @staticmethod
    def initial(robot: str, goalkeeper: bool, now_s: float = 0.0) -> CoordinationState:
        role = Role.GOALKEEPER if goalkeeper else None
        return CoordinationState(robot, goalkeeper, role, now_s, None, None, None)


@dataclass(frozen=True, slots=True)
class Decision:
    """The outcome of one cycle for one robot."""

    role: Role
    wanted: Role
    target: Pose2D  # where to go, facing the ball from there
    at_target: bool  # within the (angle-dependent) tolerance of the target
    positions: Mapping[Role, Point]  # this robot's view of all three role targets
    utilities: Mapping[Role, float]  # this robot's raw utilities
    assignment: Mapping[str, Role]  # the optimal assignment this robot computed
    report: UtilityReport  # to publish (teamnet sends it as it is)


def report_is_valid(report: UtilityReport) -> bool:
    """A report the assignment can use: every field role with a finite utility."""
    for role in FIELD_ROLES:
        u = report.utilities.get(role.value)
        if not isinstance(u, int | float) or isinstance(u, bool) or not math.isfinite(u):
            return False
    return math.isfinite(report.stamp_s)


def fresh_reports(
    reports: Mapping[str, UtilityReport], me: str, config: CoordinationConfig, now_s: float
) -> dict[str, UtilityReport]:
    """The field teammates' usable reports: valid, not too old, not from the future (beyond
    one timeout: clocks of different robots may differ slightly), not the goalkeeper's."""
    out: dict[str, UtilityReport] = {}
    for name, r in reports.items():
        if name == me or r.robot != name or not report_is_valid(r):
            continue
        if abs(now_s - r.stamp_s) > config.report_timeout_s:
            continue
        if parse_role(r.role_held) is Role.GOALKEEPER:
            continue
        out[name] = r
    return out


def optimal_assignment(
    utilities: Mapping[str, Mapping[Role, float]],
    held: Mapping[str, Role | None],
    config: CoordinationConfig,
) -> dict[str, Role]:
    """The roles for the players that maximise the summed utility, with the hysteresis on
    each player's held role. With fewer than three players the first roles of
    `role_priority` are filled. Players are taken in name order and the first best
    assignment wins, so identical inputs give identical results on every robot.

    Brute force: at most 3! = 6 candidates, and the tie rule is explicit (the outcome of a
    general solver such as scipy's linear_sum_assignment on ties is not specified).
    """
    players = sorted(utilities)
    roles = config.role_priority[: min(len(players), len(FIELD_ROLES))]

    def value(name: str, role: Role) -> float:
        u = utilities[name][role]
        return with_hysteresis(u, config) if held.get(name) is role else u

    best: tuple[str, ...] = ()
    best_sum = -math.inf
    for chosen in itertools.permutations(players, len(roles)):
        total = sum(value(n, r) for n, r in zip(chosen, roles, strict=True))
        if total > best_sum:
            best, best_sum = chosen, total
    return dict(zip(best, roles, strict=True))


def wanted_role(report: UtilityReport) -> Role | None:
    """The role a report wants; no (or no valid) wanted role means: keep the one held (so
    teamnet may send nil when nothing changes)."""
    return parse_role(report.role_wanted) or parse_role(report.role_held)


def _holders(fresh: Mapping[str, UtilityReport], role: Role) -> list[UtilityReport]:
    return [r for r in fresh.values() if parse_role(r.role_held) is role]


def may_take(role: Role, held: Role | None, fresh: Mapping[str, UtilityReport]) -> bool:
    """The paper's rule: a role may be taken if no teammate pursues it, or every teammate
    pursuing it signals that it wants to change.

    Made stricter so that a change does not leave a role behind: the pursuer's wanted role
    must be ours (a swap), free, or itself pursued only by teammates that want to change
    (a rotation of three). `held` is the role we pursue now.
    """
    for r in _holders(fresh, role):
        target = wanted_role(r)
        if target is role or target is None:
            return False
        if target is held:
            continue
        others = [o for o in _holders(fresh, target) if o.robot != r.robot]
        if any(wanted_role(o) is target for o in others):
            return False
    return True


def _situation(
    world: WorldModel,
    fresh: Mapping[str, UtilityReport],
    state: CoordinationState,
    ball: Point,
) -> Situation:
    teammates = tuple(t.pose.pose.point for t in world.teammates)
    where = {t.name: t.pose.pose.point for t in world.teammates}
    holders: dict[Role, Point] = {}
    for name, r in sorted(fresh.items()):
        role = parse_role(r.role_held)
        if role in FIELD_ROLES and name in where and role not in holders:
            holders[role] = where[name]
    if state.role in FIELD_ROLES:
        holders[state.role] = world.pose.pose.point
    return Situation(
        me=world.pose.pose,
        ball=ball,
        teammates=teammates,
        opponents=tuple(o.position for o in world.opponents),
        holders=holders,
        previous=dict(state.positions),
    )


def situation(
    world: WorldModel,
    reports: Mapping[str, UtilityReport],
    state: CoordinationState,
    config: CoordinationConfig,
    now_s: float,
) -> Situation:
    """The potential fields' input as `decide` builds it (for drawing the fields)."""
    ball = world.ball.position if world.ball is not None else state.last_ball or _KICKOFF_SPOT
    fresh = fresh_reports(reports, world.me, config, now_s)
    return _situation(world, fresh, state, ball)


def _best_free(
    mine: Mapping[Role, float],
    fresh: Mapping[str, UtilityReport],
    roles: tuple[Role, ...],
    config: CoordinationConfig,
) -> Role | None:
    free = [r for r in roles if not _holders(fresh, r)]
    if not free:
        return None
    return max(free, key=lambda r: (mine[r], -roles.index(r)))


def _view(before: TeammateView | None, r: UtilityReport) -> TeammateView:
    role, want = parse_role(r.role_held), wanted_role(r)
    if before is None:
        return TeammateView(role, r.stamp_s, want, r.stamp_s)
    return TeammateView(
        role,
        before.role_since_s if before.role is role else r.stamp_s,
        want,
        before.wanted_since_s if before.wanted is want else r.stamp_s,
    )


def _settled(stamp_s: float, role_since_s: float, config: CoordinationConfig) -> bool:
    """A role held since `role_since_s` is established, as a report stamped `stamp_s` shows
    it: held for min_role_time_s (every robot judges itself and the others this way)."""
    return stamp_s - role_since_s >= config.min_role_time_s - 1e-9


def swap_due(
    role: Role,
    wanted_since_s: float,
    fresh: Mapping[str, UtilityReport],
    views: Mapping[str, TeammateView],
    config: CoordinationConfig,
    now_s: float,
) -> bool:
    """Whether taking `role` from the teammates pursuing it (that want to change) is due.

    Both sides of a swap compute the same moment from the stamps they both know: the later
    of the two wishes, plus swap_delay_s (longer than a message takes). So both change in
    the same cycle instead of one after the other, which would leave a role doubled and
    another one empty for a latency. A free role is always due.
    """

    def since(r: UtilityReport) -> float:
        v = views.get(r.robot)
        return v.wanted_since_s if v is not None else r.stamp_s

    def free_to_move(r: UtilityReport) -> bool:  # as `decide` judges itself, from its report
        v = views.get(r.robot)
        return v is not None and _settled(r.stamp_s, v.role_since_s, config)

    for r in _holders(fresh, role):
        movers = [r]
        # In a rotation of three the holder's own move waits on the holder of its wanted
        # role: every wish of the rotation counts, so all three change in the same cycle.
        target = wanted_role(r)
        if target is not None and target is not role:
            movers += [o for o in _holders(fresh, target) if o.robot != r.robot]
        if not all(free_to_move(m) for m in movers):
            return False  # one of them may not change yet: it would leave a role doubled
        if now_s < max([wanted_since_s, *map(since, movers)]) + config.swap_delay_s - 1e-9:
            return False
    return True


def claim(
    me: str,
    held: Role | None,
    wanted: Role | None,
    mine: Mapping[Role, float],
    fresh: Mapping[str, UtilityReport],
    last_report: UtilityReport | None,
    config: CoordinationConfig,
    settled: bool = True,
    due: Mapping[Role, bool] | None = None,
) -> Role:
    """The role to pursue this cycle, given the one held and the one the assignment wants.

    `settled`: the held role has been pursued for min_role_time_s. Until then the robot
    changes only to end a double role, because its teammates' reports still show the time
    before its change (a swap seen half-done would otherwise be undone).
    `due`: per role, whether a change into it from a holder that wants to change is due
    (see `swap_due`); missing roles are due.
    """
    roles = config.role_priority[: min(len(fresh) + 1, len(FIELD_ROLES))]
    if not config.claim_rule:
        # ART: the role the assignment gives is taken at once.
        return wanted or held or roles[0]
    switch = settled or held is None
    if (
        switch
        and wanted is not None
        and wanted is not held
        and (due is None or due.get(wanted, True))
        and may_take(wanted, held, fresh)
    ):
        return wanted
    if held is None:
        # Nothing held yet and the wanted role is taken: the best free role, else wait on
        # the wanted one (its holder will be asked to change by its own assignment).
        return _best_free(mine, fresh, roles, config) or wanted or roles[0]
    keepers = [r for r in _holders(fresh, held) if wanted_role(r) is held]
    if keepers and last_report is not None and report_is_valid(last_report):
        ours = with_hysteresis(last_report.utilities[held.value], config)
        for r in keepers:
            theirs = with_hysteresis(r.utilities[held.value], config)
            # The higher published utility keeps the role; on a tie the smaller name does.
            if theirs > ours or (theirs == ours and r.robot < me):
                free = _best_free(mine, fresh, roles, config)
                return free if free is not None else held
    return held


def decide(
    world: WorldModel,
    reports: Mapping[str, UtilityReport],
    state: CoordinationState,
    config: CoordinationConfig,
    field: FieldGeometry,
    now_s: float,
) -> tuple[Decision, CoordinationState]:
    """One coordination cycle for the robot `world.me`.

    `reports` are the teammates' latest utility reports by robot name (old and malformed
    ones are ignored here, so the caller may pass whatever it last received).
    """
    if world.me != state.robot:
        raise ValueError(f"the world model is {world.me}'s, the state {state.robot}'s")
    ball = world.ball.position if world.ball is not None else state.last_ball or _KICKOFF_SPOT
    me = world.pose.pose
    if state.goalkeeper:
        target = goalkeeper_target(ball, config, field)
        report = UtilityReport(world.me, {}, Role.GOALKEEPER.value, Role.GOALKEEPER.value, now_s)
        at = me.point.distance_to(target.point) <= config.tolerance_min_m
        decision = Decision(
            Role.GOALKEEPER,
            Role.GOALKEEPER,
            target,
            at,
            {},
            {},
            {world.me: Role.GOALKEEPER},
            report,
        )
        return decision, replace(state, role=Role.GOALKEEPER, last_ball=ball, last_report=report)

    fresh = fresh_reports(reports, world.me, config, now_s)
    sit = _situation(world, fresh, state, ball)
    fields = role_fields(sit, config, field)
    positions = {role: f.target for role, f in fields.items()}
    objects = sit.teammates + sit.opponents
    mine = {
        role: utility(
            criteria(me, positions[role], ball, objects, config.block_radius_m), role, config
        )
        for role in FIELD_ROLES
    }
    # The hysteresis favours a role that is established: held for min_role_time_s. A role
    # just taken (perhaps on stale or missing reports) does not push the others around.
    # Established as the teammates see it, from our last published report: all robots then
    # put the same hysteresis into the same assignment, and we change only when they see us
    # free to.
    seen_at_s = state.last_report.stamp_s if state.last_report is not None else now_s
    settled = _settled(seen_at_s, state.role_since_s, config)
    table: dict[str, Mapping[Role, float]] = {world.me: mine}
    held: dict[str, Role | None] = {world.me: state.role if settled else None}
    views: dict[str, TeammateView] = {}
    for name, r in fresh.items():
        table[name] = {role: float(r.utilities[role.value]) for role in FIELD_ROLES}
        views[name] = _view(state.teammates.get(name), r)
        their = views[name].role
        held[name] = their if _settled(r.stamp_s, views[name].role_since_s, config) else None
    assignment = optimal_assignment(table, held, config)
    wanted = assignment.get(world.me)
    wanted_since = state.wanted_since_s if wanted is state.wanted else now_s
    due = {r: swap_due(r, wanted_since, fresh, views, config, now_s) for r in FIELD_ROLES}
    role = claim(world.me, state.role, wanted, mine, fresh, state.last_report, config, settled, due)

    target_point = positions[role]
    angle = wrap_angle(me.point.bearing_to(target_point) - me.theta_rad)
    # Defending players keep their position until the new one differs by more than the
    # angle-dependent tolerance (paper 5.1).
    keep = state.committed if role is not Role.ACTIVE and role is state.role else None
    if keep is not None and target_point.distance_to(keep) <= reach_tolerance_m(angle, config):
        target_point = keep
        angle = wrap_angle(me.point.bearing_to(target_point) - me.theta_rad)
    tolerance = config.tolerance_min_m if role is Role.ACTIVE else reach_tolerance_m(angle, config)
    at_target = me.point.distance_to(target_point) <= tolerance
    target = Pose2D(target_point.x_m, target_point.y_m, target_point.bearing_to(ball))
    report = UtilityReport(
        world.me,
        {r.value: u for r, u in mine.items()},
        role.value,
        (wanted or role).value,
        now_s,
    )
    decision = Decision(
        role, wanted or role, target, at_target, positions, mine, assignment, report
    )
    new_state = CoordinationState(
        robot=state.robot,
        goalkeeper=False,
        role=role,
        role_since_s=state.role_since_s if role is state.role else now_s,
        committed=target_point,
        last_ball=ball,
        last_report=report,
        wanted=wanted,
        wanted_since_s=wanted_since,
        teammates=views,
        positions=positions,
    )
    return decision, new_state
