"""The behaviour stage of one cycle after the coordination: how the robot pursues its Goal.

- `[behaviour] mode = "positioning"` (the baseline): drive to the role's target and face
  the ball (csfd.behaviour.positioning);
- `"skills"`: the role's action selection (csfd.behaviour.selection: the goalkeeper's
  controller, or the role's behaviour network) picks a skill, whose command becomes the
  motion request (the flippers closing on a held ball). Under `--goto` (no role) the robot
  positions.

    request, choice, state = step(goal, world, have_ball, config, field, state, now_s, stall)

`SkillTally` counts each skill's starts and seconds over a run (the match statistics).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from csfd.behaviour import positioning, selection
from csfd.behaviour.params import BehaviourConfig
from csfd.behaviour.selection import SelectionState
from csfd.behaviour.skills import SkillContext
from csfd.behaviour.unstick import StallReading
from csfd.model.control import Goal, MotionRequest
from csfd.model.field import FieldGeometry
from csfd.model.skill import Choice
from csfd.model.world import WorldModel


@dataclass(frozen=True, slots=True)
class Play:
    """What the behaviour stage carries between cycles: positioning's hold, the selection's
    state."""

    hold: positioning.Hold = field(default_factory=positioning.Hold)
    selection: SelectionState = field(default_factory=SelectionState)


def step(
    goal: Goal,
    world: WorldModel,
    have_ball: bool,
    config: BehaviourConfig,
    field_geometry: FieldGeometry,
    state: Play,
    now_s: float,
    stall: StallReading | None = None,
) -> tuple[MotionRequest, Choice | None, Play]:
    """This cycle's motion request, the selection's choice (None when positioning). `stall`:
    the base's stall flags for Unstick (None: not known)."""
    if config.mode == "positioning" or goal.role is None:
        request, hold = positioning.step(goal, state.hold)
        return request, None, Play(hold, state.selection)
    ctx = SkillContext(field_geometry, config.skills, have_ball=have_ball)
    choice, chosen = selection.step(
        world, goal.role, goal.target, ctx, config, state.selection, now_s, stall
    )
    request = choice.output.command.motion_request(have_ball=have_ball)
    return request, choice, Play(state.hold, chosen)


@dataclass(slots=True)
class SkillUse:
    """Starts and total seconds of one skill."""

    starts: int = 0
    seconds: float = 0.0

    @property
    def mean_s(self) -> float:
        return self.seconds / self.starts if self.starts else 0.0


@dataclass(slots=True)
class SkillTally:
    """Each skill's starts and seconds: a skill starts when it follows another (or none)."""

    use: dict[str, SkillUse] = field(default_factory=dict)
    current: str | None = None

    def count(self, skill: str | None, period_s: float) -> None:
        if skill is not None:
            use = self.use.setdefault(skill, SkillUse())
            use.starts += skill != self.current
            use.seconds += period_s
        self.current = skill

    def as_dict(self) -> dict[str, dict[str, float | int]]:
        return {
            name: {"starts": u.starts, "seconds": round(u.seconds, 3), "mean_s": round(u.mean_s, 3)}
            for name, u in sorted(self.use.items())
        }


def team_skills(tallies: Iterable[Mapping[str, Mapping[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Several robots' `SkillTally.as_dict()` summed, as the match summary gives them:
    {skill: {"starts", "mean_s"}} (robots without a tally, e.g. positioning, add nothing)."""
    total: dict[str, SkillUse] = {}
    for tally in tallies:
        for name, use in tally.items():
            t = total.setdefault(name, SkillUse())
            t.starts += int(use.get("starts", 0))
            t.seconds += float(use.get("seconds", 0.0))
    return {n: {"starts": u.starts, "mean_s": round(u.mean_s, 3)} for n, u in sorted(total.items())}
