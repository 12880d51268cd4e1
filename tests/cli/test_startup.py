"""`csfd --help` works as a process, and parsing needs none of the heavy packages."""

from __future__ import annotations

import json
import sys

import pytest

from csfd.commands import COMMANDS
from csfd.commands.device import KINDS
from tests import processes
from tests.cli.helpers import REPO, STEP_S, csfd

HEAVY = ("numpy", "scipy", "numba", "zenoh", "matplotlib", "cv2", "pymunk")

# Run in a fresh interpreter: which packages `main(argv)` imported, as a JSON list.
_PROBE = """
import json, sys
from csfd.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "heavy": [m for m in %r if m in sys.modules]}))
"""


def _python(code: str, *argv: str) -> str:
    """What `python -c CODE ARGV` prints, from the repository root."""
    done = processes.run([sys.executable, "-c", code, *argv], timeout_s=STEP_S, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return done.stdout


def _probe(*argv: str) -> dict[str, object]:
    result: dict[str, object] = json.loads(_python(_PROBE % (HEAVY,), *argv).splitlines()[-1])
    return result


async def test_help_lists_every_command() -> None:
    r = await csfd("--help")
    assert r.code == 0, r.err
    assert r.err == ""
    for command in COMMANDS:
        assert f"    {command.name} " in r.out or f"    {command.name}\n" in r.out, command.name


def test_importing_the_cli_imports_no_heavy_package() -> None:
    code = f"import sys, csfd.cli; print([m for m in {HEAVY!r} if m in sys.modules])"
    assert _python(code).strip() == "[]"


@pytest.mark.parametrize(
    "argv",
    [("--help",), ("bench", "--help"), ("device", "--help"), ("sim-device", "--help"),
     ("team", "--help"), ("--version",)],
)  # fmt: skip
def test_help_needs_no_heavy_package(argv: tuple[str, ...]) -> None:
    assert _probe(*argv) == {"code": 0, "heavy": []}


# Every command's own --help, and each device kind's: a command module defers its work's
# imports to its handler, so its options are told (and checked) at once. Of the benchmarks
# these; the others import what they measure with their module (docs/benchmarks.md).
_LIGHT_BENCHES = ("loop", "roles", "p2os", "world", "render", "cli", "gamelog")
_COMMAND_HELPS = [
    *((c.name, "--help") for c in COMMANDS),
    *((side, kind, "--help") for side in ("device", "sim-device") for kind, _, _ in KINDS),
    *(("bench", name, "--help") for name in _LIGHT_BENCHES),
]


@pytest.mark.parametrize("argv", _COMMAND_HELPS, ids=" ".join)
def test_a_commands_help_needs_no_heavy_package(argv: tuple[str, ...]) -> None:
    assert _probe(*argv) == {"code": 0, "heavy": []}


@pytest.mark.parametrize(
    "argv",
    [("run", "--robot", "nosuch"), ("run", "--robot", "alpha", "--config-dir", "/nonexistent")],
    ids=" ".join,
)
def test_a_config_error_comes_before_the_daemon_is_imported(argv: tuple[str, ...]) -> None:
    assert _probe(*argv) == {"code": 2, "heavy": []}


def test_a_bad_option_stops_before_its_benchmark_runs() -> None:
    # bench loop's work (numpy, the control loop) is imported only when it runs.
    assert _probe("bench", "loop", "--seconds", "-1") == {"code": 2, "heavy": []}
