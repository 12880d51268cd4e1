"""A whole simulated match in-process: world, referee, opponents, statistics, and our team as
a policy function (the placeholder until the daemons plug in).

    result = run_match(load_match_config(), field, placeholder_policy(...), 60.0, seed=5)

Every control period (`control_period_s`, 0.1 s) the referee sees the world, its placements
are carried out (robots and ball to the kick-off positions, the dropped ball to its spot),
both teams' commands are applied while play is on (all robots halt otherwise), and the world
steps. The same config, policy and seed give the same match: the world's physics is
deterministic for its inputs and every random draw comes from the seed.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim.match_config import MatchConfig, Team
from csfd.sim.opponents import Command, OpponentTeam, PolicyLimits, decide
from csfd.sim.referee import (
    EventKind,
    Phase,
    RefereeEvent,
    RefereeState,
    kickoff_poses,
    referee_step,
    start_match,
)
from csfd.sim.stats import MatchStats, stats_step
from csfd.sim.world import World, WorldSnapshot

log = logging.getLogger(__name__)

Policy = Callable[[WorldSnapshot, RefereeState], Mapping[str, Command]]

# A match that has not finished after this many times its playing time (plus its pauses)
# is cut off: a referee that never restarts play must not hang a test.
_WORLD_TIME_FACTOR = 4.0


def robot_names(team: Team, n: int) -> tuple[str, ...]:
    """The robots of a side, goalkeeper first: us-1 .. us-n, them-1 .. them-n."""
    return tuple(f"{team.value}-{i + 1}" for i in range(n))


@dataclass(frozen=True, slots=True)
class TraceSample:
    t_s: float
    ball: Point
    poses: tuple[Pose2D, ...]  # in the world's robot order


@dataclass(frozen=True, slots=True)
class MatchResult:
    seed: int
    opponents: str
    duration_s: float  # playing time
    world_s: float  # world clock at the end (pauses included)
    wall_s: float
    finished: bool  # the final whistle was blown
    referee: RefereeState
    stats: MatchStats
    trace: tuple[TraceSample, ...]

    @property
    def speedup(self) -> float:
        return self.world_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary(self) -> dict[str, object]:
        """The figures issue 13 asks of a match, as plain data."""
        s = self.stats
        return {
            "duration_s": round(self.duration_s, 3),
            "wall_s": round(self.wall_s, 3),
            "speedup": round(self.speedup, 2),
            "seed": self.seed,
            "opponents": self.opponents,
            "score": {"us": self.referee.score.us, "them": self.referee.score.them},
            "goals": [
                {
                    "t_s": round(g.played_s, 2),
                    "team": g.team.value,
                    "scorer": g.scorer,
                    "own_goal": g.own_goal,
                }
                for g in s.goals
            ],
            "possession_share": round(s.possession_share(Team.US), 4),
            "shots": {t.value: s.shot_count(t) for t in Team},
            "shots_on_target": {t.value: s.shot_count(t, on_target=True) for t in Team},
        }


def placeholder_policy(
    config: MatchConfig, geometry: FieldGeometry, policy: str = "zonal", team: Team = Team.US
) -> Policy:
    """Our team as one of the opponents' decision functions (no delay, no noise), at the
    physics' robot limits: a stand-in until the real daemons play in the world."""
    limits = PolicyLimits(
        geometry,
        config.physics.kicker,
        config.physics.robot.v_max_m_s,
        config.physics.robot.omega_max_rad_s,
        config.physics.robot.decel_m_s2,
        config.control_period_s,
    )

    def play(snap: WorldSnapshot, referee: RefereeState) -> Mapping[str, Command]:
        return decide(policy, team, snap, limits, circle_closed=referee.circle_closed_to is team)

    return play


def build_world(
    config: MatchConfig, geometry: FieldGeometry, opponents: str, *, our_size: int | None = None
) -> World:
    """The world with both teams at their first kick-off positions (US kicking off)."""
    world = World(geometry, config.physics)
    preset = config.preset(opponents)
    sizes = {Team.US: config.team_size if our_size is None else our_size, Team.THEM: 0}
    places = min(len(config.kickoff.kicking), len(config.kickoff.defending))
    if not 0 <= sizes[Team.US] <= places:
        raise ValueError(f"our_size must be in [0, {places}] (kick-off poses), got {our_size}")
    if preset.policy != "none":
        sizes[Team.THEM] = config.team_size
    for team in Team:
        limits: dict[str, float] = {}
        if team is Team.THEM:
            limits = {"v_max_m_s": preset.v_max_m_s, "omega_max_rad_s": preset.omega_max_rad_s}
        poses = kickoff_poses(config.kickoff, team, kicking=team is Team.US)
        for name, pose in zip(robot_names(team, sizes[team]), poses, strict=False):
            world.add_robot(name, pose, team=team.value, **limits)
    return world


def place_for_kickoff(world: World, config: MatchConfig, kicking: Team) -> None:
    """The referee's hands: every robot to its kick-off pose, the ball to the centre spot."""
    for team in Team:
        poses = kickoff_poses(config.kickoff, team, kicking=team is kicking)
        for body, pose in zip(world.snapshot().team(team.value), poses, strict=False):
            world.set_robot_pose(body.name, pose)
    world.ball = Point(0.0, 0.0)


def _carry_out(world: World, config: MatchConfig, events: tuple[RefereeEvent, ...]) -> None:
    for e in events:
        if e.kind is EventKind.KICKOFF_POSITIONS and e.team is not None:
            place_for_kickoff(world, config, e.team)
        elif e.kind is EventKind.DROPPED_BALL and e.spot is not None:
            world.ball = e.spot


def run_match(
    config: MatchConfig,
    geometry: FieldGeometry,
    our_policy: Policy,
    seconds: float,
    seed: int,
    *,
    opponents: str = "zonal",
    our_size: int | None = None,
    first_kickoff: Team | None = None,
    trace_every: int = 0,
    on_cycle: Callable[[World, RefereeState], RefereeState] | None = None,
) -> MatchResult:
    """Play `seconds` of playing time (split into the configured halves) and return the
    result. The first kick-off goes to `first_kickoff`, or by a coin toss from the seed.
    `trace_every` > 0 records ball and poses every that many control cycles;
    `on_cycle(world, referee)` may change the referee's state each cycle (STOP / START)."""
    if not seconds > 0.0:
        raise ValueError(f"seconds must be > 0, got {seconds}")
    ref_cfg = dataclasses.replace(config.referee, half_s=seconds / config.referee.halves)
    rng = np.random.default_rng(seed)
    toss = Team.US if rng.integers(2) == 0 else Team.THEM
    first = toss if first_kickoff is None else first_kickoff
    preset = config.preset(opponents)
    world = build_world(config, geometry, opponents, our_size=our_size)
    them = OpponentTeam(
        preset,
        Team.THEM,
        geometry,
        config.physics.kicker,
        config.physics.robot.decel_m_s2,
        int(rng.integers(2**31)),
    )
    period = config.control_period_s
    pauses = (
        ref_cfg.kickoff_wait_s + ref_cfg.goal_pause_s + ref_cfg.drop_pause_s + ref_cfg.half_time_s
    )
    world_limit_s = _WORLD_TIME_FACTOR * (seconds + 20.0 * pauses)
    referee = start_match(first, world.time_s)
    _carry_out(world, config, referee.new_events)
    stats = MatchStats()
    trace: list[TraceSample] = []
    cycle = 0
    t0 = time.perf_counter()
    while referee.phase is not Phase.FINISHED and world.time_s < world_limit_s:
        snap = world.snapshot()
        if referee.playing:
            commands = dict(our_policy(snap, referee))
            closed = referee.circle_closed_to is Team.THEM
            commands.update(them.commands(snap, circle_closed=closed))
            for name, cmd in commands.items():
                world.set_command(name, cmd.v_m_s, cmd.omega_rad_s)
                if cmd.kick:
                    world.kick(name)
        else:
            world.halt()
        world.step(period)
        snap = world.snapshot()
        referee = referee_step(referee, snap, ref_cfg, geometry)
        if on_cycle is not None:
            referee = on_cycle(world, referee)
        if referee.phase is not Phase.PLAYING:
            world.halt()
        stats = stats_step(stats, snap, world.drain_ball_events(), referee, geometry, config.stats)
        _carry_out(world, config, referee.new_events)
        for e in referee.new_events:
            log.debug("referee at %.1f s: %s %s %s", e.t_s, e.kind, e.team or "", e.detail)
        cycle += 1
        if trace_every > 0 and cycle % trace_every == 0:
            s = world.snapshot()
            trace.append(TraceSample(s.time_s, s.ball, tuple(b.pose for b in s.robots)))
    wall = time.perf_counter() - t0
    finished = referee.phase is Phase.FINISHED
    if not finished:
        log.warning("match cut off at world time %.0f s without the final whistle", world.time_s)
    return MatchResult(
        seed,
        opponents,
        referee.played_s,
        world.time_s,
        wall,
        finished,
        referee,
        stats,
        tuple(trace),
    )


# -- benchmark ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class StepBench:
    """Median wall time of one `World.step(control period)`: a moving 4 v 4 (8 robots and the
    ball, pushing and colliding) against an empty world's (walls and a resting ball) in the
    same run."""

    robots: int
    substeps_per_step: int
    median_us: float
    baseline_median_us: float

    @property
    def ratio(self) -> float:
        return self.median_us / self.baseline_median_us

    def summary(self) -> dict[str, float | int]:
        """The figures as `csfd bench`-style JSON."""
        return {
            "robots": self.robots,
            "substeps_per_step": self.substeps_per_step,
            "step_median_us": round(self.median_us, 1),
            "empty_world_median_us": round(self.baseline_median_us, 1),
            "ratio": round(self.ratio, 2),
        }


def bench_world_step(
    config: MatchConfig, geometry: FieldGeometry, *, steps: int = 300, seed: int = 1
) -> StepBench:
    """`csfd bench world`: time `World.step` for a 4 v 4 swarm match vs an empty world."""
    period = config.control_period_s
    busy = build_world(config, geometry, "swarm")
    busy.ball = Point(0.3, 0.2)
    swarm = dataclasses.replace(config.preset("swarm"), reaction_delay_max_s=0.0)
    decel = config.physics.robot.decel_m_s2
    sides = [
        OpponentTeam(swarm, team, geometry, config.physics.kicker, decel, seed) for team in Team
    ]
    empty = World(geometry, config.physics)

    def timed(world: World, drive: bool) -> list[float]:
        out = []
        for _ in range(steps):
            if drive:
                snap = world.snapshot()
                for side in sides:
                    for name, cmd in side.commands(snap, circle_closed=False).items():
                        world.set_command(name, cmd.v_m_s, cmd.omega_rad_s)
            t = time.perf_counter()
            world.step(period)
            out.append(time.perf_counter() - t)
        return out

    baseline = timed(empty, False)
    busy_times = timed(busy, True)
    return StepBench(
        len(busy.robots()),
        round(period / config.physics.substep_s),
        statistics.median(busy_times) * 1e6,
        statistics.median(baseline) * 1e6,
    )
