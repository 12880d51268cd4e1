"""`csfd sim-device pioneer` and `csfd device pioneer` as real processes over a real pty."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from tests.conftest import CLI_STEP_S, csfd_process, csfd_spawned, json_line


async def test_device_drives_the_simulator_and_leaves_it_closed(tmp_path: Path) -> None:
    sim_args = ("sim-device", "pioneer", "--pty", "--json", "--status-every", "0.2")
    async with csfd_spawned(*sim_args) as sim:
        port = (await json_line(sim))["port"]
        plot = tmp_path / "path.png"
        async with csfd_spawned(
            "device", "pioneer", "--port", port, "--drive", "0.4,0.0", "--for", "1.5", "--json",
            "--plot", str(plot),
        ) as dev:  # fmt: skip
            async with asyncio.timeout(CLI_STEP_S):
                out, err = await dev.communicate()
        assert dev.returncode == 0, err.decode()
        first, *records = [json.loads(x) for x in out.decode().splitlines()]
        assert set(first) == {"run"}  # the JSON-lines stream starts with the run metadata
        assert records[0]["identity"] == {"name": "alpha", "class": "Pioneer", "subclass": "p2dx"}
        odos = [r for r in records if "seq" in r]
        assert len(odos) >= 10
        assert odos[-1]["x_m"] > 0.2  # 0.4 m/s for 1.5 s, after accelerating at 1 m/s^2
        assert odos[-1]["y_m"] == pytest.approx(0.0, abs=1e-3)
        assert records[-1]["status"]["state"] == "connected"
        assert plot.stat().st_size > 1000
        # The simulator reports the robot closed, its motors off, where the odometry said.
        # (Status lines from before the client connected say "wait" too: skip to the last.)
        async with asyncio.timeout(CLI_STEP_S):
            while True:
                st = (await json_line(sim))["status"]
                if st["state"] == "wait" and st["packets"] > 0:
                    break
        assert not st["motors_enabled"]
        assert st["pose"]["x_m"] - (-0.8) == pytest.approx(odos[-1]["x_m"], abs=0.1)
    # A clean stop on SIGTERM (sent by csfd_spawned), not the SIGKILL after the grace time.
    assert sim.returncode == 0


async def test_device_errors_are_one_line() -> None:
    bad = await csfd_process("device", "pioneer", "--port", "ttyUSB0")
    async with asyncio.timeout(CLI_STEP_S):
        _, err = await bad.communicate()
    assert bad.returncode == 2
    assert err.decode().count("\n") == 1
    assert "device path" in err.decode()
    absent = await csfd_process(
        "device", "pioneer", "--port", "/nonexistent/tty", "--connect-timeout", "0.5"
    )
    async with asyncio.timeout(CLI_STEP_S):
        _, err = await absent.communicate()
    assert absent.returncode == 1
    assert "not connected" in err.decode()
    assert "cannot open" in err.decode()
