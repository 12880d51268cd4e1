"""`csfd sim-device lms200` and `csfd device lms200` as real processes over a real pty."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from tests.conftest import CLI_STEP_S, csfd_spawned, json_line


async def test_device_prints_type_status_and_scans_then_leaves_9600(tmp_path: Path) -> None:
    # Both processes in their own process group, stopped however the test ends (csfd_spawned).
    sim_args = ("--pty", "--json", "--status-every", "0.2", "--start-baud", "19200")
    async with csfd_spawned("sim-device", "lms200", *sim_args) as sim:
        port = (await json_line(sim))["port"]
        plot = tmp_path / "scan.png"
        async with csfd_spawned(
            "device", "lms200", "--port", port, "--scans", "5", "--json", "--plot", str(plot)
        ) as dev:
            async with asyncio.timeout(CLI_STEP_S):
                out, err = await dev.communicate()
        assert dev.returncode == 0, err.decode()
        first, *records = [json.loads(x) for x in out.decode().splitlines()]
        assert set(first) == {"run"}  # the JSON-lines stream starts with the run metadata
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


async def test_the_readme_fault_example_yields_scans() -> None:
    # Issue 18.8: the README's `sim-device lms200 --pty --bit-flip-prob 1e-4 --garbage-prob 0.2
    # --byte-at-a-time` never gave `device lms200` a scan ("no LMS200 answer at ... baud").
    faults = ("--bit-flip-prob", "1e-4", "--garbage-prob", "0.2", "--byte-at-a-time")
    async with csfd_spawned("sim-device", "lms200", "--pty", "--json", *faults) as sim:
        port = (await json_line(sim))["port"]
        async with csfd_spawned(
            "device", "lms200", "--port", port, "--scans", "5", "--json"
        ) as dev:
            async with asyncio.timeout(CLI_STEP_S):
                out, err = await dev.communicate()
        assert dev.returncode == 0, err.decode()
        scans = [json.loads(x)["scan"] for x in out.decode().splitlines() if '"scan"' in x]
        assert len(scans) == 5
        assert all(len(s["range_m"]) == 361 for s in scans)


async def test_device_reports_a_missing_laser_and_fails(tmp_path: Path) -> None:
    missing = str(tmp_path / "nothing")
    async with csfd_spawned(
        "device", "lms200", "--port", missing, "--connect-timeout", "0.5"
    ) as dev:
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
        async with csfd_spawned(*args) as proc:
            async with asyncio.timeout(CLI_STEP_S):
                _, err = await proc.communicate()
        assert proc.returncode == 2, args
        assert err.decode().count("\n") == 1, err.decode()
