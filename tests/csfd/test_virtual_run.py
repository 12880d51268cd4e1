"""`csfd run --sim --clock virtual` runs the whole daemon, devices included, on the virtual
clock: the drivers and the simulated devices talk over in-process lines and wait on the same
clock, so 30 simulated seconds of driving take a few seconds of wall time."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import log_events, run_csfd


def test_the_daemon_drives_its_simulated_base_in_virtual_time(etc_copy: Path) -> None:
    done = run_csfd(
        "run", "--sim", "--robot", "alpha", "--config-dir", str(etc_copy), "--clock", "virtual",
        "--duration", "30", "--goto", "2,1", "--log-format", "json",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    events = log_events(done.stderr)
    messages = [e["msg"] for e in events]
    # The simulated base drove the robot from its start (-0.8, 0) to the commanded place.
    assert "arrived at target (+2.00, +1.00)" in messages
    assert any("stopped, motors off" in m for m in messages)
