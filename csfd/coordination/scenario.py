"""One game situation for `csfd roles --scenario`: every robot's decision after the team
has exchanged reports for a few cycles (robots stand still, world models are exact, each
report arrives one cycle after it was sent). Pure: the command reads the TOML file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from csfd.coordination.assignment import (
    CoordinationState,
    Decision,
    UtilityReport,
    decide,
)
from csfd.coordination.assignment import situation as situation_of
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.positions import RoleField, Situation, role_fields
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role, parse_role
from csfd.model.world import (
    BallEstimate,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
    WorldModel,
)

_ROLE_CHOICES = ("none", "goalkeeper", "active", "strategic", "support")


@dataclass(frozen=True, slots=True)
class ScenarioPoint:
    x_m: float = field(metadata={"min": -15.0, "max": 15.0})
    y_m: float = field(metadata={"min": -10.0, "max": 10.0})


@dataclass(frozen=True, slots=True)
class ScenarioRobot:
    """One of our robots; `role` is the role it holds when the scenario starts."""

    name: str
    x_m: float = field(metadata={"min": -15.0, "max": 15.0})
    y_m: float = field(metadata={"min": -10.0, "max": 10.0})
    theta_rad: float = field(metadata={"min": -7.0, "max": 7.0})
    role: str = field(metadata={"choices": _ROLE_CHOICES})


@dataclass(frozen=True, slots=True)
class Scenario:
    """A situation: the ball, our robots, the opponents; `view` names the robot whose
    potential fields are drawn; `cycles` how many coordination cycles to run."""

    description: str
    ball: ScenarioPoint
    robot: tuple[ScenarioRobot, ...]
    opponent: tuple[ScenarioPoint, ...]
    view: str
    cycles: int = field(metadata={"min": 1, "max": 1000})

    def __post_init__(self) -> None:
        names = [r.name for r in self.robot]
        if len(set(names)) != len(names):
            raise ValueError("robot names must be unique")
        if self.view not in names:
            raise ValueError(f"view must name one of the robots {names}")
        if sum(1 for r in self.robot if r.role == "goalkeeper") > 1:
            raise ValueError("at most one robot may be the goalkeeper")
        if self.view in {r.name for r in self.robot if r.role == "goalkeeper"}:
            raise ValueError("view must name a field player (the goalkeeper has no fields)")


@dataclass(frozen=True, slots=True)
class ScenarioResult:
    decisions: dict[str, Decision]
    fields: dict[Role, RoleField]  # the view robot's potential fields after the last cycle
    situation: Situation


def world_of(scn: Scenario, me: str, roles: dict[str, Role | None], stamp_s: float) -> WorldModel:
    """The exact world model robot `me` has of the scenario."""
    robots = {r.name: r for r in scn.robot}
    mine = robots[me]
    pose = Pose2D(mine.x_m, mine.y_m, mine.theta_rad)
    mates = []
    for r in scn.robot:
        if r.name == me:
            continue
        role = roles.get(r.name)
        mates.append(
            TeammateState(
                r.name,
                PoseEstimate(Pose2D(r.x_m, r.y_m, r.theta_rad), 0.0, 0.0, stamp_s),
                role.value if role is not None else None,
                False,
                stamp_s,
            )
        )
    return WorldModel(
        me=me,
        pose=PoseEstimate(pose, 0.0, 0.0, stamp_s),
        ball=BallEstimate(Point(scn.ball.x_m, scn.ball.y_m), 0.0, 0.0, 0.0, stamp_s),
        teammates=tuple(mates),
        opponents=tuple(
            ObstacleEstimate(Point(o.x_m, o.y_m), 0.25, 0.0, stamp_s) for o in scn.opponent
        ),
        stamp_s=stamp_s,
    )


def run_scenario(
    scn: Scenario, config: CoordinationConfig, fg: FieldGeometry, period_s: float = 0.1
) -> ScenarioResult:
    """Run `scn.cycles` coordination cycles of the whole team on the scenario."""
    states: dict[str, CoordinationState] = {}
    reports: dict[str, UtilityReport] = {}
    for r in scn.robot:
        role = parse_role(r.role)
        keeper = role is Role.GOALKEEPER
        # A role held when the scenario starts has been held "for ever" (it is settled).
        states[r.name] = CoordinationState(r.name, keeper, role, -math.inf, None, None, None)
    roles: dict[str, Role | None] = {n: s.role for n, s in states.items()}
    # The initial roles are announced before the first cycle.
    for r in scn.robot:
        role = roles[r.name]
        if role is not None and role is not Role.GOALKEEPER:
            w = world_of(scn, r.name, roles, 0.0)
            d, _ = decide(w, {}, states[r.name], config, fg, 0.0)
            reports[r.name] = UtilityReport(
                r.name, d.report.utilities, role.value, role.value, -period_s
            )
        elif role is Role.GOALKEEPER:
            reports[r.name] = UtilityReport(r.name, {}, role.value, role.value, -period_s)
    decisions: dict[str, Decision] = {}
    for k in range(scn.cycles):
        t = k * period_s
        sent: dict[str, UtilityReport] = {}
        for r in scn.robot:
            w = world_of(scn, r.name, roles, t)
            decisions[r.name], states[r.name] = decide(w, reports, states[r.name], config, fg, t)
            sent[r.name] = decisions[r.name].report
        reports = sent
        roles = {n: d.role for n, d in decisions.items()}
    t_last = (scn.cycles - 1) * period_s
    view_world = world_of(scn, scn.view, roles, t_last)
    # The view robot's fields as it saw them in the last cycle (its state before that cycle
    # only differs in the held role, which affects the persistence bonus).
    sit = situation_of(view_world, reports, states[scn.view], config, t_last)
    return ScenarioResult(decisions, role_fields(sit, config, fg), sit)
