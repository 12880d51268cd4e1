"""`csfd match`: a real-time match of our four daemons in one shared simulated world.

    csfd match [--config-dir DIR] [--opponents swarm|zonal|reactive|none] [--duration S]
               [--seed N] [--out DIR] [--no-cameras] [--json]

The world host (csfd.sim.host: physics, referee, opponents, our robots' simulated Pioneers
and lasers on ptys) and one `csfd run` daemon per robot in hardware mode, each in its own
process group; a live status line on a terminal (game clock, score, roles), then a summary
(`--json`: one JSON object as the last line). Ctrl-C ends the match early with its summary,
exit 0; every process is reaped on every path (docs/match.md).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import Any

from csfd.cliargs import add_config_dir, positive_float

OPPONENTS = ("swarm", "zonal", "reactive", "none")


def configure(p: argparse.ArgumentParser) -> None:
    add_config_dir(p)
    p.add_argument("--opponents", choices=OPPONENTS, default="zonal", help="the other team")
    p.add_argument(
        "--duration", type=positive_float, default=600.0, metavar="S",
        help="playing time, both halves (default 600)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="the kick-off toss and the opponents")
    p.add_argument("--out", type=Path, metavar="DIR", help="keep the logs and the config here")
    p.add_argument(
        "--no-cameras", action="store_true",
        help="cameras off (default: they render the shared world from its ground truth)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="the summary as one JSON line")
    p.set_defaults(handler=handle)


def _format(summary: dict[str, Any]) -> str:
    score = summary["score"]
    lines = [
        f"{'final whistle' if summary['finished'] else 'stopped'} after "
        f"{summary['duration_s']:.1f} s of play ({summary['wall_s']:.1f} s wall): "
        f"us {score['us']} - {score['them']} them, against {summary['opponents']}",
        f"possession {100.0 * summary['possession_share']:.0f} %, shots us "
        f"{summary['shots']['us']} ({summary['shots_on_target']['us']} on target), them "
        f"{summary['shots']['them']} ({summary['shots_on_target']['them']} on target)",
    ]
    for name, r in summary["robots"].items():
        roles = ", ".join(f"{k} {v:.0f} s" for k, v in r["roles_s"].items()) or "no role"
        lines.append(
            f"  {name:8} loop p99 {r['loop_p99_ms']} ms, overruns {r['overruns']}, skipped "
            f"{r['skipped_ticks']}, {r['distance_m']} m driven; {roles}"
        )
    lines.append(f"commit {summary['commit']}, seed {summary['seed']}, "
                 f"config {summary['config_digest']}, load {summary['load_avg']}")  # fmt: skip
    return "\n".join(lines)


def handle(args: argparse.Namespace) -> int:
    from csfd.sim.launcher import MatchError, MatchOptions, run_match_processes

    options = MatchOptions(
        args.config_dir, args.opponents, args.duration, args.seed, args.out,
        cameras=not args.no_cameras,
    )  # fmt: skip
    progress = sys.stderr if sys.stderr.isatty() else None
    try:
        summary = asyncio.run(run_match_processes(options, progress))
    except MatchError as e:  # the world died, or a process would not start: not a usage error
        print(f"csfd match: error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(summary) if args.json else _format(summary))
    return 0
