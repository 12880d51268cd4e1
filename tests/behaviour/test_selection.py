"""The action selection's choice per role in named situations (WorldModel values by hand),
and what the choice carries for the status."""

from __future__ import annotations

import math

import pytest

from csfd.behaviour.selection import SelectionState, step
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import MotionKind, SkillName
from csfd.model.world import WorldModel
from tests.behaviour.world_models import BR, CONFIG, CTX, FIELD, NOW_S, R, held, world

S = SkillName
HL, HW = FIELD.half_length_m, FIELD.half_width_m
NOWHERE = Pose2D(0.0, 0.0, 0.0)


def choose(
    wm: WorldModel, role: Role = Role.ACTIVE, target: Pose2D = NOWHERE, cycles: int = 3
) -> SkillName:
    """The skill chosen after `cycles` cycles in the same situation (haveBall needs two)."""
    state = SelectionState()
    skill = None
    for i in range(cycles):
        choice, state = step(wm, role, target, CTX, CONFIG, state, NOW_S + 0.1 * i)
        skill = choice.skill
    assert skill is not None
    return skill


def test_active_the_ball_unknown_searches() -> None:
    assert choose(world(Pose2D(0.0, 0.0, 0.0))) is S.SEARCH_BALL
    # A ball last seen 3 s ago is as good as unknown.
    assert choose(world(Pose2D(0.0, 0.0, 0.0), Point(1.0, 0.0), ball_age_s=3.0)) is S.SEARCH_BALL


def test_active_a_ball_far_away_is_approached_from_behind() -> None:
    assert choose(world(Pose2D(-2.0, 1.0, 0.0), Point(1.0, 0.0))) is S.GO_TO_BALL


def test_active_in_front_of_the_ball_goes_round_it_not_at_it() -> None:
    # Near the ball but on its goal side: not ready to grasp.
    assert choose(world(Pose2D(1.8, 0.0, math.pi), Point(1.0, 0.0))) is S.GO_TO_BALL


def test_active_at_the_pre_grasp_point_gets_the_ball() -> None:
    ball = Point(1.0, 0.0)
    at = Pose2D(ball.x_m - CONFIG.skills.behind_m, 0.0, 0.0)
    assert choose(world(at, ball)) is S.GET_BALL


def test_active_with_the_ball_far_from_the_goal_dribbles() -> None:
    pose = Pose2D(-2.0, 0.0, 0.0)
    assert choose(world(pose, held(pose))) is S.DRIBBLE


def test_active_with_the_ball_in_range_and_aimed_shoots() -> None:
    pose = Pose2D(HL - 3.0, -0.4, 0.0)
    wm = world(pose, held(pose))
    assert choose(wm) is S.SHOOT_GOAL


def test_active_with_the_ball_in_range_not_aimed_turns_with_it() -> None:
    pose = Pose2D(HL - 3.0, 0.0, 1.2)
    assert choose(world(pose, held(pose))) is S.TURN_BALL


def test_active_with_the_ball_at_the_wall_turns_away() -> None:
    pose = Pose2D(0.0, HW - 0.55, math.pi / 2)
    assert choose(world(pose, held(pose))) is S.TURN_AWAY_BALL


def test_active_pressed_with_a_free_teammate_the_pass_loses_to_the_shot_it_prevents() -> None:
    # Dorer's mechanics with the reference's network: ShootToPos makes haveBall false, a
    # precondition of ShootGoal, so ShootGoal's activation inhibits it (a conflictor link),
    # and its own Score effect is small (0.15): Dribble, fed by ShootGoal as its successor,
    # stays far ahead. Pinned here (see docs/skills.md): the pass needs a network change.
    pose = Pose2D(-1.0, 1.0, 0.0)
    mate = ("mate", Pose2D(1.5, -1.0, 0.0), Role.SUPPORT)
    opponent = Point(-1.0, 1.6)  # close beside, not in the way
    wm = world(pose, held(pose), opponents=(opponent,), mates=(mate,))
    state = SelectionState()
    for i in range(5):
        choice, state = step(wm, Role.ACTIVE, NOWHERE, CTX, CONFIG, state, NOW_S + 0.1 * i)
    assert choice.skill is S.DRIBBLE
    activation = dict(choice.activations)
    assert activation[S.SHOOT_TO_POS] < activation[S.DRIBBLE] / 2.0


def test_active_not_localized_never_kicks() -> None:
    pose = Pose2D(HL - 3.0, -0.4, 0.0)
    wm = world(pose, held(pose), sigma_theta_rad=0.3)
    state = SelectionState()
    for i in range(10):
        choice, state = step(wm, Role.ACTIVE, NOWHERE, CTX, CONFIG, state, NOW_S + 0.1 * i)
        assert choice.skill not in {S.SHOOT_GOAL, S.SHOOT_TO_POS}
        assert not choice.output.command.kick


def test_strategic_goes_to_its_place_and_watches_the_ball_there() -> None:
    target = Pose2D(-3.0, 0.5, 0.0)
    assert choose(world(Pose2D(-1.0, 0.0, 0.0), Point(2.0, 0.0)), Role.STRATEGIC, target) is (
        S.GO_TO_POS
    )
    there = world(Pose2D(-3.0, 0.5, math.pi), Point(2.0, 0.0))
    assert choose(there, Role.STRATEGIC, target) is S.OBSERVE_BALL


def test_strategic_clears_a_near_ball_in_our_half_while_the_active_player_is_far() -> None:
    target = Pose2D(-3.0, 0.0, 0.0)
    pose = Pose2D(-3.0, 0.5, 0.0)
    ball = Point(-2.3, 0.8)
    far_active = ("mate", Pose2D(1.0, 0.0, 0.0), Role.ACTIVE)
    wm = world(pose, ball, mates=(far_active,))
    assert choose(wm, Role.STRATEGIC, target) in {S.GO_TO_BALL, S.GET_BALL}
    # The active player is near it: the strategic player keeps its place.
    near_active = ("mate", Pose2D(-2.0, 1.2, 0.0), Role.ACTIVE)
    wm = world(pose, ball, mates=(near_active,))
    assert choose(wm, Role.STRATEGIC, target) in {S.GO_TO_POS, S.OBSERVE_BALL}
    # With the ball: clear it.
    assert choose(world(pose, held(pose), mates=(far_active,)), Role.STRATEGIC, target) is (
        S.SHOOT_TO_POS
    )


@pytest.mark.parametrize("role", [Role.SUPPORT, Role.STRATEGIC])
def test_support_and_strategic_never_take_ball_skills_in_the_opponent_half(role: Role) -> None:
    pose = Pose2D(1.0, 0.0, 0.0)
    for ball in (Point(1.5, 0.0), Point(1.0, 1.0), Point(3.0, 0.0)):
        skill = choose(world(pose, ball), role, Pose2D(1.0, 1.0, 0.0))
        assert skill in {S.GO_TO_POS, S.OBSERVE_BALL, S.SEARCH_BALL}


def test_support_without_a_ball_searches() -> None:
    assert choose(world(Pose2D(1.0, 1.0, 0.0)), Role.SUPPORT, Pose2D(1.0, 1.0, 0.0)) is (
        S.SEARCH_BALL
    )


def test_the_goalkeeper_runs_its_controller() -> None:
    wm = world(Pose2D(-HL + 0.35, 0.0, math.pi / 2), Point(0.0, 1.0))
    assert choose(wm, Role.GOALKEEPER) is S.KEEP_GOAL


def test_the_choice_carries_every_module_s_activation_and_the_command() -> None:
    state = SelectionState()
    wm = world(Pose2D(-2.0, 1.0, 0.0), Point(1.0, 0.0))
    choice, state = step(wm, Role.ACTIVE, NOWHERE, CTX, CONFIG, state, NOW_S)
    names = [n for n, _ in choice.activations]
    assert S.SHOOT_GOAL in names
    assert S.GO_TO_BALL in names
    assert dict(choice.activations)[choice.skill] == choice.activation
    assert choice.activation > 0.0
    assert choice.executability == 1.0
    assert choice.output.command.kind is MotionKind.PLAN
    assert choice.output.command.avoid_ball
    assert state.current is S.GO_TO_BALL
    assert state.since_s == NOW_S


def test_a_started_skill_is_kept_for_min_run_s_while_still_executable() -> None:
    ball = Point(1.0, 0.0)
    edge = Pose2D(ball.x_m - CONFIG.skills.behind_m - 0.25, 0.0, 0.0)  # ready to 2/3
    state = SelectionState(role=None)
    far = world(Pose2D(-2.0, 0.0, 0.0), ball)
    choice, state = step(far, Role.ACTIVE, NOWHERE, CTX, CONFIG, state, NOW_S)
    assert choice.skill is S.GO_TO_BALL
    # 0.1 s later the situation favours GetBall a little; GoToBall is still executable.
    choice, state = step(world(edge, ball), Role.ACTIVE, NOWHERE, CTX, CONFIG, state, NOW_S + 0.1)
    assert choice.skill is S.GO_TO_BALL
    # After min_run_s the network's choice counts.
    later = NOW_S + 0.05 + CONFIG.network.min_run_s
    choice, state = step(world(edge, ball), Role.ACTIVE, NOWHERE, CTX, CONFIG, state, later)
    assert choice.skill is S.GET_BALL


def test_a_stuck_ball_skill_is_given_up_for_the_cool_down() -> None:
    # At the pre-grasp point GetBall wins; held there (an opponent in the way, say) it runs
    # past give_up_s, is left for cool_down_s, and may then run again.
    ball = Point(1.0, 0.0)
    wm = world(Pose2D(ball.x_m - CONFIG.skills.behind_m, 0.0, 0.0), ball)
    n = CONFIG.network
    state = SelectionState()
    skills = []
    t = NOW_S
    while t < NOW_S + n.give_up_s + n.cool_down_s + 0.5:
        choice, state = step(wm, Role.ACTIVE, NOWHERE, CTX, CONFIG, state, t)
        skills.append((round(t - NOW_S, 1), choice.skill))
        t += 0.1
    first_other = next(t for t, s in skills if s is not S.GET_BALL)
    assert first_other == pytest.approx(n.give_up_s + 0.1, abs=0.11)
    back = next(t for t, s in skills if t > first_other and s is S.GET_BALL)
    assert back == pytest.approx(first_other + n.cool_down_s, abs=0.11)


def test_get_ball_keeps_at_a_ball_that_drifted_off_the_line_hysteresis() -> None:
    """At the pre-grasp point GetBall starts; closing in, the robot is 45 degrees off the
    line aim -> ball (the ball rolled a little): GoToBall would take over at once, so GetBall
    keeps going (measured in the daemons: runs of 0.2-0.9 s ended so, GoToBall backing off
    to the pre-grasp point each time). Coming to that place fresh, GoToBall is chosen."""
    ball = Point(1.0, 0.0)
    start = Pose2D(ball.x_m - CONFIG.skills.behind_m, 0.0, 0.0)
    state = SelectionState()
    choice, state = step(world(start, ball), Role.ACTIVE, NOWHERE, CTX, CONFIG, state, NOW_S)
    assert choice.skill is S.GET_BALL
    off = math.radians(45.0)
    d = 0.55
    drifted = Pose2D(ball.x_m - d * math.cos(off), -d * math.sin(off), off)
    t = NOW_S + CONFIG.network.min_run_s + 0.1  # past the hold of a started skill
    choice, state = step(world(drifted, ball), Role.ACTIVE, NOWHERE, CTX, CONFIG, state, t)
    assert choice.skill is S.GET_BALL
    assert choose(world(drifted, ball)) is S.GO_TO_BALL


def test_dribble_goes_on_past_a_player_ahead_that_would_turn_a_fresh_decision_away() -> None:
    """wallAhead's hysteresis: a player 0.32 m ahead of the held ball makes a fresh decision
    TurnAwayBall; a running Dribble (whose plan goes round the player) keeps dribbling."""
    pose = Pose2D(-2.0, 0.0, 0.0)
    player = Point(pose.x_m + 0.32 + 2 * R + 3 * BR, 0.0)
    free = world(pose, held(pose))
    pressed = world(pose, held(pose), opponents=(player,))
    assert choose(pressed) is S.TURN_AWAY_BALL
    state = SelectionState()
    t = NOW_S
    for wm in (free, free, free, pressed, pressed):
        choice, state = step(wm, Role.ACTIVE, NOWHERE, CTX, CONFIG, state, t)
        t += CONFIG.network.min_run_s  # past the hold of a started skill each time
    assert choice.skill is S.DRIBBLE


def test_active_before_a_goal_open_only_in_a_narrow_gap_does_not_stand_in_a_failed_shot() -> None:
    # Two players leave a 0.32 m gap seen from the ball, less than ShootGoal's min_gap_m: it
    # would fail every cycle, and the failed shot's command is to stand (found in a static
    # scene: ShootGoal failed "goal covered" for ever; in fast matches 9 of 11 ShootGoal
    # runs of one 300 s match ended so).
    pose = Pose2D(HL - 3.0, 0.0, 0.0)
    wm = world(pose, held(pose), opponents=(Point(HL - 0.35, -0.5), Point(HL - 0.35, 0.5)))
    assert CONFIG.perception.free_goal_view_m(CONFIG.skills.min_gap_m) == 0.0
    state = SelectionState()
    for i in range(6):
        choice, state = step(wm, Role.ACTIVE, NOWHERE, CTX, CONFIG, state, NOW_S + 0.1 * i)
        assert choice.skill is not S.SHOOT_GOAL, choice.output
    assert choice.skill is S.DRIBBLE  # on towards the goal, where the angle opens
    assert choice.output.command.kind is MotionKind.PLAN
