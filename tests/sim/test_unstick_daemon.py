"""Unstick in the daemons of a fast match: the SIP's stall flags reach the selection.

Once play runs, one of our robots is carried by hand (the world's truth, not its wheels) to
the side wall, facing it, its front touching it: its localizer still believes it where it
was, so its play drives it into the wall, as a robot whose localization has gone wrong does.
Its wheels stall; its daemon must run Unstick and never stay stalled longer than the stall
window and the escape's start.
"""

from __future__ import annotations

import asyncio
import math

from csfd.model.geometry import Pose2D
from csfd.sim.fast import FastMatch, FastOptions
from csfd.sim.host import MatchPlay
from csfd.sim.referee import Phase
from tests.conftest import ETC
from tests.sim.test_fast_match import MATCH_BOUND_S

ROBOT = "charlie"
CARRIED_AFTER_S = 0.5  # of play


class CarryAndWatch:
    def __init__(self, match: FastMatch) -> None:
        self.match = match
        self.carried_at_s: float | None = None
        self.stalled_since: float | None = None
        self.longest_stall_s = 0.0
        self.skills: set[str] = set()

    def __call__(self, play: MatchPlay) -> None:
        ref = play.referee
        if ref is None or ref.phase is not Phase.PLAYING:
            self.stalled_since = None
            return
        world, t = play.world, play.world.time_s
        if self.carried_at_s is None and ref.played_s >= CARRIED_AFTER_S:
            g = play.geometry
            y = g.half_width_m - g.robot_radius_m - 0.01
            world.set_robot_pose(ROBOT, Pose2D(1.0, y, math.pi / 2))
            self.carried_at_s = t
        if self.carried_at_s is None:
            return
        robot = self.match.daemons[ROBOT].robot
        if robot.choice is not None:
            self.skills.add(robot.choice.skill.value)
        sip = robot.pioneer.latest
        if sip is not None and sip.stalled:
            self.stalled_since = t if self.stalled_since is None else self.stalled_since
            self.longest_stall_s = max(self.longest_stall_s, t - self.stalled_since)
        else:
            self.stalled_since = None


async def test_a_daemon_driven_into_a_wall_unsticks() -> None:
    match = FastMatch(FastOptions(ETC, opponents="none", duration_s=6.0, seed=3))
    watch = CarryAndWatch(match)
    match.on_step = watch
    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await match.run()
    assert summary["finished"]
    assert watch.carried_at_s is not None
    assert "Unstick" in watch.skills, watch.skills
    window_s = match.daemons[ROBOT].robot.config.behaviour.unstick.window_s
    assert watch.longest_stall_s <= window_s + 1.0, watch.longest_stall_s
