"""The paper's statistics of a role log (table 1 and the formation figures of section 5.1).

Computed from the holders' own claims, one sample per control cycle, as
docs/reference/planning_team.md 5.4 (5, 6) describes:

- role kept: the mean length of a robot's uninterrupted run in one role;
- not unique: the share of time a role had more than one holder, and the mean length of
  such an episode;
- held by nobody: the share of time a field role had no holder while all field players
  were up;
- formation: the mean pairwise distance between the targets of the three field roles, and
  each role holder's mean distance from its target.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from csfd.model.geometry import Point
from csfd.model.roles import FIELD_ROLES, Role


@dataclass(frozen=True, slots=True)
class RobotSample:
    """One robot in one cycle: the role it claims, its target and its true position."""

    robot: str
    role: Role
    target: Point
    position: Point


@dataclass(frozen=True, slots=True)
class Tick:
    """All robots that are up in one cycle."""

    t_s: float
    robots: tuple[RobotSample, ...]


@dataclass(frozen=True, slots=True)
class RoleStats:
    role: Role
    kept_mean_s: float  # NaN if nobody ever held the role
    runs: int
    not_unique_share: float
    not_unique_mean_s: float  # 0 if it never happened
    not_unique_episodes: int
    nobody_share: float  # of the cycles in which all field players were up
    distance_to_target_mean_m: float  # NaN if never held


@dataclass(frozen=True, slots=True)
class TeamStats:
    duration_s: float
    roles: tuple[RoleStats, ...]
    target_spread_mean_m: float  # mean pairwise distance between the field role targets
    full_team_share: float  # share of cycles with all field players up

    def role(self, role: Role) -> RoleStats:
        for r in self.roles:
            if r.role is role:
                return r
        raise KeyError(role)


def _mean(values: Sequence[float]) -> float:
    return math.fsum(values) / len(values) if values else math.nan


def _runs(flags: Sequence[bool], period_s: float) -> list[float]:
    out: list[float] = []
    n = 0
    for f in flags:
        if f:
            n += 1
        elif n:
            out.append(n * period_s)
            n = 0
    if n:
        out.append(n * period_s)
    return out


def team_stats(
    ticks: Sequence[Tick], period_s: float, field_players: int, roles: Sequence[Role] | None = None
) -> TeamStats:
    """The statistics of a log with one Tick per cycle of `period_s`."""
    roles = tuple(roles) if roles is not None else (Role.GOALKEEPER, *FIELD_ROLES)
    robots = sorted({s.robot for t in ticks for s in t.robots})
    full = [sum(1 for s in t.robots if s.role in FIELD_ROLES) >= field_players for t in ticks]
    n_full = sum(full)
    out: list[RoleStats] = []
    for role in roles:
        kept: list[float] = []
        for name in robots:
            flags = [any(s.robot == name and s.role is role for s in t.robots) for t in ticks]
            kept += _runs(flags, period_s)
        counts = [sum(1 for s in t.robots if s.role is role) for t in ticks]
        multi = [c > 1 for c in counts]
        episodes = _runs(multi, period_s)
        nobody = sum(1 for c, f in zip(counts, full, strict=True) if f and c == 0)
        dist = [s.position.distance_to(s.target) for t in ticks for s in t.robots if s.role is role]
        out.append(
            RoleStats(
                role=role,
                kept_mean_s=_mean(kept),
                runs=len(kept),
                not_unique_share=sum(multi) / len(ticks) if ticks else 0.0,
                not_unique_mean_s=_mean(episodes) if episodes else 0.0,
                not_unique_episodes=len(episodes),
                nobody_share=nobody / n_full if n_full else 0.0,
                distance_to_target_mean_m=_mean(dist),
            )
        )
    spreads: list[float] = []
    for t in ticks:
        targets = []
        for role in FIELD_ROLES:
            holders = [s for s in t.robots if s.role is role]
            if len(holders) == 1:
                targets.append(holders[0].target)
        if len(targets) == len(FIELD_ROLES):
            spreads.append(_mean([a.distance_to(b) for a, b in itertools.combinations(targets, 2)]))
    return TeamStats(
        duration_s=len(ticks) * period_s,
        roles=tuple(out),
        target_spread_mean_m=_mean(spreads),
        full_team_share=n_full / len(ticks) if ticks else 0.0,
    )


# The paper's table 1 (RoboCup 2001, Seattle) and formation figures, for side-by-side reports.
PAPER_KEPT_S: dict[Role, float] = {
    Role.GOALKEEPER: 986.9,
    Role.ACTIVE: 5.4,
    Role.STRATEGIC: 5.7,
    Role.SUPPORT: 8.1,
}
PAPER_NOT_UNIQUE_SHARE: dict[Role, float] = {
    Role.GOALKEEPER: 0.0,
    Role.ACTIVE: 0.0217,
    Role.STRATEGIC: 0.0123,
    Role.SUPPORT: 0.0106,
}
PAPER_NOT_UNIQUE_MEAN_S: dict[Role, float] = {
    Role.GOALKEEPER: 0.0,
    Role.ACTIVE: 0.203,
    Role.STRATEGIC: 0.218,
    Role.SUPPORT: 0.206,
}
PAPER_DISTANCE_TO_TARGET_M: dict[Role, float] = {
    Role.ACTIVE: 0.973,
    Role.STRATEGIC: 0.892,
    Role.SUPPORT: 1.857,
}
# Mean distance between the field role targets, by opponent (the team's dominance).
PAPER_TARGET_SPREAD_M: dict[str, float] = {
    "Trackies (1:0)": 2.051,
    "Fusion (2:0)": 2.270,
    "CMU": 3.000,
    "Robosix (16:0)": 3.657,
}
