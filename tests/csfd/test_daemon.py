"""The daemon as a process: systemd notify protocol, watchdog, status, signals, bad input."""

from __future__ import annotations

import asyncio
import json
import math
import os
import re
import signal
import socket
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import pytest

from csfd.config import load_config
from csfd.status import request_status, socket_path
from csfd.warmup import WARM_UP_START_BUDGET_S
from tests import processes
from tests.conftest import REPO, copy_etc, csfd_process, run_csfd

# Generous bounds against hangs on a loaded machine; they are not performance limits.
START_TIMEOUT_S = 60.0  # from the start of the process to READY=1 (imports, first cycle)
EVENT_TIMEOUT_S = 30.0  # for one awaited event of a running daemon (a ping, a status, a stop)
DRIVE_TIMEOUT_S = 120.0  # for a simulated drive across the field
# What the test's fake systemd tells the daemon: WatchdogSec=2.
WATCHDOG_USEC = 2_000_000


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

    async def wait_for(self, wanted: str, timeout_s: float = EVENT_TIMEOUT_S) -> None:
        async with asyncio.timeout(timeout_s):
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

    async def status(self) -> dict[str, Any]:
        run_dir = self.etc.parent / "run"
        return await request_status(socket_path(str(run_dir), self.robot), EVENT_TIMEOUT_S)

    async def stop(self) -> int:
        if self.proc.returncode is None:
            self.proc.send_signal(signal.SIGTERM)
        async with asyncio.timeout(EVENT_TIMEOUT_S):
            return await self.proc.wait()

    async def log(self) -> list[dict[str, Any]]:
        """Every JSON event the daemon logged (read to the end: once it has stopped)."""
        assert self.proc.stderr is not None
        async with asyncio.timeout(EVENT_TIMEOUT_S):
            raw = await self.proc.stderr.read()
        return [json.loads(line) for line in raw.decode().splitlines()]


@pytest.fixture
async def notify(tmp_path: Path) -> AsyncIterator[NotifyListener]:
    listener = NotifyListener(tmp_path / "notify.sock")
    yield listener
    listener.close()


@asynccontextmanager
async def running_daemon(
    etc: Path, notify: NotifyListener, *args: str, robot: str = "alpha", ready: bool = True
) -> AsyncIterator[DaemonProcess]:
    """A daemon process (`args` after `python`, e.g. "-m", "csfd", "run", "--sim") under the
    test's fake systemd; READY=1 awaited if `ready`. Stopped and reaped however the body
    (or the readiness wait) ends."""
    env = dict(os.environ, NOTIFY_SOCKET=str(notify.path), WATCHDOG_USEC=str(WATCHDOG_USEC))
    async with processes.spawned(
        sys.executable, *args, "--robot", robot, "--config-dir", str(etc),
        env=env, cwd=REPO, stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE,
    ) as proc:  # fmt: skip
        if ready:
            await notify.wait_for("READY=1", START_TIMEOUT_S)
        yield DaemonProcess(proc, etc, robot)


def csfd_run(*extra: str, sim: bool = True) -> tuple[str, ...]:
    """The arguments of `python -m csfd run` with JSON logs."""
    return ("-m", "csfd", "run", *(["--sim"] if sim else []), "--log-format", "json", *extra)


@pytest.fixture
async def daemon(tmp_path: Path, notify: NotifyListener) -> AsyncIterator[DaemonProcess]:
    async with running_daemon(copy_etc(tmp_path), notify, *csfd_run()) as d:
        yield d


@pytest.fixture
async def positioning_daemon(
    tmp_path: Path, notify: NotifyListener
) -> AsyncIterator[DaemonProcess]:
    """A daemon in the positioning mode (to its role's target; the skills chase the ball)."""
    etc = copy_etc(tmp_path)
    behaviour = etc / "behaviour.toml"
    behaviour.write_text(behaviour.read_text().replace('mode = "skills"', 'mode = "positioning"'))
    async with running_daemon(etc, notify, *csfd_run()) as d:
        yield d


async def test_ready_then_regular_watchdog_pings_then_clean_stop(
    daemon: DaemonProcess, notify: NotifyListener
) -> None:
    for _ in range(5):
        await notify.wait_for("WATCHDOG=1")
    # Before READY, systemd's start timeout was extended for the kernels' warm-up.
    extend = f"EXTEND_TIMEOUT_USEC={round(WARM_UP_START_BUDGET_S * 1e6)}"
    assert notify.messages[0].splitlines()[0] == extend, notify.messages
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
    # The event loop still serves status, but the control loop completes no cycle, so no
    # watchdog ping goes out, for as long as the stall lasts.
    stalled_at = (await daemon.status())["loop"]["cycles"]
    pings_while_stalled, looks = await pings_while(daemon, notify, stalled)
    assert pings_while_stalled == 0
    assert looks >= 2  # the stall was seen more than once
    # After the stall the loop resumes and pings again.
    await notify.wait_for("WATCHDOG=1")
    status = await daemon.status()
    assert status["faults"]["stalling"] is False
    assert status["loop"]["cycles"] > stalled_at
    assert await daemon.stop() == 0


def stalled(status: dict[str, Any]) -> bool:
    return bool(status["faults"]["stalling"])


def watchdog_pings(messages: list[str]) -> int:
    return sum("WATCHDOG=1" in m.splitlines() for m in messages)


async def pings_while(
    daemon: DaemonProcess, notify: NotifyListener, condition: Any
) -> tuple[int, int]:
    """Watchdog pings received while `condition(status)` held, and how many statuses showed
    it. Pings are drained before each status is asked for, so every
    ping counted was sent before a status that still showed the condition: none is from
    after it ended. The pings queued before the first look are discarded."""
    notify.drain()
    pings = looks = 0
    async with asyncio.timeout(EVENT_TIMEOUT_S):
        while True:
            sent_before = watchdog_pings(notify.drain())
            if not condition(await daemon.status()):
                break
            pings += sent_before if looks else 0
            looks += 1
            await asyncio.sleep(0.05)
    return pings, looks


async def test_status_reports_loop_figures_and_tasks(daemon: DaemonProcess) -> None:
    async with asyncio.timeout(EVENT_TIMEOUT_S):
        while (status := await daemon.status())["loop"]["cycles"] < 5:  # noqa: ASYNC110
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
    cli = await csfd_process("status", "--robot", "alpha", "--config-dir", str(daemon.etc),
                             "--json")  # fmt: skip
    async with asyncio.timeout(START_TIMEOUT_S):
        out, err = await cli.communicate()
    assert cli.returncode == 0, err.decode()
    printed = json.loads(out)
    assert printed["robot"] == "alpha"
    assert printed["run"]["seed"] is None  # and the run metadata (docs/cli.md)
    assert await daemon.stop() == 0


async def test_the_simulated_robot_drives_to_its_role_position(
    positioning_daemon: DaemonProcess,
) -> None:
    daemon = positioning_daemon
    # The whole chain: sim devices on ptys -> drivers -> pose, obstacles -> coordination ->
    # planner -> follower -> P2OS commands -> the simulated base moves in the world.
    previous_pose = None
    async with asyncio.timeout(DRIVE_TIMEOUT_S):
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
    log = await daemon.log()
    # The shutdown order, as the log shows it: motion stopped first, then the components in
    # the reverse order of their start (teamnet, camera, laser, base, simulators), so the
    # drivers leave their devices clean (laser back at 9600 baud, base CLOSEd) before the
    # simulators that serve those devices go away.
    base_pty = next(
        e["msg"].split()[1].rstrip(":") for e in log if "stopped, motors off, closed" in e["msg"]
    )
    (laser_pty,) = {e["msg"].split()[3] for e in log if e["msg"].startswith("pty device at ")} - {
        base_pty
    }
    chain = [
        ("csfd.app", "stopping"),
        ("csfd.app", "motion stopped"),
        ("teamnet.", " closed"),
        ("drivers.lms200.", "back at 9600 baud"),
        ("drivers.p2os.client", "stopped, motors off, closed"),
        ("csfd.sim.device_hosts.", f"{laser_pty} unplugged"),
        ("csfd.sim.device_hosts.", f"{base_pty} unplugged"),
    ]
    assert shutdown_order(log, chain) == sorted(shutdown_order(log, chain))
    # The simulated base got the CLOSE before its pty went away.
    close_seen = [
        ("drivers.p2os.sim", "closed"),
        ("csfd.sim.device_hosts.", f"{base_pty} unplugged"),
    ]
    assert shutdown_order(log, close_seen) == sorted(shutdown_order(log, close_seen))


def shutdown_order(log: list[dict[str, Any]], steps: list[tuple[str, str]]) -> list[int]:
    """For each (logger prefix, message part), the index of its first event after "stopping"
    in `log`; a step missing from the log fails the test."""
    start = next(i for i, e in enumerate(log) if e["msg"] == "stopping")
    found = []
    for logger, part in steps:
        at = [i for i, e in enumerate(log[start:], start)
              if e["logger"].startswith(logger) and part in e["msg"]]  # fmt: skip
        assert at, f"no {logger}* event with {part!r} after 'stopping'"
        found.append(at[0])
    return found


async def test_goto_drives_around_simulated_obstacles(
    tmp_path: Path, notify: NotifyListener
) -> None:
    obstacles = [(0.6, 0.0), (1.4, 0.5)]
    args = [arg for x, y in obstacles for arg in ("--sim-obstacle", f"{x},{y}")]
    etc = copy_etc(tmp_path)
    async with running_daemon(etc, notify, *csfd_run("--goto", "2.5,0.0", *args)) as d:
        closest_m = math.inf
        async with asyncio.timeout(DRIVE_TIMEOUT_S):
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


async def test_without_its_devices_the_daemon_runs_on_and_says_so(
    tmp_path: Path, notify: NotifyListener
) -> None:
    # Hardware mode on a machine with no robot: /dev/csf-pioneer, /dev/csf-lms200 and
    # /dev/video0 are absent. The daemon keeps its loop, pings systemd and reports.
    async with running_daemon(copy_etc(tmp_path), notify, *csfd_run(sim=False)) as d:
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


async def test_second_daemon_for_the_same_robot_refuses(
    daemon: DaemonProcess, tmp_path: Path
) -> None:
    env = dict(os.environ)
    env.pop("NOTIFY_SOCKET", None)
    second = await csfd_process(
        "run", "--sim", "--robot", "alpha", "--config-dir", str(daemon.etc), env=env
    )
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


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--robot", "zeta"], "there is no robot 'zeta'"),
        (
            ["run", "--robot", "alpha", "--config-dir", "/nonexistent"],
            "no such",
        ),
        (["run", "--robot", "alpha", "--log-file", "/proc/none/x.log"], "cannot write the log"),
        (["run", "--robot", "alpha", "--frobnicate"], "unrecognized arguments"),
        (["run", "--robot", "alpha", "--clock", "virtual"], "needs --sim"),
        (["run", "--robot", "alpha", "--sim", "--goto", "9,0"], "outside the 9.0 x 5.0 m field"),
        (["run", "--robot", "alpha", "--sim", "--goto", "north"], "expected X,Y"),
        (
            ["status", "--robot", "alpha", "--config-dir", "/nonexistent"],
            "no such",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(
    args: list[str], message: str, etc_copy: Path
) -> None:
    # On a copy of etc/ (with the team certificates), unless the case names its own.
    config = [] if "--config-dir" in args or args[0] != "run" else ["--config-dir", str(etc_copy)]
    result = run_csfd(*args, *config)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert message in lines[0]
    assert "Traceback" not in result.stderr


def test_broken_config_file_is_named(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    (etc / "robots" / "alpha.toml").write_text("[robot]\nname = 'alpha'\nnumber = 'two'\n")
    result = run_csfd("run", "--robot", "alpha", "--config-dir", str(etc), "--sim")
    assert result.returncode == 2
    assert f"{etc}/robots/alpha.toml: robot.number: an integer" in result.stderr


def test_status_without_a_daemon_says_so(etc_copy: Path) -> None:
    result = run_csfd("status", "--robot", "alpha", "--config-dir", str(etc_copy))
    assert result.returncode == 2
    assert "no daemon is listening" in result.stderr


def test_virtual_clock_runs_simulated_time_fast(etc_copy: Path) -> None:
    # 30 simulated seconds = 300 cycles; exits by itself with status 0.
    result = run_csfd(
        "run", "--sim", "--robot", "alpha", "--config-dir", str(etc_copy),
        "--clock", "virtual", "--duration", "30", "--log-format", "json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert '"msg":"stopping"' in result.stderr


async def test_a_failing_task_takes_the_daemon_down_with_exit_1(
    tmp_path: Path, notify: NotifyListener
) -> None:
    # A fault no configuration check can see: the port that teamnet must listen on is taken
    # by another program. zenoh refuses to open in the teamnet task, after start-up; the
    # TaskGroup then cancels every other task and the process ends by itself with exit 1.
    etc = copy_etc(tmp_path)
    robot_file = etc / "robots" / "alpha.toml"
    listen = re.search(r'^listen = \["t[cl][ps]/127.0.0.1:(\d+)"\]', robot_file.read_text(), re.M)
    assert listen is not None
    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", int(listen.group(1))))
        squatter.listen()
        async with running_daemon(etc, notify, *csfd_run(), ready=False) as d:
            async with asyncio.timeout(START_TIMEOUT_S):
                code = await d.proc.wait()
            log = await d.log()
    assert code == 1
    failed = [e for e in log if e["msg"] == "task teamnet failed"]
    assert len(failed) == 1
    assert "Address already in use" in failed[0]["exc"]
    # The failure stops the daemon in its order, as a SIGTERM would: motion first.
    messages = [e["msg"] for e in log]
    after = messages[messages.index("task teamnet failed") :]
    assert after.index("stopping") < after.index("motion stopped")
    last = log[-1]
    assert last["level"] == "error"
    assert last["msg"].startswith("daemon failed: TeamnetError: cannot open the zenoh session")


async def test_a_dead_critical_driver_stops_the_watchdog_pings(
    tmp_path: Path, notify: NotifyListener
) -> None:
    # The real daemon through tests/csfd/fault_daemon.py, which ends the pioneer driver's
    # task on SIGUSR1 while everything else runs on.
    etc = copy_etc(tmp_path)
    every = load_config(etc, "alpha").loop.watchdog_every_cycles
    script = ("-m", "tests.csfd.fault_daemon", "--end-on-sigusr1", "pioneer")
    async with running_daemon(etc, notify, *script) as d:
        for _ in range(2):
            await notify.wait_for("WATCHDOG=1")
        d.proc.send_signal(signal.SIGUSR1)
        async with asyncio.timeout(EVENT_TIMEOUT_S):
            while (status := await d.status())["tasks"]["pioneer"] != "stopped":  # noqa: ASYNC110
                await asyncio.sleep(0.05)
        # The loop cycles on (a watchdog ping would be due every few cycles), but no ping
        # goes out while the base's driver is gone.
        until = status["loop"]["cycles"] + 4 * every
        pings, looks = await pings_while(d, notify, lambda st: st["loop"]["cycles"] < until)
        assert looks >= 2
        assert pings == 0
        final = await d.status()
        assert final["loop"]["cycles"] >= until
        assert final["state"] == "running"
        assert final["tasks"]["lms200"] == "running"
        assert await d.stop() == 0
