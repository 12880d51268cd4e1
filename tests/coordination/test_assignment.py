"""Role assignment: the optimum, the claim rule, hysteresis, and robustness (paper 5.2)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from csfd.coordination.assignment import (
    CoordinationState,
    UtilityReport,
    decide,
    fresh_reports,
    may_take,
    optimal_assignment,
)
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.positions import reach_tolerance_m
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import FIELD_ROLES, Role
from tests.coordination.team import PERIOD_S, Team, unique, world

NAMES = ("alpha", "bravo", "charlie")
# The team-over-time properties run hundreds of decide() calls per example: shrinking a
# failure would take minutes, so they report the failing example as generated.
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)
# Examples per team-over-time property (each runs 60-100 cycles of three robots, ~0.2 s).
TEAM_EXAMPLES = 40
utilities = st.floats(-20.0, 0.0, allow_nan=False)


def report(
    robot: str,
    held: Role | None,
    wanted: Role | None,
    stamp_s: float = 0.0,
    values: tuple[float, float, float] = (-1.0, -2.0, -3.0),
) -> UtilityReport:
    return UtilityReport(
        robot,
        {r.value: v for r, v in zip(FIELD_ROLES, values, strict=True)},
        None if held is None else held.value,
        None if wanted is None else wanted.value,
        stamp_s,
    )


# --- the optimum ---------------------------------------------------------------------------


def utility_table(rows: list[tuple[float, float, float]]) -> dict[str, dict[Role, float]]:
    """{robot of NAMES: {field role: utility}}, one row per robot."""
    return {n: dict(zip(FIELD_ROLES, row, strict=True)) for n, row in zip(NAMES, rows, strict=True)}


@given(st.lists(st.tuples(utilities, utilities, utilities), min_size=3, max_size=3))
def test_assignment_maximises_the_summed_utility(
    cfg: CoordinationConfig, rows: list[tuple[float, float, float]]
) -> None:
    table = utility_table(rows)
    got = optimal_assignment(table, {}, cfg)
    assert sorted(got.values()) == sorted(FIELD_ROLES)
    total = sum(table[n][r] for n, r in got.items())
    matrix = np.array(rows)
    i, j = linear_sum_assignment(matrix, maximize=True)
    assert math.isclose(total, float(matrix[i, j].sum()), rel_tol=1e-12, abs_tol=1e-12)


@given(st.lists(st.tuples(utilities, utilities, utilities), min_size=3, max_size=3))
def test_assignment_is_the_same_on_every_robot(
    cfg: CoordinationConfig, rows: list[tuple[float, float, float]]
) -> None:
    table = utility_table(rows)
    reordered = dict(reversed(list(table.items())))
    assert optimal_assignment(table, {}, cfg) == optimal_assignment(reordered, {}, cfg)


def test_fewer_players_fill_the_roles_by_priority(cfg: CoordinationConfig) -> None:
    table = {"alpha": {Role.ACTIVE: -5.0, Role.STRATEGIC: -1.0, Role.SUPPORT: -0.1}}
    assert optimal_assignment(table, {}, cfg) == {"alpha": cfg.role_priority[0]}
    table["bravo"] = {Role.ACTIVE: -1.0, Role.STRATEGIC: -5.0, Role.SUPPORT: -0.1}
    got = optimal_assignment(table, {}, cfg)
    assert sorted(got.values()) == sorted(cfg.role_priority[:2])


def test_hysteresis_keeps_a_role_until_clearly_worse(cfg: CoordinationConfig) -> None:
    held = {"alpha": Role.ACTIVE, "bravo": Role.STRATEGIC}

    def table(bravo_active: float) -> dict[str, dict[Role, float]]:
        return {
            "alpha": {Role.ACTIVE: -4.0, Role.STRATEGIC: -1.0, Role.SUPPORT: -9.0},
            "bravo": {Role.ACTIVE: bravo_active, Role.STRATEGIC: -1.0, Role.SUPPORT: -9.0},
        }

    # The swap pays off once bravo's active utility beats the hysteresis-raised sum.
    from csfd.coordination.utility import with_hysteresis

    threshold = with_hysteresis(-4.0, cfg) + with_hysteresis(-1.0, cfg) + 1.0
    assert threshold > -4.0 + 0.5
    # Better, but not clearly better: alpha keeps active ...
    assert optimal_assignment(table(threshold - 0.1), held, cfg)["alpha"] is Role.ACTIVE
    # ... which without the hysteresis it would give up.
    assert optimal_assignment(table(threshold - 0.1), {}, cfg)["bravo"] is Role.ACTIVE
    # Clearly better: bravo gets it.
    assert optimal_assignment(table(threshold + 0.1), held, cfg)["bravo"] is Role.ACTIVE


# --- the claim rule ------------------------------------------------------------------------


def test_a_free_role_may_be_taken(cfg: CoordinationConfig) -> None:
    fresh = {"bravo": report("bravo", Role.STRATEGIC, Role.STRATEGIC)}
    assert may_take(Role.ACTIVE, Role.SUPPORT, fresh)


def test_a_pursued_role_may_not_be_taken(cfg: CoordinationConfig) -> None:
    fresh = {"bravo": report("bravo", Role.ACTIVE, Role.ACTIVE)}
    assert not may_take(Role.ACTIVE, Role.SUPPORT, fresh)


def test_no_wanted_role_means_keep_the_held_one(cfg: CoordinationConfig) -> None:
    fresh = {"bravo": report("bravo", Role.ACTIVE, None)}
    assert not may_take(Role.ACTIVE, Role.SUPPORT, fresh)


def test_a_role_whose_pursuer_wants_to_change_may_be_taken(cfg: CoordinationConfig) -> None:
    # bravo wants our role: a swap.
    fresh = {"bravo": report("bravo", Role.ACTIVE, Role.SUPPORT)}
    assert may_take(Role.ACTIVE, Role.SUPPORT, fresh)
    # bravo wants a role charlie keeps: bravo cannot leave, so neither can we take its role.
    fresh["charlie"] = report("charlie", Role.STRATEGIC, Role.STRATEGIC)
    fresh["bravo"] = report("bravo", Role.ACTIVE, Role.STRATEGIC)
    assert not may_take(Role.ACTIVE, Role.SUPPORT, fresh)
    # A rotation of three: charlie wants to leave too.
    fresh["charlie"] = report("charlie", Role.STRATEGIC, Role.SUPPORT)
    assert may_take(Role.ACTIVE, Role.SUPPORT, fresh)


def test_decide_waits_for_the_pursuer_to_release(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    # alpha is next to the ball and would be the better active player, but bravo pursues
    # active and wants to keep it: alpha keeps its role and announces what it wants.
    poses = {
        "alpha": Pose2D(-1.5, 0.0, math.pi),
        "bravo": Pose2D(3.0, 2.0, 0.0),
        "charlie": Pose2D(-3.0, 0.0, 0.0),
    }
    ball = Point(-2.0, 0.0)
    state = dataclasses.replace(
        CoordinationState.initial("alpha", False), role=Role.SUPPORT, role_since_s=-10.0
    )
    reports = {
        "bravo": report("bravo", Role.ACTIVE, Role.ACTIVE, 0.0, (-0.1, -9.0, -9.0)),
        "charlie": report("charlie", Role.STRATEGIC, Role.STRATEGIC, 0.0, (-9.0, -0.1, -9.0)),
    }
    d, _ = decide(world("alpha", poses, ball, 0.1), reports, state, cfg, fg, 0.1)
    assert d.role is Role.SUPPORT
    # Now bravo would do better at support and alpha at active: alpha wants active, but
    # bravo's report (not yet updated) still wants to keep it.
    reports["bravo"] = report("bravo", Role.ACTIVE, Role.ACTIVE, 0.1, (-9.0, -9.0, -1.0))
    d, state = decide(world("alpha", poses, ball, 0.2), reports, state, cfg, fg, 0.2)
    assert d.wanted is Role.ACTIVE
    assert d.role is Role.SUPPORT
    assert d.report.role_wanted == "active"
    assert d.report.role_held == "support"
    # Once bravo signals that it wants to change (to alpha's role, from its report of
    # t = 0.3 on), alpha takes active: not at once, but swap_delay_s after the later of the
    # two wishes, when bravo (which computes the same moment) changes too.
    due_s = 0.3 + cfg.swap_delay_s
    t = 0.3
    while t < due_s + 0.25:
        reports["bravo"] = report("bravo", Role.ACTIVE, Role.SUPPORT, t, (-9.0, -9.0, -1.0))
        d, state = decide(world("alpha", poses, ball, t), reports, state, cfg, fg, t)
        assert (d.role is Role.ACTIVE) == (t >= due_s - 1e-9), t
        t = round(t + 0.1, 9)


def test_stale_malformed_and_foreign_reports_are_ignored(cfg: CoordinationConfig) -> None:
    now = 10.0
    good = report("bravo", Role.ACTIVE, Role.ACTIVE, now - 0.1)
    reports = {
        "bravo": good,
        "charlie": report("charlie", Role.SUPPORT, Role.SUPPORT, now - cfg.report_timeout_s - 0.01),
        "delta": UtilityReport(
            "delta", {"active": math.nan, "strategic": 0, "support": 0}, None, None, now
        ),
        "echo": UtilityReport("echo", {"active": -1.0}, None, None, now),
        "foxtrot": report("golf", Role.SUPPORT, Role.SUPPORT, now),
        "goalie": UtilityReport("goalie", {}, "goalkeeper", "goalkeeper", now),
        "alpha": report("alpha", Role.SUPPORT, Role.SUPPORT, now),
        "hotel": report("hotel", Role.SUPPORT, Role.SUPPORT, now + cfg.report_timeout_s + 0.01),
    }
    assert fresh_reports(reports, "alpha", cfg, now) == {"bravo": good}


def test_goalkeeper_keeps_its_role(cfg: CoordinationConfig, fg: FieldGeometry) -> None:
    state = CoordinationState.initial("goalie", True)
    poses = {"goalie": Pose2D(-4.2, 0.0, 0.0), "alpha": Pose2D(-4.0, 0.5, 0.0)}
    reports = {"alpha": report("alpha", None, Role.ACTIVE, 0.0)}
    d, state = decide(world("goalie", poses, Point(-4.0, 0.4)), reports, state, cfg, fg, 0.0)
    assert d.role is Role.GOALKEEPER
    assert state.role is Role.GOALKEEPER
    assert d.report.role_held == "goalkeeper"
    assert d.report.utilities == {}


def test_decision_faces_the_ball_and_reports_raw_utilities(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    poses = {"alpha": Pose2D(-1.0, 0.0, 0.0)}
    ball = Point(0.5, 1.0)
    d, state = decide(
        world("alpha", poses, ball), {}, CoordinationState.initial("alpha", False), cfg, fg, 0.0
    )
    assert d.role is Role.ACTIVE  # alone on the field
    assert math.isclose(d.target.theta_rad, d.target.point.bearing_to(ball))
    assert d.report.utilities == {r.value: v for r, v in d.utilities.items()}
    assert state.role is Role.ACTIVE
    assert state.last_ball == ball
    # Without a ball in the world model, the last one seen is used.
    d2, _ = decide(world("alpha", poses, None, 0.1), {}, state, cfg, fg, 0.1)
    d3, _ = decide(world("alpha", poses, ball, 0.1), {}, state, cfg, fg, 0.1)
    assert d2.positions == d3.positions


def test_defending_position_kept_within_the_angle_dependent_tolerance(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    poses = {"alpha": Pose2D(-2.0, 1.5, 0.0)}
    ball = Point(0.0, 0.0)
    state0 = dataclasses.replace(
        CoordinationState.initial("alpha", False), role=Role.ACTIVE, role_since_s=-10.0
    )
    reports = {
        "bravo": report("bravo", Role.ACTIVE, Role.ACTIVE, 0.0, (0.0, -9.0, -9.0)),
        "charlie": report("charlie", Role.SUPPORT, Role.SUPPORT, 0.0, (-9.0, -9.0, 0.0)),
    }
    state1 = dataclasses.replace(state0, role=Role.STRATEGIC)
    d, _ = decide(world("alpha", poses, ball, 0.05), reports, state1, cfg, fg, 0.05)
    assert d.role is Role.STRATEGIC
    raw = d.positions[Role.STRATEGIC]
    near = Point(raw.x_m + 0.25, raw.y_m)
    here = poses["alpha"].point
    to_raw = here.bearing_to(raw)
    committed = dataclasses.replace(state1, committed=near)
    # Facing away from the new position: a 0.25 m change is within the tolerance.
    away = {"alpha": Pose2D(here.x_m, here.y_m, to_raw + math.pi)}
    d_away, _ = decide(world("alpha", away, ball, 0.1), reports, committed, cfg, fg, 0.1)
    assert d_away.positions[Role.STRATEGIC] == raw
    assert d_away.target.point == near
    # Heading straight at it: the tolerance is small, so the robot takes the new position.
    towards = {"alpha": Pose2D(here.x_m, here.y_m, to_raw)}
    d_towards, _ = decide(world("alpha", towards, ball, 0.1), reports, committed, cfg, fg, 0.1)
    assert d_towards.target.point == raw
    assert reach_tolerance_m(0.0, cfg) < 0.25 < reach_tolerance_m(math.pi, cfg)


# --- the team over time --------------------------------------------------------------------

coords = st.tuples(st.floats(-4.0, 4.0), st.floats(-2.2, 2.2))
headings = st.floats(-math.pi, math.pi)
# The three field players stand at distinct points of a lattice over the field, each moved a
# little: apart by at least LATTICE_M - 2 * JITTER_M = 0.51 m (0.5 m is contact between two
# robots) by construction, so no draw is rejected.
LATTICE_M = 0.55
JITTER_M = 0.02
LATTICE_COLUMNS = 15  # x = -3.85 ... 3.85 m
LATTICE_ROWS = 9  # y = -2.2 ... 2.2 m
jitters = st.floats(-JITTER_M, JITTER_M)


@st.composite
def three_apart(draw: st.DrawFn) -> list[Pose2D]:
    free = list(range(LATTICE_COLUMNS * LATTICE_ROWS))
    placed = []
    for _ in range(3):
        column, row = divmod(free.pop(draw(st.integers(0, len(free) - 1))), LATTICE_ROWS)
        x_m = LATTICE_M * (column - (LATTICE_COLUMNS - 1) / 2) + draw(jitters)
        y_m = LATTICE_M * (row - (LATTICE_ROWS - 1) / 2) + draw(jitters)
        placed.append(Pose2D(x_m, y_m, draw(headings)))
    return placed


poses = three_apart()
balls = coords.map(lambda c: Point(*c))


def team(
    cfg: CoordinationConfig, fg: FieldGeometry, ps: list[Pose2D], ball: Point, **kw: object
) -> Team:
    return Team(cfg, fg, dict(zip(NAMES, ps, strict=True)), ball, **kw)  # type: ignore[arg-type]


@settings(phases=NO_SHRINK, max_examples=TEAM_EXAMPLES)
@given(ps=poses, ball=balls)
def test_consistent_world_models_converge_to_unique_roles(
    cfg: CoordinationConfig, fg: FieldGeometry, ps: list[Pose2D], ball: Point
) -> None:
    t = team(cfg, fg, ps, ball)
    history = t.run(20)
    assert unique(history[-1])
    # Converged: it stays so.
    assert all(h == history[-1] for h in t.run(10))
    # Every robot's computed optimum agrees with the roles held.
    for d in t.decisions.values():
        assert d.wanted is d.role


@settings(phases=NO_SHRINK, max_examples=TEAM_EXAMPLES)
@given(ps=poses, ball=balls, seed=st.integers(0, 10_000))
def test_small_noise_does_not_make_roles_oscillate(
    cfg: CoordinationConfig, fg: FieldGeometry, ps: list[Pose2D], ball: Point, seed: int
) -> None:
    t = team(cfg, fg, ps, ball, noise_m=0.02, seed=seed)
    t.run(20)
    later = t.run(50)
    assert unique(later[-1])
    # Noise may tip a near-tie once; the hysteresis then holds the new assignment, so no
    # robot ever goes back to a role it left.
    for name in NAMES:
        runs = [k for k, _ in itertools.groupby(h[name] for h in later)]
        assert len(runs) == len(set(runs)), f"{name} went back and forth: {runs}"
        assert len(runs) <= 2


@pytest.mark.xfail(
    strict=True,
    reason="known defect: under 2 cm of noise a swap near a tie can flicker (bravo "
    "support -> active -> support -> active around 2.9-3.1 s): one robot moves at the swap "
    "moment while its partner's wish flips back for a cycle, and the double-role rule then "
    "sends the first one back; found by hypothesis, not fixed yet",
)
def test_known_swap_flicker_under_noise(cfg: CoordinationConfig, fg: FieldGeometry) -> None:
    ps = [
        Pose2D(-1.6493024147727524, -1.0964622719647743, 1.303188516071513),
        Pose2D(-1.6597946103704206, -0.018097628963020567, 1.788983913401113),
        Pose2D(0.5397538918530502, -0.01597555226539157, -3.374475110809075e-53),
    ]
    t = team(cfg, fg, ps, Point(1.8600832682105954, 1.2713373521936004), noise_m=0.02, seed=156)
    t.run(20)
    later = t.run(50)
    for name in NAMES:
        runs = [k for k, _ in itertools.groupby(h[name] for h in later)]
        assert len(runs) == len(set(runs)), f"{name} went back and forth: {runs}"


def test_without_hysteresis_noise_makes_roles_oscillate(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    # Two robots at mirror positions: equal utilities, so noise decides every cycle.
    ps = [Pose2D(-1.0, 1.0, 0.0), Pose2D(-1.0, -1.0, 0.0), Pose2D(-3.5, 0.0, 0.0)]
    ball = Point(0.0, 0.0)
    # No hysteresis, no persistence, no debouncing of changes: ART with the claim rule.
    plain = dataclasses.replace(
        cfg,
        hysteresis_factor=1.0,
        hysteresis_bonus_s=0.0,
        persistence_gain=0.0,
        swap_delay_s=0.0,
        min_role_time_s=0.0,
    )
    changes = {}
    for name, c in (("plain", plain), ("hysteresis", cfg)):
        t = team(c, fg, ps, ball, noise_m=0.05, seed=3)
        t.run(20)
        hist = t.run(200)
        changes[name] = sum(1 for a, b in itertools.pairwise(hist) if a != b)
    assert changes["hysteresis"] == 0
    assert changes["plain"] > 5


@settings(phases=NO_SHRINK, max_examples=TEAM_EXAMPLES)
@given(ps=poses, ball=balls, lost=st.sampled_from(NAMES))
def test_a_lost_teammates_role_is_taken_within_a_second(
    cfg: CoordinationConfig, fg: FieldGeometry, ps: list[Pose2D], ball: Point, lost: str
) -> None:
    t = team(cfg, fg, ps, ball)
    held = t.run(20)[-1]
    assert unique(held)
    role = held[lost]
    t.drop(lost)
    needed = cfg.role_priority[:2]
    taken_after = None
    for k in range(1, 31):
        roles = t.step()
        if taken_after is None and (role not in needed or role in roles.values()):
            taken_after = k * PERIOD_S
    assert taken_after is not None
    assert taken_after <= 1.0 + 1e-9
    # The two left hold the first two roles of the priority list.
    assert unique(roles, needed)


@settings(phases=NO_SHRINK, max_examples=TEAM_EXAMPLES)
@given(ps=poses, ball=balls, lost=st.sampled_from(NAMES))
def test_a_teammate_coming_back_gets_a_role_and_roles_stay_unique(
    cfg: CoordinationConfig, fg: FieldGeometry, ps: list[Pose2D], ball: Point, lost: str
) -> None:
    t = team(cfg, fg, ps, ball)
    t.run(20)
    t.drop(lost)
    t.run(20)
    t.restore(lost)
    hist = t.run(30)
    assert unique(hist[-1])
    assert all(h == hist[-1] for h in t.run(10))


# Three robots starting together from scratch, with two cycles of delay and 20 % loss,
# settle on unique roles within this long: measured over 300 random draws (positions,
# ball, loss pattern), median 0.4 s, p99 1.2 s, max 1.5 s. (A real daemon also waits to hear
# its team before it claims a role: csfd.team.)
SETTLE_UNDER_LOSS_S = 2.5


@settings(phases=NO_SHRINK, max_examples=TEAM_EXAMPLES)
@given(ps=poses, ball=balls, seed=st.integers(0, 10_000))
# Found by hypothesis: a start from scratch whose loss pattern kept two robots on one role
# until 1.8 s (each had just changed, and a change holds for min_role_time_s).
@example(
    ps=[Pose2D(3.2, 0.7664, 1.6408), Pose2D(4.72e-29, 1.2285, -1.6051),
        Pose2D(0.8272, -0.2797, -1.7738)],
    ball=Point(-3.9025, -0.7950), seed=527,
)  # fmt: skip
def test_delayed_and_lost_messages_still_give_unique_roles(
    cfg: CoordinationConfig, fg: FieldGeometry, ps: list[Pose2D], ball: Point, seed: int
) -> None:
    # Two cycles of delay and 20 % loss. The team first settles on unique roles; after that,
    # now and then a teammate's reports are missing for longer than report_timeout_s, it
    # counts as lost, and a role is doubled for a moment.
    t = team(cfg, fg, ps, ball, delay_ticks=2, loss=0.2, seed=seed)
    hist = t.run(60)
    settled = next((k for k, h in enumerate(hist) if unique(h)), None)
    assert settled is not None
    assert settled * PERIOD_S <= SETTLE_UNDER_LOSS_S
    episodes = [
        len(list(g)) for bad, g in itertools.groupby(not unique(h) for h in hist[settled:]) if bad
    ]
    assert all(n * PERIOD_S <= 0.6 + 1e-9 for n in episodes), episodes
    assert any(unique(h) for h in hist[-7:])


@settings(phases=NO_SHRINK, max_examples=TEAM_EXAMPLES)
@given(
    ps=poses,
    ball=balls,
    offsets=st.lists(coords.map(lambda c: Point(c[0] / 10, c[1] / 5)), min_size=3, max_size=3),
)
def test_disagreeing_world_models_still_give_unique_roles(
    cfg: CoordinationConfig, fg: FieldGeometry, ps: list[Pose2D], ball: Point, offsets: list[Point]
) -> None:
    # Each robot sees the ball up to 0.4 m away from where the others see it.
    t = team(cfg, fg, ps, ball, ball_offset_m=dict(zip(NAMES, offsets, strict=True)))
    hist = t.run(40)
    assert unique(hist[-1])
    assert all(h == hist[-1] for h in t.run(10))


@settings(phases=NO_SHRINK, max_examples=TEAM_EXAMPLES)
@given(ps=poses, ball=balls, moved=balls)
def test_a_swap_happens_on_both_robots_in_the_same_cycle(
    cfg: CoordinationConfig,
    fg: FieldGeometry,
    ps: list[Pose2D],
    ball: Point,
    moved: Point,
) -> None:
    # Exact world models, no loss: when the ball moves, every robot's wish changes in the
    # same cycle, so the swap moment is the same for all and no role is ever doubled.
    t = team(cfg, fg, ps, ball)
    before = t.run(20)[-1]
    assert unique(before)
    t.ball = moved
    after = t.run(30)
    assert all(unique(h) for h in after)


def test_a_swap_from_wing_to_wing_is_never_half_done(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ps = [Pose2D(-2.0, 1.8, 0.0), Pose2D(2.0, -1.8, 0.0), Pose2D(-3.0, 0.0, 0.0)]
    t = team(cfg, fg, ps, Point(-2.5, 1.5))
    before = t.run(20)[-1]
    assert before["bravo"] is not Role.ACTIVE  # far from the ball on the other wing
    t.ball = Point(2.5, -1.5)
    after = t.run(30)
    assert after[-1]["bravo"] is Role.ACTIVE
    assert all(unique(h) for h in after)
