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


def handle(args: argparse.Namespace) -> int:
    from csfd.gamelog.errors import GamelogError
    from csfd.gamelog.reader import count_files, find_matches, read_match
    from csfd.gamelog.report import format_report, match_json, report, role_ticks
    from csfd.progress import steps
    from csfd.runinfo import run_info

    try:
        directories = find_matches(args.directory)
    except GamelogError as e:
        print(f"csfd report: error: {e}", file=sys.stderr)
        return 2
    with steps(f"reading {len(directories)} match(es)", count_files(directories)) as advance:
        logs = [read_match(d, advance) for d in directories]
    if not any(log.robots or log.truth for log in logs):
        bad = "; ".join(u for log in logs for u in log.unreadable) or "no records"
        print(f"csfd report: error: nothing readable in {args.directory} ({bad})",
              file=sys.stderr)  # fmt: skip
        return 1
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
    print(json.dumps(pooled) if args.json else format_report(pooled))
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
        name = log.directory.relative_to(args.directory) if log.directory != args.directory else ""
        title = f"roles over the match {name}".rstrip()
        role_timelines(t, title, out / f"roles-{i:02d}.png")
    role_heat_maps([x for t in ticks for x in t], fg, goal, out / "role-heat-maps.png")
    goal_trajectories(logs, fg, goal, out / "goal-trajectories.png")
