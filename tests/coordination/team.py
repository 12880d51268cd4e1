"""A team of field players running the pure `decide` over time steps of 100 ms, with
message delay, loss, world-model noise and drop-outs; robots stand still (the properties
are about the assignment, not about motion)."""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from csfd.coordination.assignment import CoordinationState, Decision, UtilityReport, decide
from csfd.coordination.params import CoordinationConfig
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import FIELD_ROLES, Role
from csfd.model.world import BallEstimate, PoseEstimate, TeammateState, WorldModel

PERIOD_S = 0.1


def world(
    me: str,
    poses: Mapping[str, Pose2D],
    ball: Point | None,
    stamp_s: float = 0.0,
    roles: Mapping[str, Role | None] | None = None,
) -> WorldModel:
    roles = roles or {}
    mates = tuple(
        TeammateState(
            n,
            PoseEstimate(p, 0.0, 0.0, stamp_s),
            _role_name(roles.get(n)),
            False,
            stamp_s,
        )
        for n, p in poses.items()
        if n != me
    )
    return WorldModel(
        me=me,
        pose=PoseEstimate(poses[me], 0.0, 0.0, stamp_s),
        ball=None if ball is None else BallEstimate(ball, 0.0, 0.0, 0.0, stamp_s),
        teammates=mates,
        opponents=(),
        stamp_s=stamp_s,
    )


@dataclass
class Team:
    """The field players; `step()` runs one 100 ms cycle of every robot that is up."""

    config: CoordinationConfig
    field_geometry: FieldGeometry
    poses: dict[str, Pose2D]
    ball: Point
    delay_ticks: int = 1  # a report sent in cycle k is received in cycle k + delay_ticks
    loss: float = 0.0
    noise_m: float = 0.0  # per-robot, per-cycle noise of the ball and of teammates
    ball_offset_m: Mapping[str, Point] = field(default_factory=dict)  # lasting disagreement
    seed: int = 0
    k: int = 0
    down: set[str] = field(default_factory=set)
    states: dict[str, CoordinationState] = field(default_factory=dict)
    inbox: dict[str, dict[str, UtilityReport]] = field(default_factory=dict)
    in_flight: list[tuple[int, str, UtilityReport]] = field(default_factory=list)
    decisions: dict[str, Decision] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)
        for n in self.poses:
            self.states[n] = CoordinationState.initial(n, False)
            self.inbox[n] = {}

    @property
    def t_s(self) -> float:
        return self.k * PERIOD_S

    def drop(self, name: str) -> None:
        self.down.add(name)
        self.decisions.pop(name, None)

    def restore(self, name: str) -> None:
        """The robot comes back as after a reboot: no role, nothing received."""
        self.down.discard(name)
        self.states[name] = CoordinationState.initial(name, False, self.t_s)
        self.inbox[name] = {}

    def _noisy(self, p: Point) -> Point:
        if self.noise_m == 0.0:
            return p
        return Point(
            p.x_m + self.rng.gauss(0, self.noise_m), p.y_m + self.rng.gauss(0, self.noise_m)
        )

    def step(self) -> dict[str, Role]:
        t = self.t_s
        for _arrival, receiver, rep in [m for m in self.in_flight if m[0] <= self.k]:
            if receiver not in self.down:
                self.inbox[receiver][rep.robot] = rep
        self.in_flight = [m for m in self.in_flight if m[0] > self.k]
        up = [n for n in self.poses if n not in self.down]
        for n in up:
            off = self.ball_offset_m.get(n, Point(0.0, 0.0))
            ball = self._noisy(Point(self.ball.x_m + off.x_m, self.ball.y_m + off.y_m))
            seen = {m: p for m, p in self.poses.items() if m == n or m in up}
            seen = {
                m: p if m == n else Pose2D(*_xy(self._noisy(p.point)), p.theta_rad)
                for m, p in seen.items()
            }
            d, self.states[n] = decide(
                world(n, seen, ball, t),
                self.inbox[n],
                self.states[n],
                self.config,
                self.field_geometry,
                t,
            )
            self.decisions[n] = d
            for r in up:
                if r != n and self.rng.random() >= self.loss:
                    self.in_flight.append((self.k + self.delay_ticks, r, d.report))
        self.k += 1
        return {n: self.decisions[n].role for n in up}

    def run(self, steps: int) -> list[dict[str, Role]]:
        return [self.step() for _ in range(steps)]


def _role_name(role: Role | None) -> str | None:
    return None if role is None else role.value


def _xy(p: Point) -> tuple[float, float]:
    return p.x_m, p.y_m


def unique(roles: Mapping[str, Role], wanted: Sequence[Role] = FIELD_ROLES) -> bool:
    """Every role in `wanted` held by exactly one robot, and no robot holds another role."""
    held = list(roles.values())
    return sorted(held) == sorted(wanted)
