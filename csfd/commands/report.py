"""`csfd report DIR`: the paper's table 1, the formation figures, the localization and
ball error against the ground truth, and the match statistics, from the game logs (MCAP)
of one match or of several (DIR holds one match's files, or one subdirectory per match:
`csfd match --out DIR/m1 ...`). docs/logs.md says what each figure is.

    csfd report runs/ [--json] [--plot figures/]

`--json` prints one JSON object as the last line: `table1` {role: {kept_mean_s,
not_unique_share, not_unique_mean_s, ...}} pooled over the matches, `formation`
{target_spread_mean_m, distance_to_target_m {role: m}}, `localization_rms_m`,
`ball_rms_m` (the fused estimate), `score` (summed), `matches` (each match's figures), and
`run` (the report's and the logs' run metadata).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from csfd.cliargs import add_config_dir


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "directory", type=Path, metavar="DIR", help="one match's logs, or one per subdirectory"
    )
    p.add_argument("--json", action="store_true", help="the figures as one JSON line")
    p.add_argument("--plot", type=Path, metavar="DIR", help="write the figures' plots here")
    add_config_dir(p)
    p.set_defaults(handler=handle)


def _paper_row(role: str) -> str:
    from csfd.coordination.stats import (
        PAPER_KEPT_S,
        PAPER_NOT_UNIQUE_MEAN_S,
        PAPER_NOT_UNIQUE_SHARE,
    )
    from csfd.model.roles import Role

    r = Role(role)
    return (f"{PAPER_KEPT_S[r]:8.1f} s {100 * PAPER_NOT_UNIQUE_SHARE[r]:6.2f} % "
            f"{PAPER_NOT_UNIQUE_MEAN_S[r]:6.3f} s")  # fmt: skip


def _format(result: dict[str, Any]) -> str:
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
    for m in result["per_match"]:
        lines.append(
            f"  {m['directory']}: us {m['score']['us']} - {m['score']['them']} them, "
            f"{m['duration_s']:.0f} s, possession {num(m['possession_share'], '.0%')}, shots "
            f"{m['shots'] or 'n/a'}"
            + (f"; unreadable: {m['unreadable']}" if m["unreadable"] else "")
        )
    return "\n".join(lines)


def handle(args: argparse.Namespace) -> int:
    from csfd.gamelog.errors import GamelogError
    from csfd.gamelog.reader import count_files, find_matches, read_match
    from csfd.gamelog.report import match_json, report, role_ticks
    from csfd.progress import steps
    from csfd.runinfo import run_info

    try:
        directories = find_matches(args.directory)
    except GamelogError as e:
        print(f"csfd report: error: {e}", file=sys.stderr)
        return 2
    with steps(f"reading {len(directories)} match(es)", count_files(directories)) as advance:
        logs = [read_match(d, advance) for d in directories]
    pooled, figures = report(logs)
    runs = [r for log in logs for r in log.run]
    pooled["per_match"] = [match_json(f) for f in figures]
    pooled["run"] = run_info().as_dict() | {
        "logs": {
            "commits": sorted({r.get("commit", "") for r in runs}),
            "seeds": sorted({r.get("seed", "") for r in runs}),
            "config_digests": sorted({r.get("config_digest", "") for r in runs}),
        }
    }
    if args.plot is not None:
        _plots(args, logs, [role_ticks(log) for log in logs])
    print(json.dumps(pooled) if args.json else _format(pooled))
    return 0


def _plots(args: argparse.Namespace, logs: list[Any], ticks: list[Any]) -> None:
    from csfd.config import load_team
    from csfd.plotting.report import goal_trajectories, role_heat_maps, role_timelines
    from csfd.plotting.roles import configured_opponent_goal

    out: Path = args.plot
    out.mkdir(parents=True, exist_ok=True)
    team = load_team(args.config_dir)
    fg = next(iter(team.values())).field
    goal = configured_opponent_goal(args.config_dir)
    for i, (log, t) in enumerate(zip(logs, ticks, strict=True)):
        role_timelines(t, f"roles over the match: {log.directory}", out / f"roles-{i:02d}.png")
    role_heat_maps([x for t in ticks for x in t], fg, goal, out / "role-heat-maps.png")
    goal_trajectories(logs, fg, goal, out / "goal-trajectories.png")
