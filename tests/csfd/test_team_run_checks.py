"""`csfd team run` checks the whole team before any robot starts: a broken robot file, or a
team already running here, is one error line and exit 2, with nothing started."""

from __future__ import annotations

import asyncio
from pathlib import Path

from csfd.status import request_status, socket_path
from tests.conftest import CLI_STEP_S, copy_etc, csfd_spawned, first_status, run_csfd

STATUS_TIMEOUT_S = 5.0


def test_one_broken_robot_file_stops_the_whole_team_before_any_robot_starts(
    tmp_path: Path,
) -> None:
    etc = copy_etc(tmp_path)
    bravo = etc / "robots" / "bravo.toml"
    bravo.write_text(bravo.read_text() + "\n[loop]\nperiod_s = -1.0\n")
    done = run_csfd("team", "run", "--sim", "--config-dir", str(etc), "--duration", "30")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "bravo.toml" in lines[0]
    assert "period_s" in lines[0]
    # Nobody was started: no status socket was ever made.
    assert not (tmp_path / "run").exists() or not any((tmp_path / "run").iterdir())


async def test_a_second_team_on_the_same_configuration_is_one_line_and_exit_2(
    tmp_path: Path,
) -> None:
    etc = copy_etc(tmp_path)
    first = ("team", "run", "--sim", "--robots", "alpha", "--config-dir", str(etc))
    async with csfd_spawned(*first, "--duration", "300"):
        path = socket_path(str(tmp_path / "run"), "alpha")
        await first_status(path, CLI_STEP_S, STATUS_TIMEOUT_S)
        second = await asyncio.to_thread(
            run_csfd, "team", "run", "--sim", "--robots", "alpha", "bravo",
            "--config-dir", str(etc), "--duration", "30",
        )  # fmt: skip
        assert second.returncode == 2
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1, second.stderr
        assert "already running here: alpha" in lines[0]
        # The first team is untouched by the attempt.
        assert (await request_status(path, STATUS_TIMEOUT_S))["robot"] == "alpha"


async def test_a_daemon_that_does_not_stop_is_killed_and_reported_without_a_traceback(
    tmp_path: Path,
) -> None:
    import os
    import signal

    from tests import processes

    etc = copy_etc(tmp_path)
    team = ("team", "run", "--sim", "--robots", "alpha", "--config-dir", str(etc))
    async with csfd_spawned(*team, "--duration", "300") as proc:
        path = socket_path(str(tmp_path / "run"), "alpha")
        pid = int((await first_status(path, CLI_STEP_S, STATUS_TIMEOUT_S))["pid"])
        os.kill(pid, signal.SIGSTOP)  # frozen: it cannot act on the team's SIGTERM
        proc.send_signal(signal.SIGINT)
        async with asyncio.timeout(CLI_STEP_S):
            code = await proc.wait()
        assert proc.stderr is not None
        err = (await proc.stderr.read()).decode()
    assert code == 1
    assert "alpha did not stop within" in err
    assert "alpha: exit -9" in err
    assert "Traceback" not in err
    assert not processes.live_members(proc.pid)
