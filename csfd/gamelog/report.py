"""`csfd report`'s figures from the game logs of one or several matches: the paper's table 1
(per role: how long it was kept, the share of time it was not unique, the mean length of a
non-unique episode), the formation (the mean distance between the field players' targets,
each role's mean distance from its target), the localization and ball error against the
world's ground truth, and the match statistics.

Table 1 and the formation are csfd.coordination.stats.team_stats (`csfd bench roles`
reads its fast matches' logs through this module too) over each match's role history: every
robot's role and target as its own `/robot/<r>/role` records say, sampled on a common grid
of `GRID_PERIOD_S` from the kick-off to the final whistle (the whole log without a world
log); a robot without a record younger than `ROLE_STALE_S` at a grid point is down. A
role episode cut by a match's end counts with its observed length. Several matches are
pooled: kept and episode means over all runs and episodes, shares over all time.
Distances from targets use the true positions where the world logged them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from csfd.coordination.stats import (
    PAPER_KEPT_S,
    PAPER_NOT_UNIQUE_MEAN_S,
    PAPER_NOT_UNIQUE_SHARE,
    RobotSample,
    TeamStats,
    Tick,
    team_stats,
)
from csfd.gamelog.reader import MatchLog
from csfd.model.geometry import Point
from csfd.model.roles import FIELD_ROLES, Role

GRID_PERIOD_S = 0.1
# A robot holds the role of its last record until this long after it: a daemon late by a
# few cycles (a loaded machine skips ticks) still holds its role; one silent for longer is
# down (a robot taken off, a dead daemon).
ROLE_STALE_S = 2.0
ROLES = (Role.GOALKEEPER, *FIELD_ROLES)
# The world's phases outside the match proper.
_OUTSIDE = ("waiting", "finished")


@dataclass(frozen=True, slots=True)
class Track:
    """One robot's (or the ball's) true positions over time, for interpolation."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray

    def at(self, t_s: float | np.ndarray) -> tuple[Any, Any]:
        return np.interp(t_s, self.t_s, self.x_m), np.interp(t_s, self.t_s, self.y_m)

    def covers(self, t_s: float) -> bool:
        return bool(self.t_s.size) and self.t_s[0] <= t_s <= self.t_s[-1]


def truth_tracks(log: MatchLog) -> tuple[dict[str, Track], Track | None]:
    """The true track of every robot and of the ball (None without a world log)."""
    if not log.truth:
        return {}, None
    t = np.array([s.t_s for s in log.truth])
    names = sorted({n for s in log.truth for n in s.robots})
    tracks = {}
    for name in names:
        rows = [(s.t_s, *s.robots[name][:2]) for s in log.truth if name in s.robots]
        a = np.array(rows)
        tracks[name] = Track(a[:, 0], a[:, 1], a[:, 2])
    ball = np.array([s.ball for s in log.truth])
    return tracks, Track(t, ball[:, 0], ball[:, 1])


def match_window(log: MatchLog) -> tuple[float, float] | None:
    """From the kick-off to the final whistle on the world's log; else the robots' span."""
    played = [s.t_s for s in log.truth if s.phase not in _OUTSIDE]
    if played:
        return played[0], played[-1]
    times = [s.t_s for r in log.robots.values() for s in r.roles]
    return (min(times), max(times)) if times else None


def _role(value: str | None) -> Role | None:
    try:
        return None if value is None else Role(value)
    except ValueError:
        return None


def role_ticks(log: MatchLog, period_s: float = GRID_PERIOD_S) -> list[Tick]:
    """Each match grid point's robots that are up: role, target, (true) position."""
    window = match_window(log)
    if window is None:
        return []
    # Each grid point stands for the period after it: [kick-off, final whistle).
    grid = np.arange(window[0], window[1], period_s)
    truth, _ = truth_tracks(log)
    columns: list[list[RobotSample | None]] = []
    for name, r in sorted(log.robots.items()):
        samples = [s for s in r.roles if s.role is not None and s.target is not None]
        if not samples:
            continue
        times = np.array([s.t_s for s in samples])
        index = np.searchsorted(times, grid, side="right") - 1
        own = (np.array([e.t_s for e in r.estimates]), r.estimates)
        where = truth.get(name)
        column: list[RobotSample | None] = []
        for g, i in zip(grid, index, strict=True):
            s = samples[i] if i >= 0 else None
            role = None if s is None or g - s.t_s > ROLE_STALE_S else _role(s.role)
            if s is None or role is None or s.target is None:
                column.append(None)
                continue
            if where is not None and where.covers(g):
                x, y = where.at(g)
            else:
                j = max(0, int(np.searchsorted(own[0], g, side="right")) - 1)
                x, y = own[1][j].pose if own[1] else s.target
            column.append(RobotSample(name, role, Point(*s.target), Point(float(x), float(y))))
        columns.append(column)
    return [
        Tick(float(g), tuple(c[k] for c in columns if c[k] is not None))  # type: ignore[misc]
        for k, g in enumerate(grid)
    ]


@dataclass(frozen=True, slots=True)
class ErrorStats:
    rms_m: float  # NaN without samples
    samples: int
    sum_sq_m2: float

    @staticmethod
    def of(errors: np.ndarray) -> ErrorStats:
        n = int(errors.size)
        ss = float(np.sum(errors**2)) if n else 0.0
        return ErrorStats(math.sqrt(ss / n) if n else math.nan, n, ss)


def estimate_errors(log: MatchLog) -> tuple[dict[str, ErrorStats], dict[str, ErrorStats]]:
    """Each robot's localization and ball-estimate error against the ground truth, within
    the match window (nothing without a world log)."""
    truth, ball = truth_tracks(log)
    window = match_window(log)
    pose_err: dict[str, ErrorStats] = {}
    ball_err: dict[str, ErrorStats] = {}
    if ball is None or window is None:
        return pose_err, ball_err
    for name, r in sorted(log.robots.items()):
        est = [e for e in r.estimates if window[0] <= e.t_s <= window[1]]
        if name in truth and est:
            t = np.array([e.t_s for e in est])
            x, y = truth[name].at(t)
            p = np.array([e.pose for e in est])
            pose_err[name] = ErrorStats.of(np.hypot(p[:, 0] - x, p[:, 1] - y))
        seen = [e for e in est if e.ball is not None]
        if seen:
            t = np.array([e.t_s for e in seen])
            x, y = ball.at(t)
            b = np.array([e.ball for e in seen])
            ball_err[name] = ErrorStats.of(np.hypot(b[:, 0] - x, b[:, 1] - y))
    return pose_err, ball_err


@dataclass(frozen=True, slots=True)
class MatchFigures:
    directory: str
    stats: TeamStats
    pose_errors: Mapping[str, ErrorStats]
    ball_errors: Mapping[str, ErrorStats]
    score: Mapping[str, int]
    possession_share: float | None
    shots: Mapping[str, int]
    goals: int
    unreadable: tuple[str, ...]
    commits: tuple[str, ...]
    seeds: tuple[str, ...]


def match_figures(log: MatchLog) -> MatchFigures:
    ticks = role_ticks(log)
    stats = team_stats(ticks, GRID_PERIOD_S, len(FIELD_ROLES), ROLES)
    pose_err, ball_err = estimate_errors(log)
    final = log.summary or log.status or {}
    score = final.get("score", {"us": 0, "them": 0})
    return MatchFigures(
        str(log.directory), stats, pose_err, ball_err,
        {"us": int(score.get("us", 0)), "them": int(score.get("them", 0))},
        final.get("possession_share"), dict(final.get("shots", {})),
        len(final.get("goals", [])), tuple(log.unreadable),
        tuple(sorted({r.get("commit", "") for r in log.run})),
        tuple(sorted({r.get("seed", "") for r in log.run})),
    )  # fmt: skip


def _weighted(pairs: Sequence[tuple[float, float]]) -> float:
    """Σ value·weight / Σ weight over the pairs with a weight and a number; NaN if none."""
    used = [(v, w) for v, w in pairs if w > 0 and math.isfinite(v)]
    total = sum(w for _, w in used)
    return sum(v * w for v, w in used) / total if total > 0 else math.nan


def _rms(errors: Sequence[ErrorStats]) -> float:
    n = sum(e.samples for e in errors)
    return math.sqrt(sum(e.sum_sq_m2 for e in errors) / n) if n else math.nan


def _num(x: float, digits: int = 4) -> float | None:
    return round(x, digits) if math.isfinite(x) else None


def pooled(matches: Sequence[MatchFigures]) -> dict[str, Any]:
    """The report's figures over all matches (see the module doc), as plain data."""
    table1: dict[str, dict[str, Any]] = {}
    distance: dict[str, float | None] = {}
    for role in ROLES:
        rs = [m.stats.role(role) for m in matches]
        ds = [m.stats.duration_s for m in matches]
        kept = _weighted([(r.kept_mean_s, r.runs) for r in rs])
        share = _weighted([(r.not_unique_share, d) for r, d in zip(rs, ds, strict=True)])
        episodes = sum(r.not_unique_episodes for r in rs)
        mean = _weighted([(r.not_unique_mean_s, r.not_unique_episodes) for r in rs])
        table1[role.value] = {
            "kept_mean_s": _num(kept, 3),
            "runs": sum(r.runs for r in rs),
            "not_unique_share": _num(share if math.isfinite(share) else 0.0, 5),
            "not_unique_mean_s": _num(mean if episodes else 0.0, 3),
            "not_unique_episodes": episodes,
        }
        # Weighted by the time the role was held.
        held = [(r.distance_to_target_mean_m, r.kept_mean_s * r.runs) for r in rs]
        distance[role.value] = _num(_weighted(held), 3)
    spread = _weighted(
        [(m.stats.target_spread_mean_m, m.stats.duration_s * m.stats.full_team_share)
         for m in matches]
    )  # fmt: skip
    pose = [e for m in matches for e in m.pose_errors.values()]
    ball = [e for m in matches for e in m.ball_errors.values()]
    return {
        "matches": len(matches),
        "duration_s": round(sum(m.stats.duration_s for m in matches), 1),
        "table1": table1,
        "formation": {
            "target_spread_mean_m": _num(spread, 3),
            "distance_to_target_m": {r: d for r, d in distance.items() if r != "goalkeeper"},
        },
        "localization_rms_m": _num(_rms(pose)),
        "ball_rms_m": _num(_rms(ball)),
        "score": {
            "us": sum(m.score["us"] for m in matches),
            "them": sum(m.score["them"] for m in matches),
        },
    }


def match_json(m: MatchFigures) -> dict[str, Any]:
    return {
        "directory": m.directory,
        "duration_s": round(m.stats.duration_s, 1),
        "score": dict(m.score),
        "possession_share": m.possession_share,
        "shots": dict(m.shots),
        "localization_rms_m": {r: _num(e.rms_m) for r, e in m.pose_errors.items()},
        "ball_rms_m": {r: _num(e.rms_m) for r, e in m.ball_errors.items()},
        "commits": list(m.commits),
        "seeds": list(m.seeds),
        "unreadable": list(m.unreadable),
    }


def report(
    logs: Sequence[MatchLog], on_match: Callable[[MatchFigures], None] | None = None
) -> tuple[dict[str, Any], list[MatchFigures]]:
    """The pooled figures and each match's."""
    figures = []
    for log in logs:
        f = match_figures(log)
        figures.append(f)
        if on_match is not None:
            on_match(f)
    return pooled(figures), figures


def _paper_row(role: str) -> str:
    r = Role(role)
    return (f"{PAPER_KEPT_S[r]:8.1f} s {100 * PAPER_NOT_UNIQUE_SHARE[r]:6.2f} % "
            f"{PAPER_NOT_UNIQUE_MEAN_S[r]:6.3f} s")  # fmt: skip


def format_report(result: Mapping[str, Any]) -> str:
    """The pooled figures as text, next to the paper's (`per_match` lines if present)."""

    def num(x: float | None, fmt: str, scale: float = 1.0) -> str:
        return "n/a" if x is None else format(scale * x, fmt)

    lines = [
        f"{result['matches']} match(es), {result['duration_s']:.0f} s from kick-off to "
        f"final whistle; score us {result['score']['us']} - {result['score']['them']} them",
        "",
        f"{'table 1':12}{'kept':>10}{'not unique':>12}{'episode':>10}   paper: kept, not "
        "unique, episode",
    ]
    for role, row in result["table1"].items():
        lines.append(
            f"{role:12}{num(row['kept_mean_s'], '8.1f'):>8} s"
            f"{num(row['not_unique_share'], '8.2f', 100.0):>10} %"
            f"{num(row['not_unique_mean_s'], '8.3f'):>8} s   {_paper_row(role)}"
        )
    f = result["formation"]
    dist = ", ".join(f"{r} {num(d, '.2f')} m" for r, d in f["distance_to_target_m"].items())
    lines += [
        "",
        f"formation: target spread {num(f['target_spread_mean_m'], '.2f')} m (paper 2.05-3.66 "
        f"m); distance to target: {dist} (paper 0.97, 0.89, 1.86 m)",
        f"localization rms {num(result['localization_rms_m'], '.3f')} m, ball (fused) rms "
        f"{num(result['ball_rms_m'], '.3f')} m",
    ]
    for m in result.get("per_match", ()):
        lines.append(
            f"  {m['directory']}: us {m['score']['us']} - {m['score']['them']} them, "
            f"{m['duration_s']:.0f} s, possession {num(m['possession_share'], '.0%')}, shots "
            f"{m['shots'] or 'n/a'}"
            + (f"; unreadable: {m['unreadable']}" if m["unreadable"] else "")
        )
    return "\n".join(lines)
