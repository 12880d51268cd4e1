"""The kick-offs after the first, in the fast match: our daemons place themselves again.

A goal is scripted (the ball put rolling into their goal once play has run 0.5 s); after it,
and after the half-time break, every one of our daemons must drive to its kick-off pose
again and stand there, well before the referee's prepare limit. (A placement's hold left
over from the kick-off before once kept a robot "at target" wherever it stood.)
"""

from __future__ import annotations

import asyncio

from csfd.model.geometry import Pose2D
from csfd.sim.fast import FastMatch, FastOptions
from csfd.sim.host import MatchPlay
from csfd.sim.match_config import Team
from csfd.sim.referee import EventKind, Phase, kickoff_poses
from tests.conftest import ETC
from tests.sim.test_fast_match import MATCH_BOUND_S, ScriptedGoal


class PlayStarts:
    """The scripted goal, and where our robots stand (by the world's truth) at each start
    of play after a kick-off whistle."""

    def __init__(self, goal: ScriptedGoal) -> None:
        self.goal = goal
        self.starts: list[tuple[float, dict[str, Pose2D]]] = []
        self._phase: Phase | None = None

    def __call__(self, play: MatchPlay) -> None:
        self.goal(play)
        ref = play.referee
        if ref is None:
            return
        if ref.phase is Phase.PLAYING and self._phase is Phase.KICKOFF:
            ours = {b.name: b.pose for b in play.world.snapshot().team(Team.US.value)}
            self.starts.append((play.world.time_s, ours))
        self._phase = ref.phase


async def test_after_a_goal_and_at_half_time_our_daemons_place_themselves_again() -> None:
    # Halves of 2 s: the goal after 0.5 s, their kick-off after it, ours after half time.
    match = FastMatch(FastOptions(ETC, opponents="zonal", duration_s=4.0, seed=2))
    watch = PlayStarts(ScriptedGoal(after_s=0.5))
    match.on_step = watch
    async with asyncio.timeout(MATCH_BOUND_S):
        summary = await match.run()
    assert summary["finished"]
    ref = match.play.referee
    assert ref is not None
    events = ref.events
    goal = next(e for e in events if e.kind is EventKind.GOAL)
    assert goal.team is Team.US
    positions = [e for e in events if e.kind is EventKind.KICKOFF_POSITIONS]
    placed = [e for e in events if e.kind is EventKind.PLACED]
    assert len(positions) >= 3  # the first, after the goal, after half time
    assert len(placed) == len(positions)
    limit_s = match.match.referee.prepare_max_s
    for order, (start, done) in enumerate(zip(positions, placed, strict=True)):
        assert "not placed" not in done.detail, (order, done.detail)
        assert done.t_s - start.t_s < limit_s / 2.0, (order, done.t_s - start.t_s)
    # At every start of play each of ours stands on a kick-off pose of ours (as the referee
    # counts it placed: within placed_m).
    assert len(watch.starts) == len(positions)
    placed_m = match.match.referee.placed_m
    for start, (_t, standing) in zip(positions, watch.starts, strict=True):
        poses = kickoff_poses(match.match.kickoff, Team.US, kicking=start.team is Team.US)
        for name, pose in standing.items():
            nearest = min(p.point.distance_to(pose.point) for p in poses)
            assert nearest <= placed_m, (start.t_s, name, pose, nearest)
