"""Command-line start-up: how long `csfd --help`, a config error and a bad option take.

Runs each case as a fresh `python -m csfd ...` process --runs times and prints the median
wall time next to the interpreter's own start-up (`python -c pass`) measured in the same run,
and their ratio. The cases: `csfd --help`, `csfd run --robot nosuch` (a config error),
`csfd bench loop --seconds -1` (a bad option) and `csfd plan --plot /nonexistent/x.png`.
`--checkout DIR` runs the csfd of another checkout (e.g. an older commit in a git worktree),
for before/after figures on the same machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from csfd.cliargs import positive_int

# A start-up that takes this long is broken, not slow: stop waiting and say so.
PROCESS_TIMEOUT_S = 60.0
REPO = Path(__file__).resolve().parents[2]

# label, arguments after `python -m csfd`, the exit code it must end with
CASES: tuple[tuple[str, tuple[str, ...], int], ...] = (
    ("csfd --help", ("--help",), 0),
    ("csfd run --robot nosuch", ("run", "--robot", "nosuch"), 2),
    ("csfd bench loop --seconds -1", ("bench", "loop", "--seconds", "-1"), 2),
    (
        "csfd plan --plot /nonexistent/x.png",
        ("plan", "--scenario", "-", "--plot", "/nonexistent/x.png"),
        2,
    ),
)


@dataclass(frozen=True, slots=True)
class Case:
    command: str
    median_s: float
    min_s: float
    ratio_to_interpreter: float
    exit_code: int
    expected_exit_code: int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=positive_int, default=5, help="processes per case (default 5)")
    p.add_argument(
        "--checkout",
        type=Path,
        default=REPO,
        metavar="DIR",
        help="the checkout whose csfd to run (default: this one)",
    )


def _wall_s(argv: list[str], cwd: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    done = subprocess.run(
        argv,
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        timeout=PROCESS_TIMEOUT_S,
        check=False,
    )
    return time.perf_counter() - t0, done.returncode


def _times(argv: list[str], cwd: Path, runs: int) -> tuple[list[float], int]:
    times, code = [], 0
    for _ in range(runs):
        t, code = _wall_s(argv, cwd)
        times.append(t)
    return times, code


def run(args: argparse.Namespace) -> int:
    checkout: Path = args.checkout.resolve()
    if not (checkout / "csfd" / "__main__.py").is_file():
        print(f"csfd: error: {checkout} has no csfd package to run", file=sys.stderr)
        return 2
    base, _ = _times([sys.executable, "-c", "pass"], checkout, args.runs)
    baseline_s = statistics.median(base)
    cases = []
    for label, cli_args, expected in CASES:
        # Started from the checkout: `-m csfd` takes that tree's package.
        times, code = _times([sys.executable, "-m", "csfd", *cli_args], checkout, args.runs)
        median = statistics.median(times)
        cases.append(Case(label, median, min(times), median / baseline_s, code, expected))
    wrong = [c for c in cases if c.exit_code != c.expected_exit_code]
    if args.json:
        print(
            json.dumps(
                {
                    "checkout": str(checkout),
                    "runs": args.runs,
                    "interpreter_median_s": baseline_s,
                    "cases": [asdict(c) for c in cases],
                }
            )
        )
    else:
        print(f"{args.runs} runs each, {checkout}; python -c pass: {baseline_s * 1e3:.0f} ms")
        for c in cases:
            print(
                f"{c.command:40s} median {c.median_s * 1e3:6.0f} ms  min {c.min_s * 1e3:6.0f} ms"
                f"  {c.ratio_to_interpreter:5.1f} x interpreter  exit {c.exit_code}"
            )
    for c in wrong:
        print(
            f"csfd: error: {c.command} exited {c.exit_code}, expected {c.expected_exit_code}",
            file=sys.stderr,
        )
    return 1 if wrong else 0
