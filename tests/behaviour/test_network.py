"""The extended behaviour network's mechanics (Dorer) and the reference's oracles for the
active player's network (soccer reference 5.3)."""

from __future__ import annotations

import pytest

from csfd.behaviour.network import (
    Effect,
    Module,
    NetGoal,
    Network,
    decide,
    neg,
    pos,
    spread,
    zero_activations,
)
from csfd.behaviour.selection import active_network
from csfd.model.skill import SkillName
from tests.behaviour.world_models import CONFIG

P = CONFIG.network
S = SkillName


def test_a_goal_activates_the_module_that_achieves_it_and_inhibits_the_one_undoing_it() -> None:
    net = Network(
        (NetGoal("G", pos("g"), 0.5),),
        (
            Module(S.GET_BALL, (), (Effect(pos("g"), 0.6),)),
            Module(S.SHOOT_GOAL, (), (Effect(neg("g"), 1.0),)),
        ),
    )
    a = spread(net, {"g": 0.0}, zero_activations(net), P)
    assert a[0][0] == pytest.approx(P.gamma * 0.5 * 0.6)
    assert a[1][0] == pytest.approx(-P.delta * 0.5 * 1.0)
    # Inertia: the next step keeps beta of the last plus the same new contribution.
    b = spread(net, {"g": 0.0}, a, P)
    assert b[0][0] == pytest.approx(P.beta * a[0][0] + P.gamma * 0.5 * 0.6)


def test_activation_spreads_backwards_to_a_successor_by_how_false_its_effect_is() -> None:
    net = Network(
        (NetGoal("G", pos("g"), 1.0),),
        (
            Module(S.SHOOT_GOAL, (pos("q"),), (Effect(pos("g"), 1.0),)),
            Module(S.GET_BALL, (), (Effect(pos("q"), 0.5),)),
        ),
    )
    first = spread(net, {"g": 0.0, "q": 0.25}, zero_activations(net), P)
    assert first[1][0] == 0.0  # nothing to spread yet
    second = spread(net, {"g": 0.0, "q": 0.25}, first, P)
    assert second[1][0] == pytest.approx(P.gamma * (1 - 0.25) * first[0][0] * 0.5)
    # Once q holds, the successor gets nothing from it.
    done = spread(net, {"g": 0.0, "q": 1.0}, first, P)
    assert done[1][0] == 0.0


def test_a_conflictor_that_would_undo_a_true_precondition_is_inhibited() -> None:
    net = Network(
        (NetGoal("G", pos("g"), 1.0),),
        (
            Module(S.SHOOT_GOAL, (pos("q"),), (Effect(pos("g"), 1.0),)),
            Module(S.DRIBBLE, (), (Effect(neg("q"), 0.8),)),
        ),
    )
    first = spread(net, {"g": 0.0, "q": 1.0}, zero_activations(net), P)
    second = spread(net, {"g": 0.0, "q": 1.0}, first, P)
    assert second[1][0] == pytest.approx(-P.delta * 1.0 * first[0][0] * 0.8)


def test_per_goal_only_the_strongest_contribution_counts() -> None:
    net = Network(
        (NetGoal("G", pos("g"), 1.0),),
        (Module(S.GET_BALL, (), (Effect(pos("g"), 0.3), Effect(pos("g"), 0.9))),),
    )
    a = spread(net, {"g": 0.0}, zero_activations(net), P)
    assert a[0][0] == pytest.approx(P.gamma * 0.9)


def test_an_irrelevant_goal_spreads_nothing() -> None:
    net = Network(
        (NetGoal("Find", pos("known"), 0.8, neg("known")),),
        (Module(S.SEARCH_BALL, (), (Effect(pos("known"), 0.6),)),),
    )
    assert spread(net, {"known": 1.0}, zero_activations(net), P)[0][0] == 0.0


def test_modules_must_be_distinct_skills() -> None:
    m = Module(S.GET_BALL, (), ())
    with pytest.raises(ValueError, match="distinct"):
        Network((), (m, m))


# -- the reference's oracles (5.3) on the active player's network --------------------------------

BASE = {
    "ballInOppGoal": 0.0,
    "ballKnown": 1.0,
    "nearBall": 0.0,
    "behindBall": 0.0,
    "readyToGrasp": 0.0,
    "haveBall": 0.0,
    "inShootRange": 0.0,
    "freeGoalView": 0.0,
    "aimed": 0.0,
    "wallAhead": 0.0,
    "oppClose": 0.0,
    "teammateFree": 0.0,
    "locConfident": 1.0,
}
KICKING = {S.SHOOT_GOAL, S.SHOOT_TO_POS}


def winner(props: dict[str, float], cycles: int = 5) -> SkillName | None:
    net = active_network(CONFIG.goals)
    state = zero_activations(net)
    choice = None
    for _ in range(cycles):
        d = decide(net, props, state, P)
        state = d.state
        choice = None if d.winner is None else net.modules[d.winner].skill
    return choice


@pytest.mark.parametrize("ready", [0.0, 0.5, 1.0])
def test_without_the_ball_but_knowing_it_go_to_ball_or_get_ball_wins(ready: float) -> None:
    props = BASE | {"readyToGrasp": ready, "nearBall": ready, "behindBall": 1.0}
    assert winner(props) in {S.GO_TO_BALL, S.GET_BALL}


def test_with_every_shot_precondition_true_shoot_goal_wins_over_dribble() -> None:
    props = BASE | {"haveBall": 1.0, "inShootRange": 1.0, "freeGoalView": 1.0, "aimed": 1.0}
    assert winner(props) is S.SHOOT_GOAL
    # Dribble stays executable a little (the range is fuzzy): still ShootGoal.
    assert winner(props | {"inShootRange": 0.8}) is S.SHOOT_GOAL


@pytest.mark.parametrize("have", [0.0, 1.0])
def test_without_a_confident_localization_no_kicking_module_runs(have: float) -> None:
    props = BASE | {
        "haveBall": have,
        "inShootRange": 1.0,
        "freeGoalView": 1.0,
        "aimed": 1.0,
        "oppClose": 1.0,
        "teammateFree": 1.0,
        "locConfident": 0.0,
    }
    assert winner(props) not in KICKING


def test_an_unknown_ball_is_searched() -> None:
    assert winner(BASE | {"ballKnown": 0.0}) is S.SEARCH_BALL


def test_with_the_ball_at_a_wall_turn_away_ball_wins() -> None:
    assert winner(BASE | {"haveBall": 1.0, "wallAhead": 1.0}) is S.TURN_AWAY_BALL


def test_with_the_ball_far_from_the_goal_dribble_wins() -> None:
    assert winner(BASE | {"haveBall": 1.0}) is S.DRIBBLE
