"""A daemon (`csfd run --sim` as a process) acts on the referee it hears over teamnet: it
drives to its kick-off pose and waits there, halts at STOPPED, and halts when the referee
falls silent. The referee is a zenoh session with the referee's credential (the shipped
mtls + acl), as the world host's."""

from __future__ import annotations

import asyncio
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from csfd.clock import MonotonicClock
from csfd.config import load_config
from csfd.model.geometry import Pose2D
from csfd.model.referee import GamePhase, RefereeDecision, Side
from csfd.sim.referee_link import referee_bus
from csfd.status import request_status, socket_path
from teamnet.referee import RefereeSender
from tests import processes
from tests.conftest import REPO, copy_etc

# Bounds against hangs on a loaded machine, not performance limits.
STATUS_TIMEOUT_S = 30.0
DRIVE_TIMEOUT_S = 180.0
PUBLISH_PERIOD_S = 0.1  # the referee offers its decision this often (a changed one goes out)
POLL_S = 0.2

ROBOT = "alpha"  # the roster's second: with no teammate heard, kick-off pose 1 is its


def decision(phase: GamePhase, poses: tuple[Pose2D, ...] = ()) -> RefereeDecision:
    return RefereeDecision(phase, Side.US, 0, 0, 1, 0.0, 0.0, poses)


async def test_the_daemon_places_itself_waits_and_halts_on_the_referees_word(
    tmp_path: Path,
) -> None:
    etc = copy_etc(tmp_path)
    config = load_config(etc, ROBOT)
    start = config.robot.sim_start
    target = Pose2D(start.x_m - 0.8, start.y_m + 0.6, math.pi / 2)
    poses = (Pose2D(-4.0, 0.0, 0.0), target)
    clock = MonotonicClock()
    bus = referee_bus({ROBOT: config}, etc, clock)
    sender = RefereeSender(bus, config.team.name)
    path = socket_path(str(tmp_path / "run"), ROBOT)
    current = decision(GamePhase.KICKOFF_PREPARE, poses)
    speaking = True

    async def referee() -> None:
        while True:
            if speaking:
                sender.offer(current, clock.now_s())
            await asyncio.sleep(PUBLISH_PERIOD_S)

    async def until(pred: Callable[[dict[str, Any]], bool], bound_s: float) -> dict[str, Any]:
        async with asyncio.timeout(bound_s):
            while True:
                await asyncio.sleep(POLL_S)  # polling interval, bounded above
                try:
                    control = (await request_status(path, STATUS_TIMEOUT_S)).get("control")
                except Exception:  # noqa: BLE001 - not answering yet: starting
                    continue
                if control and pred(control):
                    return dict(control)

    await bus.open()
    talk = asyncio.ensure_future(referee())
    try:
        async with processes.spawned(
            sys.executable, "-m", "csfd", "run", "--sim", "--robot", ROBOT,
            "--config-dir", str(etc), cwd=REPO, stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.DEVNULL,
        ):  # fmt: skip

            def placed(c: dict[str, Any]) -> bool:
                p = c.get("pose")
                if c["referee"]["order"] != "place" or p is None:
                    return False
                return math.hypot(p["x_m"] - target.x_m, p["y_m"] - target.y_m) < 0.15

            at = await until(placed, DRIVE_TIMEOUT_S)
            assert at["referee"] == {"phase": "kickoff_prepare", "order": "place",
                                     "note": "referee: kick-off pose 1"}  # fmt: skip
            assert at["target"]["x_m"] == round(target.x_m, 3)

            # It waits there, facing the pose's heading. On a loaded machine late cycles can
            # carry it past the pose while it arrives; it must come back and settle there.
            def waiting(c: dict[str, Any]) -> bool:
                p = c["pose"]
                facing = abs(math.remainder(p["theta_rad"] - target.theta_rad, math.tau)) < 0.3
                return facing and math.hypot(p["x_m"] - target.x_m, p["y_m"] - target.y_m) < 0.3

            waited = await until(waiting, DRIVE_TIMEOUT_S)
            assert waited["referee"]["order"] == "place"

            current = decision(GamePhase.STOPPED)

            def halted(c: dict[str, Any]) -> bool:
                still = c["command"]["v_m_s"] == c["command"]["omega_rad_s"] == 0
                return bool(c["referee"]["order"] == "halt" and still)

            stopped = await until(halted, STATUS_TIMEOUT_S)
            assert stopped["referee"]["note"] == "referee: stopped"

            current = decision(GamePhase.PLAYING)
            await until(lambda c: c["referee"]["order"] == "play", STATUS_TIMEOUT_S)
            speaking = False  # the referee falls silent mid-match: the robot halts
            silent = await until(lambda c: "silent" in c["referee"]["note"], STATUS_TIMEOUT_S)
            assert halted(silent) or silent["referee"]["order"] == "halt"
    finally:
        talk.cancel()
        await asyncio.gather(talk, return_exceptions=True)
        await bus.close()
