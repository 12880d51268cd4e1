"""An extended behaviour network (Dorer, IJCAI 1999; the mechanics of his kdo.ebn library, as
the soccer reference 5.2 reads them), as values and one pure spreading step.

- Propositions are fuzzy truth values in [0, 1]; a Literal is a proposition or its negation.
- A goal has a condition, an importance and a relevance (a literal, or always relevant):
  its activation is importance * relevance.
- A competence module (a skill) has preconditions (executability = the product of their
  truths), effects (a literal with a probability) and the resources it uses.
- Per goal, a module takes the one contribution of the largest magnitude (goal tracking) of:
  gamma * a_g * p for an effect achieving the goal's condition, -delta * a_g * p for one
  undoing it; gamma * (1 - truth(q)) * A_j,g * p for making true a precondition q of module
  j (a successor link), -delta * truth(q) * A_j,g * p for making it false (a conflictor).
- A_k,g(t) = beta * A_k,g(t-1) + that contribution; A_k = sum over the goals.
- A module's utility is executability * activation. Per decision, up to `rounds` rounds of
  spreading: the best module whose utility is at least `min_utility` and the resource's
  threshold (theta, lowered by theta_reduction each round) wins the resource.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from csfd.behaviour.params import NetworkParams
from csfd.model.skill import SkillName

Propositions = Mapping[str, float]


@dataclass(frozen=True, slots=True)
class Literal:
    prop: str
    negated: bool = False

    def truth(self, props: Propositions) -> float:
        t = props[self.prop]
        return 1.0 - t if self.negated else t


def pos(prop: str) -> Literal:
    return Literal(prop)


def neg(prop: str) -> Literal:
    return Literal(prop, negated=True)


@dataclass(frozen=True, slots=True)
class Effect:
    literal: Literal
    probability: float


@dataclass(frozen=True, slots=True)
class NetGoal:
    name: str
    condition: Literal
    importance: float
    relevance: Literal | None = None

    def activation(self, props: Propositions) -> float:
        r = 1.0 if self.relevance is None else self.relevance.truth(props)
        return self.importance * r


@dataclass(frozen=True, slots=True)
class Module:
    skill: SkillName
    preconditions: tuple[Literal, ...]
    effects: tuple[Effect, ...]
    resources: tuple[str, ...] = ("drive",)

    def executability(self, props: Propositions) -> float:
        e = 1.0
        for q in self.preconditions:
            e *= q.truth(props)
        return e


@dataclass(frozen=True, slots=True)
class Network:
    goals: tuple[NetGoal, ...]
    modules: tuple[Module, ...]

    def __post_init__(self) -> None:
        names = [m.skill for m in self.modules]
        if len(set(names)) != len(names):
            raise ValueError("a network's modules must be distinct skills")


# Per module (in the network's order), its activation per goal (in the network's order).
Activations = tuple[tuple[float, ...], ...]


def zero_activations(net: Network) -> Activations:
    return tuple(tuple(0.0 for _ in net.goals) for _ in net.modules)


def _same_effect(effect: Literal, target: Literal) -> bool | None:
    """True if `effect` makes `target` true, False if it makes it false, None if unrelated."""
    if effect.prop != target.prop:
        return None
    return effect.negated == target.negated


def spread(
    net: Network, props: Propositions, previous: Activations, params: NetworkParams
) -> Activations:
    """One spreading step: the new activation of every module for every goal."""
    out: list[tuple[float, ...]] = []
    for k, module in enumerate(net.modules):
        per_goal: list[float] = []
        for g, goal in enumerate(net.goals):
            a_g = goal.activation(props)
            best = 0.0
            for effect in module.effects:
                p = effect.probability
                achieves = _same_effect(effect.literal, goal.condition)
                if achieves is True:
                    best = _larger(best, params.gamma * a_g * p)
                elif achieves is False:
                    best = _larger(best, -params.delta * a_g * p)
                for j, other in enumerate(net.modules):
                    if j == k:
                        continue
                    a_jg = max(previous[j][g], 0.0)
                    for q in other.preconditions:
                        makes = _same_effect(effect.literal, q)
                        if makes is True:
                            best = _larger(best, params.gamma * (1.0 - q.truth(props)) * a_jg * p)
                        elif makes is False:
                            best = _larger(best, -params.delta * q.truth(props) * a_jg * p)
            per_goal.append(params.beta * previous[k][g] + best)
        out.append(tuple(per_goal))
    return tuple(out)


def _larger(a: float, b: float) -> float:
    return b if abs(b) > abs(a) else a


@dataclass(frozen=True, slots=True)
class Decision:
    """The module that won the drive resource (None: no module qualified), every module's
    activation and executability, and the activations to carry to the next cycle."""

    winner: int | None
    activation: tuple[float, ...]
    executability: tuple[float, ...]
    state: Activations


def decide(
    net: Network,
    props: Propositions,
    previous: Activations,
    params: NetworkParams,
    excluded: frozenset[SkillName] = frozenset(),
) -> Decision:
    """Spread and select, lowering the threshold each round, for at most `rounds` rounds.
    Modules whose skill is `excluded` (given up on for now) are not executable."""
    executability = tuple(
        0.0 if m.skill in excluded else m.executability(props) for m in net.modules
    )
    state = previous
    winner: int | None = None
    for r in range(params.rounds):
        state = spread(net, props, state, params)
        threshold = max(params.theta - r * params.theta_reduction, params.min_utility)
        utility = [executability[k] * sum(state[k]) for k in range(len(net.modules))]
        best = max(range(len(utility)), key=lambda k: utility[k], default=None)
        if best is not None and utility[best] >= threshold:
            winner = best
            break
    activation = tuple(sum(a) for a in state)
    return Decision(winner, activation, executability, state)
