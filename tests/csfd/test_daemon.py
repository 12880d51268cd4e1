"""The daemon as a process: systemd notify protocol, watchdog, status, signals, bad input."""

from __future__ import annotations

import asyncio
import json
import math
import os
import signal
import socket
import subprocess
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from csfd.status import request_status, socket_path
from tests.conftest import copy_etc

# Generous bounds against hangs on a loaded machine; they are not performance limits.
START_TIMEOUT_S = 20.0
EVENT_TIMEOUT_S = 10.0


class NotifyListener:
    """A fake systemd: a datagram socket whose path goes into NOTIFY_SOCKET."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.setblocking(False)
        self.messages: list[str] = []

    async def next(self) -> str:
        loop = asyncio.get_running_loop()
        data = await loop.sock_recv(self.sock, 4096)
        msg = data.decode()
        self.messages.append(msg)
        return msg

    async def wait_for(self, wanted: str) -> None:
        async with asyncio.timeout(EVENT_TIMEOUT_S):
            while wanted not in (await self.next()).splitlines():
                pass

    def drain(self) -> list[str]:
        got = []
        while True:
            try:
                got.append(self.sock.recv(4096).decode())
            except BlockingIOError:
                return got

    def close(self) -> None:
        self.sock.close()


class DaemonProcess:
    def __init__(self, proc: asyncio.subprocess.Process, etc: Path, robot: str) -> None:
        self.proc = proc
        self.etc = etc
        self.robot = robot

    async def status(self) -> dict[str, object]:
        run_dir = self.etc.parent / "run"
        return await request_status(socket_path(str(run_dir), self.robot), EVENT_TIMEOUT_S)

    async def stop(self) -> int:
        if self.proc.returncode is None:
            self.proc.send_signal(signal.SIGTERM)
        async with asyncio.timeout(EVENT_TIMEOUT_S):
            return await self.proc.wait()


@pytest.fixture
async def notify(tmp_path: Path) -> AsyncIterator[NotifyListener]:
    listener = NotifyListener(tmp_path / "notify.sock")
    yield listener
    listener.close()


async def start_daemon(
    tmp_path: Path, notify: NotifyListener, *extra: str, robot: str = "alpha", sim: bool = True
) -> DaemonProcess:
    etc = copy_etc(tmp_path)
    env = dict(os.environ, NOTIFY_SOCKET=str(notify.path), WATCHDOG_USEC="2000000")
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "csfd", "run", *(["--sim"] if sim else []), "--robot", robot,
        "--config-dir", str(etc), "--log-format", "json", *extra,
        env=env, stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE,
    )  # fmt: skip
    return DaemonProcess(proc, etc, robot)


@pytest.fixture
async def daemon(tmp_path: Path, notify: NotifyListener) -> AsyncIterator[DaemonProcess]:
    d = await start_daemon(tmp_path, notify)
    async with asyncio.timeout(START_TIMEOUT_S):
        await notify.wait_for("READY=1")
    yield d
    if d.proc.returncode is None:
        d.proc.kill()
        await d.proc.wait()


async def test_ready_then_regular_watchdog_pings_then_clean_stop(
    daemon: DaemonProcess, notify: NotifyListener
) -> None:
    for _ in range(5):
        await notify.wait_for("WATCHDOG=1")
    status = await daemon.status()
    assert status["state"] == "running"
    assert daemon.proc.returncode is None
    assert await daemon.stop() == 0
    remaining = notify.drain()
    assert any("STOPPING=1" in m.splitlines() for m in remaining)
    assert daemon.proc.stderr is not None
    log = (await daemon.proc.stderr.read()).decode().splitlines()
    events = [json.loads(line) for line in log]  # one JSON event per line
    assert {"ts", "level", "logger", "msg"} <= set(events[0])
    assert any(e["msg"] == "stopping" for e in events)


async def test_a_stalled_loop_stops_the_watchdog_pings(
    daemon: DaemonProcess, notify: NotifyListener
) -> None:
    await notify.wait_for("WATCHDOG=1")
    daemon.proc.send_signal(signal.SIGUSR2)
    async with asyncio.timeout(EVENT_TIMEOUT_S):
        while not (await daemon.status())["faults"].get("stalling"):  # noqa: ASYNC110
            await asyncio.sleep(0.05)
    # The event loop still serves status, but the control loop completes no cycle...
    before = await daemon.status()
    notify.drain()
    await asyncio.sleep(1.0)
    during = await daemon.status()
    assert during["faults"]["stalling"] is True
    assert during["loop"]["cycles"] == before["loop"]["cycles"]  # type: ignore[index]
    # ...so no watchdog ping went out meanwhile.
    assert not any("WATCHDOG=1" in m.splitlines() for m in notify.drain())
    # After the stall the loop resumes and pings again.
    await notify.wait_for("WATCHDOG=1")
    assert (await daemon.status())["faults"]["stalling"] is False
    assert await daemon.stop() == 0


async def test_status_reports_loop_figures_and_tasks(daemon: DaemonProcess) -> None:
    async with asyncio.timeout(EVENT_TIMEOUT_S):
        while (status := await daemon.status())["loop"]["cycles"] < 5:  # type: ignore[index]  # noqa: ASYNC110
            await asyncio.sleep(0.1)
    loop = status["loop"]
    assert isinstance(loop, dict)
    assert loop["lateness_p99_s"] is not None
    assert loop["lateness_max_s"] >= loop["lateness_p50_s"] >= -1e-3
    assert loop["compute_p50_s"] >= 0
    tasks = ("status-server", "control-loop", "sim-pioneer", "sim-lms200", "pioneer", "lms200",
             "camera-front", "teamnet")  # fmt: skip
    assert status["tasks"] == dict.fromkeys(tasks, "running")
    # The CLI prints the same snapshot.
    cli = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "csfd", "status", "--robot", "alpha",
        "--config-dir", str(daemon.etc), "--json", stdout=asyncio.subprocess.PIPE,
    )  # fmt: skip
    async with asyncio.timeout(EVENT_TIMEOUT_S):
        out, _ = await cli.communicate()
    assert cli.returncode == 0
    assert json.loads(out)["robot"] == "alpha"
    assert await daemon.stop() == 0


async def test_the_simulated_robot_drives_to_its_role_position(daemon: DaemonProcess) -> None:
    # The whole chain: sim devices on ptys -> drivers -> pose, obstacles -> coordination ->
    # planner -> follower -> P2OS commands -> the simulated base moves in the world.
    previous_pose = None
    async with asyncio.timeout(START_TIMEOUT_S):
        while True:  # until it rests at its target (the same pose twice in a row)
            status = await daemon.status()
            devices = status["devices"]
            robot = status["control"]
            assert isinstance(devices, dict)
            assert isinstance(robot, dict)
            if robot["note"] == "at target" and robot["pose"] == previous_pose:
                break
            previous_pose = robot["pose"]
            await asyncio.sleep(0.3)
    assert devices["pioneer"]["state"] == "connected"
    assert devices["lms200"]["state"] == "streaming"
    assert devices["lms200"]["baud"] == 500000
    assert robot["role"] == "active"  # alone, a field player takes the most useful role
    truth = devices["sim-pioneer"]["pose"]
    start_x_m = -0.8  # etc/robots/alpha.toml
    assert truth["x_m"] != pytest.approx(start_x_m, abs=0.05)  # it moved ...
    # ... and the dead-reckoned pose matches the ground truth.
    assert robot["pose"]["x_m"] == pytest.approx(truth["x_m"], abs=0.05)
    assert robot["pose"]["y_m"] == pytest.approx(truth["y_m"], abs=0.05)
    assert await daemon.stop() == 0
    assert daemon.proc.stderr is not None
    log = [json.loads(line) for line in (await daemon.proc.stderr.read()).decode().splitlines()]
    goodbyes = [e["msg"] for e in log if e["logger"].startswith("drivers.")]
    # Shutdown order: the drivers leave their devices clean before the simulators go away.
    assert any("back at 9600 baud" in m for m in goodbyes)
    assert any("stopped, motors off, closed" in m for m in goodbyes)


async def test_goto_drives_around_simulated_obstacles(
    tmp_path: Path, notify: NotifyListener
) -> None:
    obstacles = [(0.6, 0.0), (1.4, 0.5)]
    args = [arg for x, y in obstacles for arg in ("--sim-obstacle", f"{x},{y}")]
    d = await start_daemon(tmp_path, notify, "--goto", "2.5,0.0", *args)
    try:
        async with asyncio.timeout(START_TIMEOUT_S):
            await notify.wait_for("READY=1")
        closest_m = math.inf
        async with asyncio.timeout(START_TIMEOUT_S * 2):
            while True:
                status = await d.status()
                devices, control = status["devices"], status["control"]
                assert isinstance(devices, dict)
                assert isinstance(control, dict)
                truth = devices["sim-pioneer"]["pose"]
                for x, y in obstacles:
                    closest_m = min(closest_m, math.hypot(truth["x_m"] - x, truth["y_m"] - y))
                if control["note"] == "at target":
                    break
                await asyncio.sleep(0.1)
        assert math.hypot(truth["x_m"] - 2.5, truth["y_m"]) < 0.3
        # It went around, not into them: never stalled against a disc, always clear of them
        # (0.5 m is contact between two 0.25 m robots).
        assert devices["sim-pioneer"]["stalls"] == 0
        assert closest_m > 0.5
        assert await d.stop() == 0
    finally:
        if d.proc.returncode is None:
            d.proc.kill()
            await d.proc.wait()


async def test_without_its_devices_the_daemon_runs_on_and_says_so(
    tmp_path: Path, notify: NotifyListener
) -> None:
    # Hardware mode on a machine with no robot: /dev/csf-pioneer, /dev/csf-lms200 and
    # /dev/video0 are absent. The daemon keeps its loop, pings systemd and reports.
    d = await start_daemon(tmp_path, notify, sim=False)
    try:
        async with asyncio.timeout(START_TIMEOUT_S):
            await notify.wait_for("READY=1")
        for _ in range(3):
            await notify.wait_for("WATCHDOG=1")
        async with asyncio.timeout(START_TIMEOUT_S):
            while True:
                status = await d.status()
                devices = status["devices"]
                assert isinstance(devices, dict)
                if devices["camera-front"]["errors"] >= 1:
                    break
                await asyncio.sleep(0.2)
        assert devices["pioneer"]["state"] == "disconnected"
        assert devices["lms200"]["state"] in ("backoff", "disconnected", "connecting")
        assert devices["camera-front"]["state"] == "error"
        control = status["control"]
        assert isinstance(control, dict)
        assert control["note"] == "waiting for odometry"
        assert status["state"] == "running"
        assert await d.stop() == 0
    finally:
        if d.proc.returncode is None:
            d.proc.kill()
            await d.proc.wait()


async def test_second_daemon_for_the_same_robot_refuses(
    daemon: DaemonProcess, tmp_path: Path
) -> None:
    env = dict(os.environ)
    env.pop("NOTIFY_SOCKET", None)
    second = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "csfd", "run", "--sim", "--robot", "alpha",
        "--config-dir", str(daemon.etc), env=env, stderr=asyncio.subprocess.PIPE,
    )  # fmt: skip
    async with asyncio.timeout(START_TIMEOUT_S):
        _, err = await second.communicate()
    assert second.returncode == 1
    assert b"already runs" in err
    assert (await daemon.status())["state"] == "running"
    assert await daemon.stop() == 0


async def test_sigint_also_stops_cleanly(daemon: DaemonProcess) -> None:
    daemon.proc.send_signal(signal.SIGINT)
    async with asyncio.timeout(EVENT_TIMEOUT_S):
        assert await daemon.proc.wait() == 0


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "csfd", *args],
        capture_output=True, text=True, timeout=START_TIMEOUT_S, check=False,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--robot", "zeta"], "there is no robot 'zeta'"),
        (["run", "--robot", "alpha", "--config-dir", "/nonexistent"], "no such"),
        (["run", "--robot", "alpha", "--log-file", "/proc/none/x.log"], "cannot write the log"),
        (["run", "--robot", "alpha", "--frobnicate"], "unrecognized arguments"),
        (["run", "--robot", "alpha", "--clock", "virtual"], "needs --sim"),
        (["run", "--robot", "alpha", "--sim", "--goto", "9,0"], "outside the 9.0 x 5.0 m field"),
        (["run", "--robot", "alpha", "--sim", "--goto", "north"], "expected X,Y"),
        (["status", "--robot", "alpha", "--config-dir", "/nonexistent"], "no such"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(args: list[str], message: str) -> None:
    result = run_cli(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert message in lines[0]
    assert "Traceback" not in result.stderr


def test_broken_config_file_is_named(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    (etc / "robots" / "alpha.toml").write_text("[robot]\nname = 'alpha'\nnumber = 'two'\n")
    result = run_cli("run", "--robot", "alpha", "--config-dir", str(etc), "--sim")
    assert result.returncode == 2
    assert f"{etc}/robots/alpha.toml: robot.number: an integer" in result.stderr


def test_status_without_a_daemon_says_so(etc_copy: Path) -> None:
    result = run_cli("status", "--robot", "alpha", "--config-dir", str(etc_copy))
    assert result.returncode == 2
    assert "no daemon is listening" in result.stderr


def test_virtual_clock_runs_simulated_time_fast(etc_copy: Path) -> None:
    # 30 simulated seconds = 300 cycles; exits by itself with status 0.
    result = run_cli(
        "run", "--sim", "--robot", "alpha", "--config-dir", str(etc_copy),
        "--clock", "virtual", "--duration", "30", "--log-format", "json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert '"msg":"stopping"' in result.stderr
