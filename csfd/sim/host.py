"""The match world host: one World with physics in real time, the referee, an opponent
preset, and for each of our robots its simulated Pioneer and LMS200 served on ptys.

`csfd match` runs it as a process of its own (`python -m csfd.sim.host ...`) and talks to
it in JSON lines on stdout (docs/match.md):

    {"endpoints": {"alpha": {"pioneer": "/tmp/.../alpha-pioneer", "laser": "..."}, ...},
     "truth": "/tmp/.../truth.sock"}      # the ground truth for the cameras (csfd.sim.truth)
    {"status": {"phase": ..., "played_s": ..., "score": {...}, ...}}   # about once a second
    {"summary": {...}}                                                  # at the end

The world stands still (the devices already answer) until a line `start` arrives on stdin,
so the daemons can start first; end of stdin (the launcher gone) or SIGINT/SIGTERM ends the
match early, with its summary. After the final whistle the world halts, the summary is
printed, and the devices go on answering until stdin ends, so that the daemons can be
stopped before their devices vanish. The physics runs in 10 ms substeps, stepped every
`STEP_PERIOD_S` on the system clock; the referee, the opponents and the statistics run every
control period of etc/match.toml (0.1 s).

Our robots move by their simulated Pioneers' wheel commands (csfd.sim.pioneer.PhysicsBody).
The referee's decisions reach our daemons over teamnet (csfd.sim.referee_link: a session
with the referee's credential; before `start` they hear STOPPED), and the daemons act on
them: they drive to their kick-off positions themselves (the referee waits for them, phase
PREPARE) and halt at stoppages. The host places only the opponents and the ball for a
kick-off (the ball again once our robots stand, in case one nudged it) and the ball for a
dropped ball, and halts the opponents at stoppages.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import logging
import math
import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from csfd.config import Config, config_digest, load_config
from csfd.errors import CsfdError
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim import _raycast
from csfd.sim.lms200 import SimulatedLms200Device
from csfd.sim.match import MatchResult, build_world, place_for_kickoff
from csfd.sim.match_config import MatchConfig, Team, load_match_config
from csfd.sim.opponents import OpponentTeam
from csfd.sim.pioneer import PhysicsBody, SimulatedPioneerDevice
from csfd.sim.referee import (
    EventKind,
    Phase,
    RefereeState,
    kickoff_poses,
    referee_decision,
    referee_step,
    start_match,
    stop,
)
from csfd.sim.referee_link import RefereeBox, RefereeLinkError, referee_bus
from csfd.sim.saves import keeper_saves
from csfd.sim.stats import MatchStats, stats_step
from csfd.sim.truth import TruthServer
from csfd.sim.world import World, WorldSnapshot
from csfd.warmup import KernelWarmUp
from drivers.clock import SYSTEM_CLOCK
from drivers.lms200 import _kernels as lms200_kernels
from drivers.lms200 import codec as lms200_codec

if TYPE_CHECKING:
    from csfd.gamelog.recorder import WorldRecorder

_LOGGER = logging.getLogger(__name__)

# The physics is stepped this often (in its own 10 ms substeps; a late step catches up).
STEP_PERIOD_S = 0.01
# A step later than this catches up no further: the world slows down rather than bursting.
MAX_CATCH_UP_S = 0.1
# The ground truth goes to the daemons' cameras this often (the camera rate).
TRUTH_PERIOD_S = 1.0 / 30.0
# A status line this often.
STATUS_PERIOD_S = 1.0
# The command that starts the match, on stdin.
START_LINE = "start"
# `take-off NAME` / `put-back NAME` on stdin: a robot carried off the field (parked beside
# it, this far beyond the side line) and put back at its configured start pose.
TAKE_OFF, PUT_BACK = "take-off", "put-back"
PARK_BEYOND_SIDE_M = 1.5


class HostError(CsfdError):
    """The match host cannot start (configuration, robots)."""


@dataclass(frozen=True, slots=True)
class HostOptions:
    config_dir: Path
    robots: tuple[str, ...]  # our robots, goalkeeper first (the kick-off poses' order)
    link_dir: Path  # where the device ptys' symlinks go
    opponents: str = "zonal"
    duration_s: float = 600.0  # playing time, both halves
    seed: int = 0
    mcap_dir: Path | None = None  # the world's game log (docs/logs.md); None: not kept
    referee_listen: tuple[str, ...] = ()  # where the referee's session listens (the view)


def kicks_of(pioneers: Mapping[str, SimulatedPioneerDevice]) -> dict[str, dict[str, int]]:
    """Each robot's kicker pulses and hits, from its simulated Pioneer's body."""
    return {
        r: {"kicks": b.kicks, "kicks_hit": b.kicks_hit}
        for r, p in pioneers.items()
        if isinstance(b := p.sim.body, PhysicsBody)
    }


class MatchPlay:
    """The match without its devices: one World with physics (our robots at the kick-off
    positions, the opponents of the preset), the referee, the opponents and the statistics.
    Whoever owns the clock calls `advance(now_s)` often (every `STEP_PERIOD_S`): the host on
    the system clock, a fast match (csfd.sim.fast) on its virtual clock; both play the same
    steps in the same order.

    `self_placing`: the teams that go to their kick-off positions themselves (daemons that
    hear the referee); the world places the others. `referee_box`: where the referee's
    decisions are published (csfd.sim.referee_link); before the kick-off it says STOPPED.
    `starts`: where our robots stand at first (the poses their daemons believe they start
    at, `[robot] sim_start`); default the kick-off poses. `their_robots`: the other side's
    bodies (name -> world pose) when daemons drive them (csfd vs csfd, csfd.sim.versus)."""

    def __init__(
        self,
        match: MatchConfig,
        geometry: FieldGeometry,
        robots: Sequence[str],
        opponents: str,
        duration_s: float,
        seed: int,
        *,
        self_placing: frozenset[Team] = frozenset(),
        referee_box: RefereeBox | None = None,
        starts: Sequence[Pose2D] | None = None,
        their_robots: Mapping[str, Pose2D] | None = None,
    ) -> None:
        if not robots:
            raise HostError("no robots for the match")
        self.match = match
        self.geometry = geometry
        self.opponents = opponents
        self.seed = seed
        self.world: World = build_world(match, geometry, opponents, our_size=0)
        poses = kickoff_poses(match.kickoff, Team.US, kicking=True)
        if len(robots) > len(poses):
            raise HostError(f"at most {len(poses)} robots (kick-off poses), got {robots}")
        for robot, pose in zip(robots, poses if starts is None else starts, strict=False):
            self.world.add_robot(robot, pose, team=Team.US.value)
        # The other side's bodies where its daemons drive them (csfd vs csfd), at their
        # starts; the preset (`csfd`) then drives nothing.
        for robot, pose in ({} if their_robots is None else their_robots).items():
            self.world.add_robot(robot, pose, team=Team.THEM.value)
        rng = np.random.default_rng(seed)
        self.first_kickoff = Team.US if rng.integers(2) == 0 else Team.THEM
        self.them = OpponentTeam(
            match.preset(opponents),
            Team.THEM,
            geometry,
            match.physics.kicker,
            match.physics.robot.decel_m_s2,
            int(rng.integers(2**31)),
        )
        self.referee_config = dataclasses.replace(
            match.referee, half_s=duration_s / match.referee.halves
        )
        self.referee: RefereeState | None = None
        self.self_placing = self_placing
        self.referee_box = referee_box
        self.waiting = stop(start_match(self.first_kickoff, 0.0, self_placing), 0.0)
        self.stats = MatchStats()
        self.distance_m = {b.name: 0.0 for b in self.world.robots()}
        self.ball_distance_m = 0.0
        self._positions: dict[str, Point] = {}
        self._ball = self.world.ball
        self._mark_positions()
        self._last_s: float | None = None
        self._next_control_s = 0.0
        # Told the world after every control period (the game log's ground truth).
        self.on_control: Callable[[WorldSnapshot, RefereeState], None] | None = None

    @property
    def finished(self) -> bool:
        return self.referee is not None and self.referee.phase is Phase.FINISHED

    def kick_off(self, now_s: float) -> None:
        """Start the match: the referee's first kick-off positions; control steps from now."""
        self.referee = start_match(self.first_kickoff, self.world.time_s, self.self_placing)
        self._carry_out(self.referee)
        self._mark_positions()
        if self.on_control is not None:
            self.on_control(self.world.snapshot(), self.referee)
        self._last_s = self._next_control_s = now_s

    def advance(self, now_s: float) -> None:
        """Step the physics by the time since the last call (at most `MAX_CATCH_UP_S`), and
        the referee, opponents and statistics when a control period is due."""
        if self.referee is None:
            self.kick_off(now_s)
        last = now_s if self._last_s is None else self._last_s
        self._last_s = now_s
        self.world.step(min(now_s - last, MAX_CATCH_UP_S))
        if now_s >= self._next_control_s:
            self.control_step()
            self._next_control_s = max(self._next_control_s + self.match.control_period_s, now_s)
            self.publish_referee(now_s)

    def publish_referee(self, now_s: float) -> None:
        """The referee's decision to the robots (when it changed, or is due again)."""
        if self.referee_box is not None:
            self.referee_box.offer(self.referee or self.waiting, now_s)

    def decision_phase(self) -> str:
        """The phase our robots hear from the referee."""
        state = self.referee or self.waiting
        return referee_decision(state, Team.US, self.match.kickoff).phase.value

    def _carry_out(self, referee: RefereeState) -> None:
        for e in referee.new_events:
            _LOGGER.info("referee at %.1f s: %s %s %s", e.t_s, e.kind, e.team or "", e.detail)
            if e.kind is EventKind.KICKOFF_POSITIONS and e.team is not None:
                if self.self_placing:
                    self._place_others(e.team)
                else:
                    place_for_kickoff(self.world, self.match, e.team)
            elif e.kind is EventKind.PLACED:
                self.world.ball = Point(0.0, 0.0)  # in case a robot nudged it on its way
            elif e.kind is EventKind.DROPPED_BALL and e.spot is not None:
                self.world.ball = e.spot

    def _place_others(self, kicking: Team) -> None:
        """The referee's hands: the teams that do not place themselves to their kick-off
        poses, the ball to the centre spot."""
        for team in Team:
            if team in self.self_placing:
                continue
            poses = kickoff_poses(self.match.kickoff, team, kicking=team is kicking)
            for body, pose in zip(self.world.snapshot().team(team.value), poses, strict=False):
                self.world.set_robot_pose(body.name, pose)
        self.world.ball = Point(0.0, 0.0)

    def _halt(self) -> None:
        """At a stoppage: every robot the world drives halts (self-placing teams halt on
        the referee's word, and drive to their kick-off positions)."""
        if not self.self_placing:
            self.world.halt()  # ours are driven again by their Pioneers' next wheel commands
            return
        for body in self.world.robots():
            if Team(body.team) not in self.self_placing:
                self.world.set_command(body.name, 0.0, 0.0)

    def control_step(self) -> None:
        """One control period's referee, opponents and statistics (after the physics)."""
        world, referee = self.world, self.referee
        assert referee is not None
        self._count_distance()
        snap = world.snapshot()
        referee = referee_step(
            referee, snap, self.referee_config, self.geometry, self.match.kickoff
        )
        events = world.drain_ball_events()
        self.stats = stats_step(self.stats, snap, events, referee, self.geometry, self.match.stats)
        if referee.playing:
            closed = referee.circle_closed_to is Team.THEM
            for name, cmd in self.them.commands(snap, circle_closed=closed).items():
                world.set_command(name, cmd.v_m_s, cmd.omega_rad_s)
                if cmd.kick:
                    world.kick(name)
        else:
            self._halt()
        self.referee = referee
        self._carry_out(referee)
        self._mark_positions()  # placements (teleports) are not driven
        if self.on_control is not None:
            self.on_control(world.snapshot(), referee)

    def take_off(self, robot: str) -> None:
        """Carry `robot` off the field: parked beside it, out of the referee's count."""
        names = [b.name for b in self.world.robots()]
        g = self.geometry
        x = -g.half_length_m + 1.0 + 0.8 * names.index(robot)
        self.world.set_robot_pose(robot, Pose2D(x, -(g.half_width_m + PARK_BEYOND_SIDE_M), 0.0))
        self.world.set_command(robot, 0.0, 0.0)
        self._mark_positions()  # carried, not driven
        _LOGGER.info("%s taken off the field", robot)

    def put_back(self, robot: str, pose: Pose2D) -> None:
        """Put `robot` back at `pose`, or beside it in y if a robot or the ball is there."""
        r = self.world.robot(robot).radius_m
        for dy in (0.0, 0.6, -0.6, 1.2, -1.2):
            spot = Pose2D(pose.x_m, pose.y_m + dy, pose.theta_rad)
            if self.world.disc_is_free(spot.point, r, ignore=robot):
                break
        self.world.set_robot_pose(robot, spot)
        self._mark_positions()
        _LOGGER.info("%s put back at (%+.2f, %+.2f)", robot, spot.x_m, spot.y_m)

    def _mark_positions(self) -> None:
        self._positions = {b.name: b.pose.point for b in self.world.robots()}
        self._ball = self.world.ball

    def _count_distance(self) -> None:
        """Add the way each robot went since the last control step to its distance."""
        for b in self.world.robots():
            self.distance_m[b.name] += b.pose.point.distance_to(self._positions[b.name])
        self.ball_distance_m += self.world.ball.distance_to(self._ball)

    def status(self) -> dict[str, Any]:
        ref = self.referee
        snap = self.world.snapshot()
        return {
            "phase": "waiting" if ref is None else ref.phase.value,
            "referee": self.decision_phase(),
            "half": 0 if ref is None else ref.half,
            "played_s": 0.0 if ref is None else round(ref.played_s, 1),
            "world_s": round(snap.time_s, 2),
            "score": {"us": 0, "them": 0}
            if ref is None
            else {"us": ref.score.us, "them": ref.score.them},
            "ball": {"x_m": round(snap.ball.x_m, 3), "y_m": round(snap.ball.y_m, 3)},
        }

    def summary(self, wall_s: float) -> dict[str, Any]:
        """The world's side of the match summary (docs/match.md)."""
        ref = self.referee or self.waiting
        result = MatchResult(
            self.seed, self.opponents, ref.played_s, self.world.time_s, wall_s,
            ref.phase is Phase.FINISHED, ref, self.stats, (),
        )  # fmt: skip
        return (
            result.summary()
            | {
                "finished": result.finished,
                "world_s": round(self.world.time_s, 2),
                "distance_m": {name: round(d, 2) for name, d in self.distance_m.items()},
                "ball_distance_m": round(self.ball_distance_m, 2),
            }
            | keeper_saves(self.stats, self.geometry, self.match.physics).as_dict()
        )


class MatchHost:
    """One match world and its devices (see the module doc)."""

    def __init__(self, options: HostOptions) -> None:
        self.options = options
        # The simulators' compiled kernels load (a cold cache: compile) before any device
        # serves; `serve` says at the end whether any compiled later, in the match.
        self.kernels = KernelWarmUp((_raycast, lms200_kernels, lms200_codec))
        self.kernels.run()
        try:
            self.configs: dict[str, Config] = {
                r: load_config(options.config_dir, r) for r in options.robots
            }
        except CsfdError as e:
            raise HostError(str(e)) from e
        self.match: MatchConfig = load_match_config(options.config_dir)
        if not options.robots:
            raise HostError("no robots for the match")
        self.geometry = self.configs[options.robots[0]].field
        try:  # the referee box: our daemons hear the referee and place themselves
            bus = referee_bus(self.configs, options.config_dir, SYSTEM_CLOCK,
                              options.referee_listen)  # fmt: skip
        except RefereeLinkError as e:
            raise HostError(str(e)) from e
        team = self.configs[options.robots[0]].team.name
        self.play_state = MatchPlay(
            self.match, self.geometry, options.robots, options.opponents, options.duration_s,
            options.seed, self_placing=frozenset({Team.US}),
            referee_box=RefereeBox(bus, {team: Team.US}, self.match.kickoff),
            starts=[_start_pose(self.configs[r]) for r in options.robots],
        )  # fmt: skip
        self.world: World = self.play_state.world
        options.link_dir.mkdir(parents=True, exist_ok=True)
        self.pioneers = {
            r: SimulatedPioneerDevice(
                self.world,
                r,
                c.pioneer,
                link_path=options.link_dir / f"{r}-pioneer",
                slip=c.robot.sim_odometry,
            )
            for r, c in self.configs.items()
        }
        self.lasers = {
            r: SimulatedLms200Device(
                self.world, r, c.laser, link_path=options.link_dir / f"{r}-laser"
            )
            for r, c in self.configs.items()
        }
        self.truth = TruthServer(self.world, options.link_dir / "truth.sock")
        self.recorder: WorldRecorder | None = None
        if options.mcap_dir is not None:
            from csfd.gamelog.recorder import WorldRecorder

            digest = config_digest({"match": self.match, "team": self.configs})
            self.recorder = WorldRecorder(
                options.mcap_dir, self.geometry, SYSTEM_CLOCK, seed=options.seed,
                config_digest=digest, opponents=options.opponents,
                max_bytes=self.configs[options.robots[0]].log.mcap_max_bytes,
            )  # fmt: skip
            self.play_state.on_control = self.recorder.control
            self.recorder.start()
        self.summary_sent = False
        self.wall_s = 0.0

    @property
    def referee(self) -> RefereeState | None:
        return self.play_state.referee

    def endpoints(self) -> dict[str, dict[str, str]]:
        """Each robot's device ports, for its `[pioneer] port` and `[laser] port`."""
        return {
            r: {"pioneer": self.pioneers[r].port_url, "laser": self.lasers[r].port_url}
            for r in self.options.robots
        }

    # -- the match ---------------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        return self.play_state.status()

    def summary(self) -> dict[str, Any]:
        return self.play_state.summary(self.wall_s) | {"kicks": kicks_of(self.pioneers)}

    async def play(self, started: asyncio.Event, emit: Callable[[dict[str, Any]], None]) -> None:
        """Step the world in real time until the final whistle; from `started` on, with the
        referee (before it, the world stands and the devices answer)."""
        clock = SYSTEM_CLOCK
        next_status = next_truth = clock.now_s()
        t0_wall = time.perf_counter()
        while not self.play_state.finished:
            now = clock.now_s()
            if started.is_set():
                if self.referee is None:
                    t0_wall = time.perf_counter()
                self.play_state.advance(now)
                self.wall_s = time.perf_counter() - t0_wall
            else:
                self.play_state.publish_referee(now)  # STOPPED until the match starts
            if now >= next_truth:
                self.truth.publish()
                next_truth = max(next_truth + TRUTH_PERIOD_S, now)
            if now >= next_status:
                status = self.status()
                emit({"status": status})
                if self.recorder is not None:
                    self.recorder.status(status)
                next_status += STATUS_PERIOD_S
            await clock.sleep_until(now + STEP_PERIOD_S)

    async def run(self, started: asyncio.Event, emit: Callable[[dict[str, Any]], None]) -> None:
        """Serve the devices and play (see `play`); at the final whistle, halt, emit the
        summary and go on serving the devices (the daemons are stopped first) until
        cancelled."""
        async with asyncio.TaskGroup() as tg:
            devices = [
                *(
                    tg.create_task(d.run(), name=f"sim-pioneer-{r}")
                    for r, d in self.pioneers.items()
                ),
                *(tg.create_task(d.run(), name=f"sim-lms200-{r}") for r, d in self.lasers.items()),
            ]
            for served in [*self.pioneers.values(), *self.lasers.values()]:
                await served.start()  # the ptys exist before anyone is told where they are
            await self.truth.start()
            box = self.play_state.referee_box
            assert box is not None
            await box.bus.open()
            emit({"endpoints": self.endpoints(), "truth": str(self.truth.path)})
            try:
                await self.play(started, emit)
                self.world.halt()
                emit({"summary": self.summary()})
                self.summary_sent = True
                while True:  # until cancelled: the devices answer, the referee says FINISHED
                    now = SYSTEM_CLOCK.now_s()
                    self.play_state.publish_referee(now)
                    await SYSTEM_CLOCK.sleep_until(now + STATUS_PERIOD_S / 4)
            finally:
                for task in devices:
                    task.cancel()
                await self.truth.close()
                await box.bus.close()


# -- the process -----------------------------------------------------------------------------


def _emit(record: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(record) + "\n")
    sys.stdout.flush()


def _start_pose(config: Config) -> Pose2D:
    """Where a daemon believes its robot starts (and where the world puts it back)."""
    s = config.robot.sim_start
    return Pose2D(s.x_m, s.y_m, s.theta_rad)


async def _watch_stdin(host: MatchHost, started: asyncio.Event, stop: asyncio.Event) -> None:
    """`start` on stdin starts the match, `take-off NAME` / `put-back NAME` carry one of our
    robots off and back; end of stdin (the launcher gone) stops it."""
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)
    while line := await reader.readline():
        command, _, robot = line.strip().decode(errors="replace").partition(" ")
        if command == START_LINE:
            started.set()
        elif command in (TAKE_OFF, PUT_BACK) and robot in host.configs:
            if command == TAKE_OFF:
                host.play_state.take_off(robot)
            else:
                host.play_state.put_back(robot, _start_pose(host.configs[robot]))
        else:
            _LOGGER.warning("stdin: %r is not a command (start, take-off NAME, put-back NAME)",
                            line.strip().decode(errors="replace"))  # fmt: skip
    stop.set()


async def serve(options: HostOptions) -> int:
    host = MatchHost(options)
    started, stop = asyncio.Event(), asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    match = asyncio.ensure_future(host.run(started, _emit))
    watcher = asyncio.ensure_future(_watch_stdin(host, started, stop))
    stopper = asyncio.ensure_future(stop.wait())
    try:
        await asyncio.wait({match, stopper}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in (match, watcher, stopper):
            task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await match
    if not host.summary_sent:
        _emit({"summary": host.summary()})
    host.kernels.report()
    if host.recorder is not None:
        host.recorder.summary(host.summary())
        await asyncio.to_thread(host.recorder.close)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m csfd.sim.host", description=__doc__)
    p.add_argument("--config-dir", type=Path, required=True)
    p.add_argument("--robots", required=True, help="comma-separated, goalkeeper first")
    p.add_argument("--link-dir", type=Path, required=True)
    p.add_argument("--opponents", default="zonal")
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mcap-dir", type=Path, help="keep the world's game log here")
    p.add_argument("--referee-listen", action="append", default=[], metavar="ENDPOINT",
                   help="where the referee's session listens (csfd match --view)")  # fmt: skip
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="sim-world: %(levelname)s %(message)s")
    if not (args.duration > 0 and math.isfinite(args.duration)):
        sys.stderr.write("sim-world: --duration must be a positive number of seconds\n")
        return 2
    options = HostOptions(
        args.config_dir, tuple(args.robots.split(",")), args.link_dir,
        args.opponents, args.duration, args.seed, args.mcap_dir, tuple(args.referee_listen),
    )  # fmt: skip
    try:
        return asyncio.run(serve(options))
    except CsfdError as e:
        sys.stderr.write(f"sim-world: {e}\n")
        return 1


if __name__ == "__main__":
    sys.exit(main())
