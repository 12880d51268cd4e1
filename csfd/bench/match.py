"""Fast matches (`csfd match --fast`): how much faster than real time a 4 v 4 match with the
full decision stack plays on this machine, where each robot-cycle's time goes, and how the
team does against each opponent preset.

Plays `--matches` fast matches against each preset of `--opponents` (match k with seed
S+k), then the same matches with the positioning-only team (`[behaviour] mode =
"positioning"`) as the baseline in the same run. Prints the speed-up (world seconds per
wall second from the kick-off on, the median over the matches), the cost per robot-cycle by
stage of the control cycle (csfd.robot.StageTimes) and by the daemons' other components
(drivers, device simulators, camera, teamnet, timeouts; csfd.sim.fast.TimingLoop), the
world's share, and per preset the totals: goals for and against, wins, draws, losses,
possession, shots and shots on target. All times are wall time in one process (on a busy
machine they include time the process waited for a core).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from collections.abc import Callable, Sequence
from typing import Any

from csfd.cliargs import add_config_dir, positive_float, positive_int
from csfd.config import config_digest, load_team
from csfd.progress import steps
from csfd.sim.fast import FastOptions, has_behaviour_mode, run_fast
from csfd.sim.launcher import commit_of
from csfd.sim.match_config import load_match_config

BASELINE_MODE = "positioning"
# Figures that the match summary may carry per match (the skills' own), totalled if present.
OPTIONAL_SHARES = ("saves_share", "still_keeper_saves_share")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--duration", type=positive_float, default=600.0, metavar="S",
        help="playing time of each match, both halves (default 600)",
    )  # fmt: skip
    p.add_argument(
        "--opponents", type=_presets, default=("zonal",), metavar="PRESET[,PRESET...]",
        help="the opponent presets to play (default zonal)",
    )  # fmt: skip
    p.add_argument("--matches", type=positive_int, default=1, help="matches per preset")
    p.add_argument("--seed", type=int, default=0, help="match k plays with seed S+k")
    add_config_dir(p)


def _presets(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("name at least one preset")
    return names


def _weighted(summaries: Sequence[dict[str, Any]], key: str) -> dict[str, float]:
    """`costs[key]` (ms per robot-cycle) over all the matches, weighted by their cycles."""
    total: dict[str, float] = {}
    cycles = 0
    for s in summaries:
        costs = s["costs"]
        n = costs.get("robot_cycles", 0)
        cycles += n
        for k, v in costs.get(key, {}).items():
            total[k] = total.get(k, 0.0) + v * n
    return {k: round(v / cycles, 4) for k, v in sorted(total.items())} if cycles else {}


def _per_cycle(summaries: Sequence[dict[str, Any]], key: str) -> float:
    cycles = sum(s["costs"].get("robot_cycles", 0) for s in summaries)
    total = sum(s["costs"].get(key, 0.0) * s["costs"].get("robot_cycles", 0) for s in summaries)
    return round(total / cycles, 4) if cycles else 0.0


def totals(summaries: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One preset's totals over its matches."""
    us = [s["score"]["us"] for s in summaries]
    them = [s["score"]["them"] for s in summaries]
    out: dict[str, Any] = {
        "matches": len(summaries),
        "for": sum(us),
        "against": sum(them),
        "wins": sum(a > b for a, b in zip(us, them, strict=True)),
        "draws": sum(a == b for a, b in zip(us, them, strict=True)),
        "losses": sum(a < b for a, b in zip(us, them, strict=True)),
        "possession_share": round(statistics.fmean(s["possession_share"] for s in summaries), 4),
        "shots": {t: sum(s["shots"][t] for s in summaries) for t in ("us", "them")},
        "shots_on_target": {
            t: sum(s["shots_on_target"][t] for s in summaries) for t in ("us", "them")
        },
        "speedup": statistics.median(s["speedup"] for s in summaries),
        "cpu_speedup": _median_of(summaries, "cpu_speedup"),
        "finished": all(s["finished"] for s in summaries),
    }
    for key in OPTIONAL_SHARES:
        # Pooled over the matches' far shots (csfd.sim.saves), not a mean of the shares.
        pairs = [
            (s[key], s.get("far_shots_on_target", 1)) for s in summaries if s.get(key) is not None
        ]
        shots = sum(n for _, n in pairs)
        if shots:
            out[key] = round(sum(v * n for v, n in pairs) / shots, 4)
    skills = [s["skills"] for s in summaries if isinstance(s.get("skills"), dict)]
    if skills:
        out["skills"] = _skill_totals(skills)
    return out


def _median_of(summaries: Sequence[dict[str, Any]], key: str) -> float | None:
    """The median of a figure the summaries carry (None where none does)."""
    values = [s[key] for s in summaries if s.get(key) is not None]
    return statistics.median(values) if values else None


def _skill_totals(items: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """{skill: {"starts", "mean_s"}} over several matches: starts summed, the mean duration
    weighted by them."""
    starts: dict[str, int] = {}
    seconds: dict[str, float] = {}
    for item in items:
        for name, use in item.items():
            n = int(use.get("starts", 0))
            starts[name] = starts.get(name, 0) + n
            seconds[name] = seconds.get(name, 0.0) + n * float(use.get("mean_s", 0.0))
    return {
        name: {"starts": n, "mean_s": round(seconds[name] / n, 3) if n else 0.0}
        for name, n in sorted(starts.items())
    }


def play(
    args: argparse.Namespace, mode: str | None, advance: Callable[[int], None]
) -> dict[str, list[dict[str, Any]]]:
    """Every preset's matches with `[behaviour] mode` = `mode` (None: as configured)."""
    out: dict[str, list[dict[str, Any]]] = {}
    for preset in args.opponents:
        out[preset] = []
        for k in range(args.matches):
            played = [0]

            def progress(status: dict[str, Any], played: list[int] = played) -> None:
                now = int(status["played_s"])
                if now > played[0]:
                    advance(now - played[0])
                    played[0] = now

            options = FastOptions(
                args.config_dir, preset, args.duration, args.seed + k, behaviour_mode=mode
            )
            summary = run_fast(options, progress)
            if summary["stopped"]:
                # Ctrl-C or SIGTERM ended this match early: the bench ends too (exit 130),
                # rather than going on with the next match.
                raise KeyboardInterrupt
            advance(max(int(args.duration) - played[0], 0))
            out[preset].append(summary)
    return out


def run(args: argparse.Namespace) -> int:
    baseline_differs = has_behaviour_mode(args.config_dir)
    baseline_mode = BASELINE_MODE if baseline_differs else None
    total = 2 * len(args.opponents) * args.matches * int(args.duration)
    with steps("fast matches (game seconds)", total) as advance:
        ours = play(args, None, advance)
        baseline = play(args, baseline_mode, advance)
    every = [s for matches in ours.values() for s in matches]
    every_baseline = [s for matches in baseline.values() for s in matches]
    figures: dict[str, Any] = {
        "speedup": statistics.median(s["speedup"] for s in every),
        "cpu_speedup": _median_of(every, "cpu_speedup"),
        "stages_ms": _weighted(every, "stages_ms"),
        "components_ms": _weighted(every, "components_ms"),
        "world_ms": _per_cycle(every, "world_ms"),
        "total_ms": _per_cycle(every, "total_ms"),
        "presets": {p: totals(m) for p, m in ours.items()},
        "baseline": {p: totals(m) for p, m in baseline.items()},
        "baseline_speedup": statistics.median(s["speedup"] for s in every_baseline),
        "baseline_cpu_speedup": _median_of(every_baseline, "cpu_speedup"),
        "baseline_stages_ms": _weighted(every_baseline, "stages_ms"),
        "baseline_mode": baseline_mode,
        # False: this build has no [behaviour] mode, so both runs are the same team.
        "baseline_differs": baseline_differs,
        "duration_s": args.duration,
        "matches": args.matches,
        "opponents": list(args.opponents),
        "seed": args.seed,
        "commit": commit_of(),
        "config_digest": config_digest(
            {"match": load_match_config(args.config_dir), "team": load_team(args.config_dir)}
        ),
        "load_avg": [round(x, 2) for x in os.getloadavg()],
        "cpu_count": os.cpu_count(),
    }
    print(json.dumps(figures) if args.json else _format(figures))
    return 0


def _format(f: dict[str, Any]) -> str:
    lines = [
        f"{f['matches']} x {f['duration_s']:.0f} s per preset: speed-up {f['speedup']:.2f}x "
        f"(baseline {f['baseline_speedup']:.2f}x), {f['total_ms']:.2f} ms per robot-cycle",
        f"per CPU second of the process (a core of its own): speed-up {f['cpu_speedup']}x "
        f"(baseline {f['baseline_cpu_speedup']}x)",
        "per robot-cycle, control cycle stages (ms): "
        + ", ".join(f"{k} {v:.3f}" for k, v in f["stages_ms"].items()),
        "per robot-cycle, components (ms): "
        + ", ".join(f"{k} {v:.3f}" for k, v in f["components_ms"].items())
        + f", world {f['world_ms']:.3f}",
    ]
    if not f["baseline_differs"]:
        lines.append("baseline: this build has no [behaviour] mode: both runs are the same team")
    for side in ("presets", "baseline"):
        for name, t in f[side].items():
            lines.append(
                f"  {side:8} {name:9} {t['for']}:{t['against']} (W{t['wins']} D{t['draws']} "
                f"L{t['losses']}), possession {100 * t['possession_share']:.0f} %, shots "
                f"{t['shots']['us']}/{t['shots']['them']} (on target "
                f"{t['shots_on_target']['us']}/{t['shots_on_target']['them']})"
            )
    lines.append(
        f"commit {f['commit']}, seed {f['seed']}, config {f['config_digest']}, "
        f"load {f['load_avg']} on {f['cpu_count']} cores"
    )
    return "\n".join(lines)
