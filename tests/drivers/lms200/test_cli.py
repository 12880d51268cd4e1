"""`csfd sim-device lms200` and `csfd device lms200` as real processes over a real pty."""

from __future__ import annotations

import asyncio
import json
import signal
from pathlib import Path

from tests.conftest import CLI_STEP_S, csfd_process, json_line


async def stop(proc: asyncio.subprocess.Process) -> None:
    if proc.returncode is None:
        proc.send_signal(signal.SIGTERM)
    async with asyncio.timeout(CLI_STEP_S):
        await proc.communicate()


async def test_device_prints_type_status_and_scans_then_leaves_9600(tmp_path: Path) -> None:
    sim = await csfd_process(
        "sim-device", "lms200", "--pty", "--json", "--status-every", "0.2", "--start-baud", "19200"
    )  # fmt: skip
    try:
        port = (await json_line(sim))["port"]
        plot = tmp_path / "scan.png"
        dev = await csfd_process("device", "lms200", "--port", port, "--scans", "5", "--json",
                         "--plot", str(plot))  # fmt: skip
        async with asyncio.timeout(CLI_STEP_S):
            out, err = await dev.communicate()
        assert dev.returncode == 0, err.decode()
        records = [json.loads(x) for x in out.decode().splitlines()]
        device = records[0]["device"]
        assert device["type"] == "LMS200;30106"
        assert device["found_baud"] == 19200
        assert device["baud"] == 500000
        scans = [r["scan"] for r in records if "scan" in r]
        assert [s["scan_counter"] for s in scans] == [1, 2, 3, 4, 5]
        for s in scans:
            assert len(s["range_m"]) == 361
            assert s["units"] == "mm"
            # Robot alpha at (-0.8, 0) facing +x: the side walls 2.5 m left and right.
            assert abs(s["range_m"][0] - 2.5) < 0.05
            assert abs(s["range_m"][-1] - 2.5) < 0.05
        assert records[-1]["status"]["scans"] >= 5
        assert plot.stat().st_size > 1000
        # The simulator: output stopped and back at 9600 baud.
        async with asyncio.timeout(CLI_STEP_S):
            while True:
                st = (await json_line(sim))["status"]
                if st["scans_sent"] >= 5 and st["baud"] == 9600:
                    break
        assert st["mode"] == "25h"
    finally:
        await stop(sim)


async def test_device_reports_a_missing_laser_and_fails(tmp_path: Path) -> None:
    dev = await csfd_process(
        "device", "lms200", "--port", str(tmp_path / "nothing"), "--connect-timeout", "0.5"
    )
    async with asyncio.timeout(CLI_STEP_S):
        _, err = await dev.communicate()
    assert dev.returncode == 1
    assert "no LMS200 streaming" in err.decode()


async def test_bad_options_are_usage_errors() -> None:
    for args in (
        ("device", "lms200", "--port", "tcp:nowhere"),
        ("device", "lms200", "--port", "/dev/null", "--scans", "0"),
        ("device", "lms200", "--variant", "180/0.25"),
        ("sim-device", "lms200", "--power-on-delay", "99"),
    ):
        proc = await csfd_process(*args)
        async with asyncio.timeout(CLI_STEP_S):
            _, err = await proc.communicate()
        assert proc.returncode == 2, args
        assert err.decode().count("\n") == 1, err.decode()
