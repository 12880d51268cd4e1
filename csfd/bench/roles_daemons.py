"""`csfd bench roles --daemons`: the paper's table 1 and formation figures measured on our
own daemons, not on the separate coordination simulation.

Plays `--matches` fast matches (csfd.sim.fast: the four daemons and the world on one virtual
clock, seeds `--seed`, `--seed`+1, ...) of `--seconds` against `--opponents`, each recording
its game logs, and reads them back with `csfd report`'s statistics (csfd.gamelog.report):
once with the configured coordination and once with the ART-style baseline (every robot's
coordination as `art_baseline`), same seeds. Prints both tables next to the paper's and the
ratio of the not-unique shares. `--keep DIR` keeps the logs (`csfd report DIR/csfd`).

The drop-a-robot runs stay on the simulation (`csfd bench roles --drop ...`): a fast match
cannot take a robot off yet.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from csfd.config import Config
from csfd.model.roles import FIELD_ROLES

LABELS = ("csfd", "art-baseline")


def _art(config: Config) -> Config:
    from csfd.bench.roles import art_baseline

    return dataclasses.replace(config, coordination=art_baseline(config.coordination))


def play_matches(
    args: argparse.Namespace, out: Path, configure: Callable[[Config], Config] | None
) -> dict[str, Any]:
    """`args.matches` fast matches recorded under `out`, and their pooled report."""
    from csfd.gamelog.reader import find_matches, read_match
    from csfd.gamelog.report import match_json, report
    from csfd.progress import steps
    from csfd.sim.fast import FastOptions, run_fast

    summaries = []
    with steps(f"{out.name}: {args.matches} fast match(es)", args.matches) as advance:
        for i in range(args.matches):
            options = FastOptions(
                args.config_dir, args.opponents, args.seconds, args.seed + i,
                mcap_dir=out / f"match-{i:02d}" / "mcap", configure=configure,
            )  # fmt: skip
            summaries.append(run_fast(options))
            advance(1)
    logs = [read_match(d) for d in find_matches(out)]
    pooled, figures = report(logs)
    pooled["per_match"] = [match_json(f) for f in figures]
    pooled["speedups"] = [s.get("speedup") for s in summaries]
    return pooled


def _not_unique(result: dict[str, Any]) -> float:
    return sum(result["table1"][r.value]["not_unique_share"] or 0.0 for r in FIELD_ROLES)


def run(args: argparse.Namespace) -> int:
    from csfd.gamelog.report import format_report
    from csfd.runinfo import run_info

    info = run_info(seed=args.seed)
    runs: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="csfd-bench-roles-") as tmp:
        root = args.keep if args.keep is not None else Path(tmp)
        for label, configure in zip(LABELS, (None, _art), strict=True):
            runs[label] = play_matches(args, root / label, configure)
    base = _not_unique(runs["art-baseline"])
    ratio = _not_unique(runs["csfd"]) / base if base else float("nan")
    if args.json:
        out = {"runs": runs, "not_unique_ratio_vs_baseline": ratio, "source": "daemons"}
        print(json.dumps(out | {"run": info.as_dict()}))
        return 0
    for label in LABELS:
        print(f"== {label} (our daemons in {args.matches} fast match(es))")
        print(format_report(runs[label]))
        print()
    print(f"not-unique time, csfd / art-baseline: {ratio:.2f}")
    return 0
