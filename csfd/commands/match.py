"""`csfd match`: a real-time match of our four daemons in one shared simulated world.

    csfd match [--config-dir DIR] [--opponents swarm|zonal|reactive|none] [--duration S]
               [--seed N] [--out DIR] [--no-cameras] [--view [PORT]] [--json]
               [--take-off NAME@S] [--put-back NAME@S]
    csfd match --fast [--link-latency-ms MS] [--link-loss P] ...   (virtual time)
    csfd match --fast --opponents csfd ...   (our team against itself: fast only)

The world host (csfd.sim.host: physics, referee, opponents, our robots' simulated Pioneers
and lasers on ptys) and one `csfd run` daemon per robot in hardware mode, each in its own
process group; a live status line on a terminal (game clock, score, roles), then a summary
(`--json`: one JSON object as the last line). Ctrl-C ends the match early with its summary,
exit 0; every process is reaped on every path (docs/match.md).

`--fast` plays the same match in this one process on a virtual clock (csfd.sim.fast), as
fast as the machine computes it and the same for the same `--seed`.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from csfd.cliargs import add_config_dir, non_negative_float, positive_float, probability
from csfd.commands.view import DEFAULT_PORT, view_port
from csfd.errors import UsageError

if TYPE_CHECKING:
    from csfd.sim.launcher import RobotChange

# "csfd": our team against itself, fast only (csfd.sim.versus).
OPPONENTS = ("swarm", "zonal", "reactive", "none", "csfd")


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
    p.add_argument(
        "--view", nargs="?", type=view_port, const=DEFAULT_PORT, default=None, metavar="PORT",
        help=f"serve csfd view beside the match on ws://127.0.0.1:PORT (default {DEFAULT_PORT})",
    )  # fmt: skip
    p.add_argument(
        "--take-off", action="append", default=[], metavar="NAME@S",
        help="carry robot NAME off the field at S seconds of play (its daemon stops); repeat",
    )  # fmt: skip
    p.add_argument(
        "--put-back", action="append", default=[], metavar="NAME@S",
        help="put robot NAME back at S seconds of play (its daemon starts again); repeat",
    )  # fmt: skip
    p.add_argument(
        "--fast", action="store_true",
        help="virtual time, in this process: as fast as the machine computes, repeatable by seed",
    )  # fmt: skip
    p.add_argument(
        "--link-latency-ms", type=non_negative_float, default=None, metavar="MS",
        help="--fast: the team network's one-way latency (default 5 ms, jitter 2 ms)",
    )  # fmt: skip
    p.add_argument(
        "--link-loss", type=probability, default=None, metavar="P",
        help="--fast: the share of team messages lost (default 0.01)",
    )  # fmt: skip
    p.set_defaults(handler=handle)


def _format(summary: dict[str, Any]) -> str:
    score = summary["score"]
    lines = [
        f"{'final whistle' if summary['finished'] else 'stopped'} after "
        f"{summary['duration_s']:.1f} s of play ({summary['wall_s']:.1f} s wall, speed-up "
        f"{summary.get('speedup') or 0.0:.2f}): "
        f"us {score['us']} - {score['them']} them, against {summary['opponents']}",
        f"possession {100.0 * summary['possession_share']:.0f} %, shots us "
        f"{summary['shots']['us']} ({summary['shots_on_target']['us']} on target), them "
        f"{summary['shots']['them']} ({summary['shots_on_target']['them']} on target)",
    ]
    # csfd vs csfd: the other side's daemons after ours
    for name, r in (summary["robots"] | summary.get("opponent_robots", {})).items():
        roles = ", ".join(f"{k} {v:.0f} s" for k, v in r["roles_s"].items()) or "no role"
        lines.append(
            f"  {name:9} loop p99 {r['loop_p99_ms']} ms, overruns {r['overruns']}, skipped "
            f"{r['skipped_ticks']}, {r['distance_m']} m driven; {roles}"
        )
    lines.append(f"commit {summary['commit']}, seed {summary['seed']}, "
                 f"config {summary['config_digest']}, load {summary['load_avg']}")  # fmt: skip
    return "\n".join(lines)


def handle(args: argparse.Namespace) -> int:
    if args.fast:
        return _fast(args)
    if args.opponents == "csfd":
        raise UsageError("--opponents csfd is for --fast only (eight daemons in real time do "
                         "not fit on two cores)")  # fmt: skip
    if args.link_latency_ms is not None or args.link_loss is not None:
        raise UsageError("--link-latency-ms and --link-loss are for --fast (in real time, the "
                         "team network is the loopback's)")  # fmt: skip
    from csfd.sim.launcher import MatchError, MatchOptions, run_match_processes

    changes = _changes(args)
    options = MatchOptions(
        args.config_dir, args.opponents, args.duration, args.seed, args.out,
        cameras=not args.no_cameras, view_port=args.view, changes=changes,
    )  # fmt: skip
    progress = sys.stderr if sys.stderr.isatty() else None
    try:
        summary = asyncio.run(run_match_processes(options, progress))
    except MatchError as e:  # the world died, or a process would not start: not a usage error
        print(f"csfd match: error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(summary) if args.json else _format(summary))
    return 0


def _changes(args: argparse.Namespace) -> tuple[RobotChange, ...]:
    """--take-off and --put-back, as the match takes them (checked against the team there)."""
    from csfd.sim.launcher import RobotChange

    return (*(RobotChange.parse(s, put_back=False) for s in args.take_off),
            *(RobotChange.parse(s, put_back=True) for s in args.put_back))  # fmt: skip


def _fast(args: argparse.Namespace) -> int:
    import dataclasses

    from csfd.sim.fast import DEFAULT_LINK, FastMatchError, FastOptions, run_fast

    if args.view is not None:
        raise UsageError("--view is for the real-time match (the view reads the team's zenoh "
                         "traffic; a fast match's team talks in this process only)")  # fmt: skip
    link = DEFAULT_LINK
    if args.link_latency_ms is not None:
        latency_s = args.link_latency_ms / 1000.0
        link = dataclasses.replace(
            link, latency_s=latency_s, jitter_s=min(link.jitter_s, latency_s)
        )
    if args.link_loss is not None:
        link = dataclasses.replace(link, loss=args.link_loss)
    options = FastOptions(
        args.config_dir, args.opponents, args.duration, args.seed, link,
        cameras=not args.no_cameras, mcap_dir=None if args.out is None else args.out / "mcap",
        changes=_changes(args),
    )  # fmt: skip
    line = StatusLine(sys.stderr) if sys.stderr.isatty() else None
    try:
        summary = run_fast(options, None if line is None else line.show)
    except FastMatchError as e:
        print(f"csfd match: error: {e}", file=sys.stderr)
        return 1
    finally:
        if line is not None:
            line.close()
    print(json.dumps(summary) if args.json else _format(summary))
    return 0


class StatusLine:
    """The live status line of a fast match on a terminal: phase, game clock, score, roles,
    and how fast it goes."""

    def __init__(self, out: Any) -> None:
        self.out = out
        self.drawn = False

    def show(self, status: dict[str, Any]) -> None:
        score = status["score"]
        roles = " ".join(f"{r}:{role or '-'}" for r, role in status["roles"].items())
        wall = status.get("wall_s") or 0.0
        speed = f"{status['world_s'] / wall:4.1f}x" if wall > 0 else "   -"
        line = (
            f"{status['phase']:>9} half {status['half']} {status['played_s']:6.1f} s  "
            f"us {score['us']} - {score['them']} them  {roles}  {speed}"
        )
        self.out.write("\r\x1b[2K" + line)
        self.out.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.out.write("\n")
            self.out.flush()
