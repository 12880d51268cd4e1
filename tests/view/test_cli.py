"""`csfd view` and `csfd match --view` on bad input: one clear line on stderr, exit 2."""

from __future__ import annotations

from pathlib import Path

from csfd.view.server import ViewServer
from tests.conftest import copy_etc, run_csfd

USAGE = 2


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("csfd: error: ")
    return lines[0]


def test_a_port_in_use_is_one_line(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    taken = ViewServer("127.0.0.1", 0)
    try:
        done = run_csfd("view", "--config-dir", str(etc), "--no-multicast",
                        "--port", str(taken.port))  # fmt: skip
    finally:
        taken.close()
    assert done.returncode == USAGE
    assert f"cannot serve on 127.0.0.1:{taken.port}" in one_error_line(done.stderr)


def test_nothing_to_replay_is_one_line(tmp_path: Path) -> None:
    done = run_csfd("view", "--replay", str(tmp_path / "nothing"))
    assert done.returncode == USAGE
    assert "no such file or directory" in one_error_line(done.stderr)
    done = run_csfd("view", "--replay", str(tmp_path))
    assert done.returncode == USAGE
    assert "no .mcap files" in one_error_line(done.stderr)


def test_a_view_of_a_fast_match_is_refused() -> None:
    done = run_csfd("match", "--fast", "--view", "--duration", "1")
    assert done.returncode == USAGE
    assert "--view is for the real-time match" in one_error_line(done.stderr)


def test_a_missing_observer_certificate_is_one_line_that_says_how_to_make_it(
    tmp_path: Path,
) -> None:
    etc = copy_etc(tmp_path)
    for f in (etc / "zenoh" / "pki").glob("observer.*"):
        f.unlink()
    done = run_csfd("view", "--config-dir", str(etc), "--no-multicast", "--port", "0")
    assert done.returncode == USAGE
    line = one_error_line(done.stderr)
    assert "observer.crt" in line
    assert "csfd team certs" in line
