"""Never driving blind, end to end: the daemon with its simulated devices (in this process,
so that the test holds the simulated world and the laser's host) drives towards a player at
top speed, the laser vanishes, and the base must stop short of the player.

Twice: on ptys in real time (the drivers as in production), and on in-process lines in
virtual time (the same code; nothing depends on how busy the machine is)."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from csfd.clock import Clock, MonotonicClock, VirtualClock
from csfd.compose import build_daemon
from csfd.config import load_config
from csfd.model.geometry import Point
from csfd.sim.lms200 import SimulatedLms200Device
from csfd.sim.pioneer import SimulatedPioneerDevice
from tests.conftest import copy_etc

# Bounds against hangs on a loaded machine, not performance limits.
REACH_TOP_SPEED_TIMEOUT_S = 60.0
COME_TO_REST_TIMEOUT_S = 30.0
POLL_S = 0.02
# The base counts as at rest when it has not moved this far over REST_WINDOW_S.
REST_WINDOW_S = 1.0
REST_MOTION_M = 0.005

OBSTACLE = Point(2.5, 0.0)
CONTACT_M = 0.5  # two 0.25 m robots touch
# The laser is cut this far from contact: the follower still drives at the Pioneer's top
# speed here (it slows for obstacles from ~1.4 m), and the stopping distance is ~0.55 m
# (~0.2 m on the stale scan plus ~0.35 m braking from 1 m/s).
KILL_AT_CONTACT_DISTANCE_M = 1.45
STOPPING_ALLOWANCE_M = 0.2 + 0.35


@pytest.mark.parametrize("links", ["pty", "memory"])
async def test_with_the_laser_gone_the_robot_stops_short_of_the_player_ahead(
    tmp_path: Path, links: str
) -> None:
    config = load_config(copy_etc(tmp_path), "alpha")
    clock: Clock = MonotonicClock() if links == "pty" else VirtualClock(autojump=True)
    # The commanded destination lies inside the player: without obstacles the straight
    # path runs into it.
    daemon = build_daemon(
        config, clock, sim=True, config_dir=tmp_path / "etc", goto=OBSTACLE,
        sim_obstacles=[OBSTACLE], memory_links=links == "memory",
    )  # fmt: skip
    laser = next(c for c in daemon.components if isinstance(c, SimulatedLms200Device))
    base = next(c for c in daemon.components if isinstance(c, SimulatedPioneerDevice))
    running = asyncio.create_task(daemon.run(), name="daemon")
    try:
        async with asyncio.timeout(REACH_TOP_SPEED_TIMEOUT_S):
            while _contact_distance_m(base) > KILL_AT_CONTACT_DISTANCE_M:
                assert not running.done()
                await clock.sleep_until(clock.now_s() + POLL_S)
        v_at_kill = float(base.status()["v_m_s"])  # type: ignore[arg-type]
        x_at_kill = _x_m(base)
        await laser.served.unplug()
        closest_m = math.inf
        async with asyncio.timeout(COME_TO_REST_TIMEOUT_S):
            track: list[tuple[float, float]] = []
            while True:
                now = clock.now_s()
                track.append((now, _x_m(base)))
                closest_m = min(closest_m, _contact_distance_m(base) + CONTACT_M)
                back = [x for t, x in track if now - t >= REST_WINDOW_S]
                if back and abs(back[-1] - track[-1][1]) < REST_MOTION_M:
                    break
                await clock.sleep_until(now + POLL_S)
        status = base.status()
        control = daemon.board.snapshot()["control"]
    finally:
        daemon.request_stop()
        await asyncio.wait({running}, timeout=COME_TO_REST_TIMEOUT_S)
        if not running.done():
            running.cancel()
    travelled_m = _x_m(base) - x_at_kill
    print(f"{links}: laser cut at {v_at_kill:.2f} m/s; base ran on {travelled_m:.3f} m")
    assert v_at_kill > 0.8  # it was driving fast when the laser went
    assert closest_m > CONTACT_M  # stopped short of the player
    if links == "memory":  # in virtual time the loop is never late: the distance is exact
        assert travelled_m < STOPPING_ALLOWANCE_M
    assert status["stalls"] == 0
    assert isinstance(control, dict)
    assert "laser blind" in control["note"]
    assert control["command"]["v_m_s"] == 0.0


def _x_m(base: SimulatedPioneerDevice) -> float:
    return base.sim.pose().x_m


def _contact_distance_m(base: SimulatedPioneerDevice) -> float:
    p = base.sim.pose()
    return math.hypot(p.x_m - OBSTACLE.x_m, p.y_m - OBSTACLE.y_m) - CONTACT_M
