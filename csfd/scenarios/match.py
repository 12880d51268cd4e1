"""A simulated match as the tools set it up (`csfd roles --simulate`, `csfd bench roles`):
its options, its parameters from the team's config, and its figures beside the paper's
(table 1 and the formation distances), as JSON and as text.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from csfd.cliargs import non_negative_float
from csfd.config import load_team
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.simulation import Dropout, SimParams, SimResult
from csfd.coordination.stats import (
    PAPER_DISTANCE_TO_TARGET_M,
    PAPER_KEPT_S,
    PAPER_NOT_UNIQUE_MEAN_S,
    PAPER_NOT_UNIQUE_SHARE,
    PAPER_TARGET_SPREAD_M,
    TeamStats,
)
from csfd.errors import ConfigError, UsageError
from csfd.model.field import FieldGeometry
from csfd.model.roles import FIELD_ROLES, Role

# The targets for the simulated match with 100 ms latency and 10 % loss.
TARGET_NOT_UNIQUE_MEAN_S = 0.25
TARGET_KEPT_S = 5.0
TARGET_NOBODY_SHARE = 0.01


def add_sim_arguments(p: argparse.ArgumentParser) -> None:
    """The match's network and drop-out options."""
    p.add_argument("--latency-s", type=non_negative_float, default=0.1, help="mean message latency")
    p.add_argument(
        "--jitter-s", type=non_negative_float, default=0.05, help="latency is uniform +- this"
    )
    p.add_argument("--loss", type=non_negative_float, default=0.1, help="message loss probability")
    p.add_argument("--seed", type=int, default=1, help="random seed of the simulation")
    p.add_argument(
        "--drop",
        action="append",
        default=[],
        metavar="ROBOT:START:END",
        help="take ROBOT out from START to END seconds (repeatable)",
    )


def team_coordination(config_dir: Path) -> tuple[CoordinationConfig, FieldGeometry, list[str], str]:
    team = load_team(config_dir)
    if not team:
        raise ConfigError(str(config_dir / "team.toml"), "team.members", "at least one robot")
    any_config = next(iter(team.values()))
    keepers = [n for n, c in team.items() if c.robot.roles == (Role.GOALKEEPER,)]
    return any_config.coordination, any_config.field, list(team), keepers[0] if keepers else ""


def parse_drops(specs: list[str]) -> tuple[Dropout, ...]:
    out = []
    for spec in specs:
        parts = spec.split(":")
        try:
            robot, start, end = parts[0], float(parts[1]), float(parts[2])
        except (IndexError, ValueError):
            raise UsageError(f"--drop {spec!r}: expected ROBOT:START:END (seconds)") from None
        if len(parts) != 3 or not 0.0 <= start < end:
            raise UsageError(f"--drop {spec!r}: expected ROBOT:START:END with 0 <= START < END")
        out.append(Dropout(robot, start, end))
    return tuple(out)


def sim_params(
    args: argparse.Namespace, seconds: float, names: list[str], keeper: str
) -> SimParams:
    if not (math.isfinite(seconds) and 1.0 <= seconds <= 36000.0):
        raise UsageError("the simulated time must be between 1 and 36000 seconds")
    if not 0.0 <= args.loss < 1.0:
        raise UsageError("--loss must be in [0, 1)")
    if not 0.0 <= args.jitter_s <= args.latency_s <= 5.0:
        raise UsageError("need 0 <= --jitter-s <= --latency-s <= 5")
    drops = parse_drops(args.drop)
    for d in drops:
        if d.robot not in names:
            raise UsageError(f"--drop: no robot {d.robot!r} in the team {names}")
    if len(names) != 4 or not keeper:
        raise UsageError("the simulation needs a team of a goalkeeper and three field players")
    return SimParams(
        duration_s=seconds,
        seed=args.seed,
        latency_s=args.latency_s,
        latency_jitter_s=args.jitter_s,
        loss=args.loss,
        dropouts=drops,
        names=tuple(names),
        goalkeeper=keeper,
    )


def stats_json(stats: TeamStats, result: SimResult, params: SimParams) -> dict[str, Any]:
    def num(v: float) -> float | None:
        return None if math.isnan(v) else v

    roles = {}
    for r in stats.roles:
        roles[r.role.value] = {
            "kept_mean_s": num(r.kept_mean_s),
            "runs": r.runs,
            "not_unique_share": r.not_unique_share,
            "not_unique_mean_s": r.not_unique_mean_s,
            "not_unique_episodes": r.not_unique_episodes,
            "nobody_share": r.nobody_share,
            "distance_to_target_mean_m": num(r.distance_to_target_mean_m),
            "paper": {
                "kept_s": PAPER_KEPT_S[r.role],
                "not_unique_share": PAPER_NOT_UNIQUE_SHARE[r.role],
                "not_unique_mean_s": PAPER_NOT_UNIQUE_MEAN_S[r.role],
                "distance_to_target_m": PAPER_DISTANCE_TO_TARGET_M.get(r.role),
            },
        }
    return {
        "simulated_s": stats.duration_s,
        "latency_s": params.latency_s,
        "jitter_s": params.latency_jitter_s,
        "loss": params.loss,
        "seed": params.seed,
        "full_team_share": stats.full_team_share,
        "roles": roles,
        "target_spread_mean_m": num(stats.target_spread_mean_m),
        "paper_target_spread_m": PAPER_TARGET_SPREAD_M,
        "takeovers": [
            {
                "robot": t.robot,
                "role": None if t.role is None else t.role.value,
                "needed": t.needed,
                "after_s": t.after_s,
            }
            for t in result.takeovers
        ],
        "goals": {"for": result.goals_for, "against": result.goals_against},
        "targets_met": targets_met(stats),
    }


def targets_met(stats: TeamStats) -> dict[str, bool]:
    """The issue's targets, role by role."""
    out = {}
    for r in stats.roles:
        if r.role not in FIELD_ROLES:
            continue
        out[r.role.value] = (
            r.not_unique_share <= PAPER_NOT_UNIQUE_SHARE[r.role]
            and r.not_unique_mean_s <= TARGET_NOT_UNIQUE_MEAN_S
            and r.kept_mean_s >= TARGET_KEPT_S
            and r.nobody_share < TARGET_NOBODY_SHARE
        )
    return out


def format_stats(stats: TeamStats, result: SimResult, params: SimParams) -> str:
    def cell(v: float, fmt: str) -> str:
        return "-" if math.isnan(v) else format(v, fmt)

    lines = [
        f"simulated {stats.duration_s:.0f} s, latency {params.latency_s * 1e3:.0f} "
        f"+- {params.latency_jitter_s * 1e3:.0f} ms, loss {params.loss * 100:.0f} %, "
        f"seed {params.seed}; all field players up {stats.full_team_share * 100:.1f} % of the time",
        "role        kept s (paper)   not unique % (paper)   episode s (paper)   "
        "nobody %   dist to target m (paper)",
    ]
    for r in stats.roles:
        paper_d = PAPER_DISTANCE_TO_TARGET_M.get(r.role)
        lines.append(
            f"{r.role.value:10s} {cell(r.kept_mean_s, '7.1f')} ({PAPER_KEPT_S[r.role]:6.1f})"
            f"   {r.not_unique_share * 100:6.2f} ({PAPER_NOT_UNIQUE_SHARE[r.role] * 100:5.2f})"
            f"         {r.not_unique_mean_s:5.3f} ({PAPER_NOT_UNIQUE_MEAN_S[r.role]:5.3f})"
            f"       {r.nobody_share * 100:5.2f}"
            f"      {cell(r.distance_to_target_mean_m, '5.2f')}"
            f" ({'-' if paper_d is None else f'{paper_d:5.3f}'})"
        )
    paper = ", ".join(f"{k} {v:.2f}" for k, v in PAPER_TARGET_SPREAD_M.items())
    lines.append(
        f"mean distance between the field role targets: "
        f"{cell(stats.target_spread_mean_m, '.2f')} m (paper: {paper})"
    )
    for t in result.takeovers:
        if t.role is None or not t.needed:
            what = "no role the others must fill"
        elif t.after_s is None:
            what = f"{t.role.value}, NOT taken over"
        else:
            what = f"{t.role.value}, taken over after {t.after_s:.1f} s"
        lines.append(f"{t.robot} dropped: {what}")
    lines.append(f"goals {result.goals_for}:{result.goals_against}")
    met = targets_met(stats)
    lines.append(
        "issue targets met: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in met.items())
    )
    return "\n".join(lines)
