"""The daemon keeps its pose against the truth where dead reckoning drifts: `csfd run --sim`
(in this process, on in-process lines in virtual time) with the simulated Pioneer's odometry
made to slip (4 % scale error, 2 % turn scale error, 0.02 rad of heading drift per metre),
robots standing in the laser's view, driving across the field to a target (no cameras, so
no goal cues: continuity keeps the half)."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

from csfd.clock import VirtualClock
from csfd.commands.status import format_status
from csfd.compose import build_daemon
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.pioneer import SimulatedPioneerDevice
from tests.conftest import copy_etc

# No cameras: the camera task compiles its kernels in a worker thread, and while it does
# (a cold numba cache) the virtual clock runs ahead of the daemon's tasks (teamnet times
# out; tests/motion/test_blind_daemon.py fails the same way on a cold cache). The goal cues
# are tested on scripted inputs (test_localization_pose.py).
SLIP = """
[vision]
enabled = false

[robot.sim_odometry]
scale_error = 0.04
turn_scale_error = 0.02
heading_drift_rad_per_m = 0.02
"""
TARGET = Point(3.2, 1.4)
# Players of no team of ours, in the laser's view but off the way.
OBSTACLES = [Point(1.0, -1.5), Point(2.0, 2.0), Point(-2.5, -1.8)]
# Bound against hangs, in virtual seconds (they run as fast as the machine computes).
ARRIVE_TIMEOUT_S = 60.0
POLL_S = 0.02
# The claim: within this of the truth all the way (the targets are 3 cm RMS and
# 15 cm max on the harder benchmark route); dead reckoning drifts past this at the target.
LOCALIZED_MAX_M = 0.08
LOCALIZED_AT_REST_M = 0.04
DEAD_RECKONING_OFF_M = 0.15


async def test_the_daemon_keeps_its_pose_where_dead_reckoning_drifts(tmp_path: Path) -> None:
    config = load_config(copy_etc(tmp_path, team_overrides=SLIP), "alpha")
    assert config.robot.sim_odometry.scale_error == 0.04
    clock = VirtualClock(autojump=True)
    daemon = build_daemon(
        config, clock, sim=True, config_dir=tmp_path / "etc", goto=TARGET,
        sim_obstacles=OBSTACLES, memory_links=True,
    )  # fmt: skip
    base = next(c for c in daemon.components if isinstance(c, SimulatedPioneerDevice))
    start = config.robot.sim_start
    start_pose = Pose2D(start.x_m, start.y_m, start.theta_rad)
    truth: list[tuple[float, Pose2D]] = []
    errors_m: list[float] = []
    running = asyncio.create_task(daemon.run(), name="daemon")
    try:
        async with asyncio.timeout(ARRIVE_TIMEOUT_S):
            while True:
                assert not running.done()
                p = base.sim.pose()
                truth.append((clock.now_s(), Pose2D(p.x_m, p.y_m, p.theta_rad)))
                control = daemon.board.snapshot()["control"]
                loc = control["localization"] if isinstance(control, dict) else None
                if loc is not None:
                    errors_m.append(_error_m(loc, truth))
                if isinstance(control, dict) and control["note"].startswith("at target"):
                    break
                await clock.sleep_until(clock.now_s() + POLL_S)
            # Standing at the target: a second more of scans.
            await clock.sleep_until(clock.now_s() + 1.0)
        p = base.sim.pose()
        here = Pose2D(p.x_m, p.y_m, p.theta_rad)
        snapshot = daemon.board.snapshot()
        odo = base.sim.odo
        reckoned = start_pose.compose(Pose2D(odo.x_m, odo.y_m, odo.theta_rad))
    finally:
        daemon.request_stop()
        await asyncio.wait({running}, timeout=ARRIVE_TIMEOUT_S)
        if not running.done():
            running.cancel()
    control = snapshot["control"]
    assert isinstance(control, dict)
    loc = control["localization"]
    travelled_m = start_pose.point.distance_to(here.point)
    print(f"drove {travelled_m:.2f} m; localization max error {max(errors_m):.3f} m; "
          f"dead reckoning off {reckoned.point.distance_to(here.point):.3f} m")  # fmt: skip
    assert travelled_m > 3.5  # it got across the field
    assert here.point.distance_to(TARGET) < 0.3
    assert max(errors_m) < LOCALIZED_MAX_M
    assert math.hypot(loc["x_m"] - here.x_m, loc["y_m"] - here.y_m) < LOCALIZED_AT_REST_M
    assert loc["state"] == "tracking"
    assert loc["sigma_xy_m"] < 0.05
    # The odometry alone is off by decimetres: the laser did the work.
    assert reckoned.point.distance_to(here.point) > DEAD_RECKONING_OFF_M
    # `csfd status` says so with the uncertainty.
    text = format_status(snapshot)
    print(next(line for line in text.splitlines() if line.startswith("localization:")))
    assert "localization: tracking, pose +-" in text
    assert "field half not certain" not in text


def _error_m(loc: dict[str, float], truth: list[tuple[float, Pose2D]]) -> float:
    """The estimate's distance from the truth at the estimate's own stamp (interpolated
    between the polls around it)."""
    t = loc["stamp_s"]
    after = next((k for k, (ts, _) in enumerate(truth) if ts >= t), len(truth) - 1)
    (t0, a), (t1, b) = truth[max(after - 1, 0)], truth[after]
    share = 0.0 if t1 <= t0 else min(max((t - t0) / (t1 - t0), 0.0), 1.0)
    x, y = a.x_m + share * (b.x_m - a.x_m), a.y_m + share * (b.y_m - a.y_m)
    return math.hypot(loc["x_m"] - x, loc["y_m"] - y)
