"""Every option is checked before any work starts: one line `csfd: error: ...`, exit 2."""

from __future__ import annotations

import pytest

from tests.cli.helpers import assert_one_error_line, csfd

MISSING_DIR = "/nonexistent/x.png"


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (("bench", "loop", "--seconds", "-1"), "--seconds: must be positive"),
        (("bench", "loop", "--period-s", "0"), "--period-s: must be positive"),
        (("bench", "planner", "--cases", "-5"), "--cases: must be at least 1"),
        (("bench", "vision", "--frames", "0"), "--frames: must be at least 1"),
        (("bench", "p2os", "--repeat", "0"), "--repeat: must be at least 1"),
        (("bench", "teamnet", "--pings", "-1"), "--pings: must be at least 1"),
        (("bench", "lms200", "--seconds", "-1"), "--seconds: must be positive"),
        (("bench", "cli", "--runs", "0"), "--runs: must be at least 1"),
        (("bench", "world", "--steps", "0"), "--steps: must be at least 1"),
        (("team", "watch", "--seconds", "-1"), "--seconds: must not be negative"),
        (("team", "watch", "--interval-s", "0"), "--interval-s: must be positive"),
        (("sim-device", "pioneer", "--loss-prob", "1.5"), "--loss-prob: must be in [0, 1]"),
        (("sim-device", "lms200", "--tcp", "70000"), "--tcp: must be a TCP port"),
        (("device", "pioneer", "--drive", "0.2"), "--drive: expected V,W"),
        (("device", "lms200", "--scans", "0"), "--scans: must be at least 1"),
        (("run", "--robot", "alpha", "--duration", "nan"), "--duration: expected a finite"),
        (("run", "--robot", "alpha", "--config-dir", "/nonexistent"), "no such directory"),
        (("match", "--fast", "--link-latency-ms", "nan"), "--link-latency-ms: expected a finite"),
        (("match", "--fast", "--link-loss", "x"), "--link-loss: expected a number, got 'x'"),
        (("match", "--fast", "--link-loss", "1.5"), "--link-loss: must be in [0, 1]"),
        (("plan", "--scenario", "-", "--plot", MISSING_DIR), "--plot"),
        (("roles", "--simulate", "10", "--plot", MISSING_DIR), "--plot"),
        (("team", "watch", "--plot", MISSING_DIR), "--plot"),
        (("vision", "--plot", MISSING_DIR), "--plot"),
        (("nosuch",), "invalid choice: 'nosuch'"),
    ],
)
async def test_a_bad_option_is_one_line_and_exit_2(argv: tuple[str, ...], says: str) -> None:
    r = await csfd(*argv)
    assert_one_error_line(r, says)
    if "--plot" in argv:
        assert "no such directory '/nonexistent'" in r.err


async def test_a_plot_into_a_directory_is_refused(tmp_path: object) -> None:
    r = await csfd("roles", "--simulate", "10", "--plot", str(tmp_path))
    assert_one_error_line(r, "is a directory")


async def test_a_file_that_is_no_scenario_is_one_error() -> None:
    # Markdown: many lines, none of them JSON (it was one error line per line of the file).
    r = await csfd("plan", "--scenario", "docs/cli.md")
    assert_one_error_line(r, "neither a JSON scenario nor JSON lines")
