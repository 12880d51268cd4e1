"""`csfd bench roles`: the paper's table 1 and formation figures, measured on our daemons.

Plays `--matches` fast matches (csfd.sim.fast: the four daemons and the world on one virtual
clock, seeds `--seed`, `--seed`+1, ...) of `--seconds` against `--opponents` on the team link
`--latency-s`/`--jitter-s`/`--loss`, each recording its game logs, and reads them back with
`csfd report`'s statistics (csfd.gamelog.report): once with the configured coordination and
once with the baseline of the paper's comparison, ART-style assignment (the wanted role is
taken at once: no claim rule, no hysteresis, no minimum role time, no swap delay), on the
same seeds. Prints both tables next to the paper's, the ratio of the not-unique shares, the
issue's targets and the coordination stage's cost per robot-cycle. `--keep DIR` keeps the
logs (`csfd report DIR/csfd`).

`--drop ROBOT:START:END` takes ROBOT off the field at START seconds of play and puts it back
at END (its daemon stopped, a fresh one started: csfd.sim.fast's `changes`). The robot is down
from the moment its daemon stopped (the report would otherwise hold its last role for
`ROLE_STALE_S`, a double role that is an artefact of reading the logs), and for each drop
the bench tells which role the robot held, whether the others must fill it (the first roles
of `role_priority` for the field players left) and how long until another robot held it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from csfd.cliargs import add_config_dir, positive_float, positive_int
from csfd.config import Config
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.stats import Tick
from csfd.model.roles import FIELD_ROLES, Role
from csfd.scenarios.match import (
    add_match_arguments,
    drop_changes,
    link_of,
    targets_met,
    team_coordination,
)

if TYPE_CHECKING:
    from csfd.gamelog.reader import MatchLog
    from csfd.gamelog.report import MatchFigures
    from csfd.sim.launcher import RobotChange

LABELS = ("csfd", "art-baseline")
# A robot's down time: from the clock time its daemon stopped to the one it was put back.
Downtime = Mapping[str, Sequence[tuple[float, float]]]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=positive_float, default=600.0, help="playing time per match")
    p.add_argument("--matches", type=positive_int, default=1, help="fast matches per run")
    p.add_argument("--opponents", default="zonal", help="the other team of the matches")
    p.add_argument("--keep", type=Path, metavar="DIR", help="keep the matches' logs here")
    add_match_arguments(p)
    add_config_dir(p)


def art_baseline(config: CoordinationConfig) -> CoordinationConfig:
    """ART-style assignment: no claim rule, no hysteresis, no minimum role time, no swap delay."""
    return dataclasses.replace(
        config,
        claim_rule=False,
        hysteresis_factor=1.0,
        hysteresis_bonus_s=0.0,
        min_role_time_s=0.0,
        swap_delay_s=0.0,
    )


def _art(config: Config) -> Config:
    return dataclasses.replace(config, coordination=art_baseline(config.coordination))


def downtime(robot_changes: Sequence[Mapping[str, Any]]) -> dict[str, list[tuple[float, float]]]:
    """A fast match's `robot_changes` as each robot's (taken off, put back) clock times; one
    never put back is down to the end."""
    down: dict[str, list[tuple[float, float]]] = {}
    for c in robot_changes:
        spans = down.setdefault(c["robot"], [])
        if c["event"] == "taken_off":
            spans.append((c["clock_s"], math.inf))
        elif spans:
            spans[-1] = (spans[-1][0], c["clock_s"])
    return down


def _is_down(down: Downtime, robot: str, t_s: float) -> bool:
    return any(t0 <= t_s < t1 for t0, t1 in down.get(robot, ()))


def without_downtime(ticks: Sequence[Tick], down: Downtime) -> list[Tick]:
    """`ticks` with every robot left out while it was off the field."""
    return [
        Tick(t.t_s, tuple(s for s in t.robots if not _is_down(down, s.robot, t.t_s))) for t in ticks
    ]


def takeovers(
    ticks: Sequence[Tick], down: Downtime, needed: Sequence[Role]
) -> list[dict[str, Any]]:
    """For each time a robot was taken off: the role it held at the last grid point before,
    whether it is among the `needed` roles, and how long after the take-off another robot
    first held it (None: not while it was off). `ticks` with the downtime left out."""
    out = []
    for robot, spans in sorted(down.items()):
        for t0, t1 in spans:
            before = [s.role for t in ticks if t.t_s < t0 for s in t.robots if s.robot == robot]
            role = before[-1] if before else None
            after = None
            if role is not None and role is not Role.GOALKEEPER:
                after = next(
                    (t.t_s - t0 for t in ticks if t0 <= t.t_s < t1
                     and any(s.role is role for s in t.robots)),
                    None,
                )  # fmt: skip
            out.append({
                "robot": robot,
                "role": None if role is None else role.value,
                "needed": role in needed,
                "after_s": None if after is None else round(after, 2),
            })  # fmt: skip
    return out


def match_figures_and_takeovers(
    log: MatchLog, down: Downtime, needed: Sequence[Role]
) -> tuple[MatchFigures, list[dict[str, Any]]]:
    """`csfd report`'s figures of one match with the robots off the field left out while
    they were, and the drops' takeovers."""
    from csfd.coordination.stats import team_stats
    from csfd.gamelog.report import GRID_PERIOD_S, ROLES, match_figures, role_ticks

    ticks = without_downtime(role_ticks(log), down)
    figures = match_figures(log)
    stats = team_stats(ticks, GRID_PERIOD_S, len(FIELD_ROLES), ROLES)
    return dataclasses.replace(figures, stats=stats), takeovers(ticks, down, needed)


def play_matches(
    args: argparse.Namespace,
    out: Path,
    configure: Callable[[Config], Config] | None,
    changes: Sequence[RobotChange],
    needed: Sequence[Role],
) -> dict[str, Any]:
    """`args.matches` fast matches recorded under `out`, and their pooled report."""
    from csfd.gamelog.reader import read_match
    from csfd.gamelog.report import match_json, pooled
    from csfd.progress import steps
    from csfd.sim.fast import FastOptions, run_fast
    from teamnet.membus import LinkModel

    link = LinkModel(*link_of(args))
    total = round(args.matches * args.seconds)
    figures, drops, coordination_ms, speedups = [], [], [], []
    with steps(f"{out.name}: {args.matches} fast match(es)", total) as advance:
        for i in range(args.matches):
            played = [0]

            def progress(status: Mapping[str, Any], played: list[int] = played) -> None:
                now = int(status.get("played_s", 0.0))
                advance(max(0, now - played[0]))
                played[0] = max(played[0], now)

            mcap = out / f"match-{i:02d}" / "mcap"
            options = FastOptions(
                args.config_dir, args.opponents, args.seconds, args.seed + i, link=link,
                mcap_dir=mcap, configure=configure, changes=tuple(changes),
            )  # fmt: skip
            summary = run_fast(options, progress)
            f, taken = match_figures_and_takeovers(
                read_match(mcap), downtime(summary["robot_changes"]), needed
            )
            figures.append(f)
            drops += [d | {"match": i} for d in taken]
            coordination_ms.append(summary["costs"].get("stages_ms", {}).get("coordination"))
            speedups.append(summary.get("speedup"))
    result = pooled(figures)
    result["per_match"] = [match_json(f) for f in figures]
    result["takeovers"] = drops
    result["coordination_ms_per_cycle"] = coordination_ms
    result["speedups"] = speedups
    result["targets_met"] = targets_met(result["table1"])
    return result


def _not_unique(result: Mapping[str, Any]) -> float:
    return sum(result["table1"][r.value]["not_unique_share"] or 0.0 for r in FIELD_ROLES)


def format_takeover(d: Mapping[str, Any]) -> str:
    if d["role"] is None or not d["needed"]:
        what = "no role the others must fill"
    elif d["after_s"] is None:
        what = f"{d['role']}, NOT taken over"
    else:
        what = f"{d['role']}, taken over after {d['after_s']:.1f} s"
    return f"match {d['match']}: {d['robot']} taken off: {what}"


def run(args: argparse.Namespace) -> int:
    from csfd.gamelog.report import format_report
    from csfd.runinfo import run_info

    config, _fg, names, _keeper = team_coordination(args.config_dir)
    changes = drop_changes(args.drop, names, args.seconds)
    link_of(args)  # one clear line before any match starts
    # With one robot off, the field players left must hold the first roles of the priority.
    needed = config.role_priority[: max(0, len(names) - 2)]
    info = run_info(seed=args.seed)
    runs: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="csfd-bench-roles-") as tmp:
        root = args.keep if args.keep is not None else Path(tmp)
        for label, configure in zip(LABELS, (None, _art), strict=True):
            runs[label] = play_matches(args, root / label, configure, changes, needed)
    base = _not_unique(runs["art-baseline"])
    ratio = _not_unique(runs["csfd"]) / base if base else float("nan")
    if args.json:
        out = {"runs": runs, "not_unique_ratio_vs_baseline": ratio, "source": "daemons"}
        print(json.dumps(out | {"run": info.as_dict()}))
        return 0
    for label in LABELS:
        r = runs[label]
        print(f"== {label} (our daemons in {args.matches} fast match(es), seeds from {args.seed})")
        print(format_report(r))
        for d in r["takeovers"]:
            print(format_takeover(d))
        met = ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in r["targets_met"].items())
        ms = [x for x in r["coordination_ms_per_cycle"] if x is not None]
        cost = f"{sum(ms) / len(ms):.2f} ms" if ms else "n/a"
        print(f"issue targets met: {met}; coordination stage {cost} per robot-cycle")
        print()
    print(f"not-unique time, csfd / art-baseline: {ratio:.2f}")
    return 0
