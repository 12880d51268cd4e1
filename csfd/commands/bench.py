"""`csfd bench NAME`: benchmarks (not tests); each prints medians and a ratio against a
baseline measured in the same run.

A benchmark is a module in csfd.bench with `add_arguments(parser)` and `run(args) -> int`,
listed in BENCHES; it is imported only when chosen.
"""

from __future__ import annotations

import argparse
import importlib
from functools import partial

from csfd.cliargs import Command, add_commands
from csfd.runinfo import with_run_info

# name, one-line help, module
BENCHES: tuple[tuple[str, str, str], ...] = (
    ("loop", "control loop lateness: the deadline loop against a naive one", "csfd.bench.loop"),
    ("roles", "role assignment: table 1 on our daemons, against ART-style", "csfd.bench.roles"),
    ("planner", "path planning: the paper's 5000 random cases", "csfd.bench.planner"),
    ("vision", "vision pipeline time per frame against plain OpenCV", "csfd.bench.vision"),
    ("lms200", "LMS200 scan decoding and end-to-end scan rate", "csfd.bench.lms200"),
    ("p2os", "P2OS SIP decoding and connecting", "csfd.bench.p2os"),
    ("teamnet", "team network: latency, CPU and failure detection", "csfd.bench.teamnet"),
    ("world", "match world: one step of 8 robots against an empty world", "csfd.bench.world"),
    (
        "localization",
        "laser localization against the truth, odometry and a particle filter",
        "csfd.bench.localization",
    ),
    ("match", "fast matches: speed-up, cost per robot-cycle by stage, results", "csfd.bench.match"),
    ("worldmodel", "the ball: own filter and team fusion vs truth", "csfd.bench.worldmodel"),
    (
        "render",
        "synthetic camera: one frame, compiled against the numpy reference",
        "csfd.bench.render",
    ),
    ("cli", "command line start-up: --help and a config error", "csfd.bench.cli"),
    ("gamelog", "game log: loop CPU per cycle recorded vs not, and size", "csfd.bench.gamelog"),
)


def configure(parser: argparse.ArgumentParser) -> None:
    benches = [Command(name, text, partial(_configure, module)) for name, text, module in BENCHES]
    add_commands(parser, "bench", benches, metavar="NAME")


def _configure(module_name: str, parser: argparse.ArgumentParser) -> None:
    module = importlib.import_module(module_name)
    parser.description = module.__doc__
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    module.add_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    # The --json figures carry the run metadata (commit, seed, config digest, load).
    parser.set_defaults(handler=with_run_info(module.run))
