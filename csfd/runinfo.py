"""Run metadata: what a figure or a log was made by (commit, seed, config digest, machine load).

Every game log carries it as an MCAP metadata record named `run` (csfd.gamelog), and the
`--json` outputs that quote figures carry it under `run`, so two results can be told apart
or matched later: the same commit, seed and config digest ran the same code on the same
settings; the load says how busy the machine was (figures from a loaded machine are slower).

    info = run_info(seed=3, config_digest="0123456789ab")
    info.as_dict()      # {"commit": ..., "seed": 3, "config_digest": ..., "load_avg": [...], ...}
    info.as_strings()   # the same as str -> str, for an MCAP metadata record
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
# `git rev-parse` answers in milliseconds; past this the commit is "unknown", never a hang.
GIT_TIMEOUT_S = 10.0
UNKNOWN = "unknown"
# The environment variable by which `csfd match` tells its daemons the match's seed (for
# the run metadata of their logs; a robot on the field has none).
SEED_ENV = "CSFD_RUN_SEED"


@functools.cache
def commit() -> str:
    """The checkout's commit (12 hex digits, "+dirty" with uncommitted changes to tracked
    files), or "unknown" outside a git checkout (an installed wheel)."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"], cwd=REPO, capture_output=True,
            text=True, timeout=GIT_TIMEOUT_S, check=False,
        )  # fmt: skip
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
            capture_output=True, text=True, timeout=GIT_TIMEOUT_S, check=False,
        )  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return UNKNOWN
    sha = head.stdout.strip()
    if not sha:
        return UNKNOWN
    return f"{sha}+dirty" if dirty.stdout.strip() else sha


def load_avg() -> list[float]:
    """The 1, 5 and 15 minute load averages, rounded to 0.01."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


@dataclass(frozen=True, slots=True)
class RunInfo:
    commit: str
    seed: int | None
    config_digest: str | None
    load_avg: tuple[float, ...]
    started_utc: str
    host: str
    python: str
    cpus: int

    def as_dict(self) -> dict[str, Any]:
        return {
            "commit": self.commit,
            "seed": self.seed,
            "config_digest": self.config_digest,
            "load_avg": list(self.load_avg),
            "started_utc": self.started_utc,
            "host": self.host,
            "python": self.python,
            "cpus": self.cpus,
        }

    def as_strings(self) -> dict[str, str]:
        """For an MCAP metadata record (string values only): JSON for the non-strings."""
        return {k: v if isinstance(v, str) else json.dumps(v) for k, v in self.as_dict().items()}


def run_info(*, seed: int | None = None, config_digest: str | None = None) -> RunInfo:
    """The metadata of a run starting now."""
    return RunInfo(
        commit=commit(),
        seed=seed,
        config_digest=config_digest,
        load_avg=tuple(load_avg()),
        started_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        host=platform.node(),
        python=platform.python_version() or sys.version.split()[0],
        cpus=os.cpu_count() or 0,
    )


def with_run_info(handler: Callable[[argparse.Namespace], int]) -> Callable[[Any], int]:
    """`handler` (a command's) whose `--json` output carries the run metadata: its last
    line, a JSON object, gains `run` (`run_info()`, the seed of `--seed` if given) unless it
    has one. The output is held until the handler returns (a `--json` output is one line at
    the end); without `--json` nothing changes."""

    def wrapped(args: argparse.Namespace) -> int:
        if not getattr(args, "json", False):
            return handler(args)
        seed = getattr(args, "seed", None)
        info = run_info(seed=seed if isinstance(seed, int) else None)  # as the run starts
        buffer = io.StringIO()
        try:
            with contextlib.redirect_stdout(buffer):
                return handler(args)
        finally:  # what it printed goes out however it ended
            sys.stdout.write(_with_run(buffer.getvalue(), info))
            sys.stdout.flush()

    return wrapped


def _with_run(text: str, run: RunInfo) -> str:
    """`text` with `run` added to its JSON object: the last line, or the whole text when it
    is one indented object."""
    lines = text.splitlines()
    if not lines:
        return text
    info = run.as_dict()
    for candidate, indent in ((lines[-1], None), (text, 2)):
        try:
            value = json.loads(candidate)
        except json.JSONDecodeError:
            continue
        if not isinstance(value, dict) or "run" in value:
            return text
        if indent is None:
            return "\n".join([*lines[:-1], json.dumps(value | {"run": info})]) + "\n"
        return json.dumps(value | {"run": info}, indent=indent) + "\n"
    return text


def run_line(seed: int | None = None) -> str:
    """The first line of a JSON-lines stream: `{"run": {...}}`, the run metadata alone."""
    return json.dumps({"run": run_info(seed=seed).as_dict()})


def with_run_line(handler: Callable[[argparse.Namespace], int]) -> Callable[[Any], int]:
    """`handler` (a command's that streams JSON lines with `--json`) whose stream starts with
    one line `{"run": {...}}` (`run_line`); without `--json` nothing changes."""

    def wrapped(args: argparse.Namespace) -> int:
        if getattr(args, "json", False):
            seed = getattr(args, "seed", None)
            sys.stdout.write(run_line(seed if isinstance(seed, int) else None) + "\n")
            sys.stdout.flush()
        return handler(args)

    return wrapped
