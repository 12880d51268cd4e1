"""`csfd match --fast`: the same match as `csfd match`, in one process on a virtual clock, as
fast as the machine computes it, the same for the same seed.

    summary = asyncio.run(play_fast(FastOptions(duration_s=60.0, seed=5)))

One asyncio loop, one `VirtualClock(autojump=True)`: when every task waits, the clock jumps
to the earliest deadline. On it run

- the match (csfd.sim.host.MatchPlay, the same object the real-time host steps): one World
  with physics, the referee, the opponent preset and the statistics, advanced every
  `STEP_PERIOD_S` of virtual time with the control step every control period;
- our four robots, each the same `Daemon` with the same components and control step as a
  `csfd run` daemon (csfd.compose.build_match_daemon): its drivers talk to its simulated
  Pioneer (a PhysicsBody in the shared world) and LMS200 over in-process byte streams
  (memory:// links, the same codecs and clients), its cameras are the percept model of the
  shared world (csfd.sim.percept_camera), and its team node runs on a `MemoryBus` of one
  `MemoryNetwork` with the link's latency, jitter and loss;
- the referee's box (csfd.sim.referee_link.RefereeBox) on a bus of that network: the
  daemons hear the referee's decisions as in real time (STOPPED before the start) and
  drive to their kick-off poses themselves; the world places only the opponents and the
  ball.

Only the clock, the scheduling and the transports differ from real time. Compute time is not
charged to virtual time: a control cycle takes no virtual time however long it computes, so
loop lateness and overruns are zero here, and the speed-up (virtual seconds of the world per
wall second) is what the machine manages.

Everything random comes from the seed: the kick-off toss and the opponents (as in real
time), the team network's latencies, losses and session epochs (the referee's too), the
camera model's noise and the lasers' noise. Nothing reads the wall clock to decide (wall
time is only measured, for the summary and the progress line).

The daemons' status sockets go into a private directory of the match (two fast matches at
once do not collide).
"""

from __future__ import annotations

import asyncio
import contextlib
import contextvars
import dataclasses
import gc
import logging
import math
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from csfd.app import run_until_stopped
from csfd.behaviour.play import team_skills
from csfd.clock import VirtualClock
from csfd.compose import MatchDaemon, build_match_daemon
from csfd.config import DEFAULT_CONFIG_DIR, Config, config_digest, load_team
from csfd.errors import CsfdError
from csfd.sim.host import STEP_PERIOD_S, HostError, MatchPlay, kicks_of
from csfd.sim.launcher import RobotChange, check_changes, commit_of
from csfd.sim.match_config import MatchConfig, Team, load_match_config
from csfd.sim.referee_link import RefereeBox
from csfd.sim.versus import (
    VERSUS_PRESET,
    VersusError,
    mirror_team,
    opponent_goal_at_positive_x,
    world_start,
)

if TYPE_CHECKING:
    from csfd.gamelog.recorder import WorldRecorder
from teamnet.membus import LinkModel, MemoryNetwork

_LOGGER = logging.getLogger(__name__)

# The team's link in a fast match: a loaded field WLAN of 2001 (a few ms, a little loss).
DEFAULT_LINK = LinkModel(latency_s=0.005, jitter_s=0.002, loss=0.01)
# Every daemon has run its first control cycle within this much virtual time, or the match
# does not start (a bound against a daemon that never gets going).
START_TIMEOUT_S = 30.0
# The progress callback is called about this often (wall time: display only).
PROGRESS_PERIOD_S = 0.5

# Which robot a task works for: set in each daemon's context, inherited by its tasks.
_ROBOT: contextvars.ContextVar[str] = contextvars.ContextVar("csfd_fast_robot", default="")


def component_of(task_name: str) -> str:
    """The part of a daemon a task of that name belongs to (for the cost breakdown)."""
    for prefix, component in (
        ("sim-", "device_simulators"), ("pioneer", "drivers"), ("lms200", "drivers"),
        ("p2os-", "drivers"), ("camera-", "camera"), ("teamnet", "teamnet"),
        ("control-loop", "control_cycle"), ("clock-timeout", "timeouts"),
    ):  # fmt: skip
        if task_name.startswith(prefix):
            return component
    return "other"


class _MatchLogContext(logging.Filter):
    """Adds the robot a record came from (or "match") and the match's virtual time."""

    def __init__(self, clock: VirtualClock) -> None:
        super().__init__()
        self.clock = clock

    def filter(self, record: logging.LogRecord) -> bool:
        record.robot = _ROBOT.get() or "match"
        record.virtual_s = self.clock.now_s()
        return True


@contextlib.contextmanager
def match_logging(clock: VirtualClock, level: int = logging.WARNING) -> Iterator[None]:
    """The daemons' log lines on stderr while a fast match plays, each with its robot and
    the virtual time (`alpha 12.3 s WARNING laser blind ...`), unless logging is set up
    already (a test's, a caller's)."""
    root = logging.getLogger()
    if root.handlers:
        yield
        return
    handler = logging.StreamHandler()
    handler.addFilter(_MatchLogContext(clock))
    handler.setFormatter(
        logging.Formatter("%(robot)s %(virtual_s).1f s %(levelname)s %(name)s: %(message)s")
    )
    root.addHandler(handler)
    previous = root.level
    root.setLevel(level)
    try:
        yield
    finally:
        root.removeHandler(handler)
        root.setLevel(previous)


class FastMatchError(CsfdError):
    """The fast match cannot start, or a daemon failed in it."""


@dataclass(frozen=True, slots=True)
class FastOptions:
    config_dir: Path = DEFAULT_CONFIG_DIR
    opponents: str = "zonal"
    duration_s: float = 600.0  # playing time, both halves
    seed: int = 0
    link: LinkModel = DEFAULT_LINK
    # `[behaviour] mode` for every robot (the bench's positioning-only baseline); None: as
    # configured.
    behaviour_mode: str | None = None
    cameras: bool = True  # False: [vision] off for every robot (no percepts)
    # The game logs (docs/logs.md) of every daemon and of the world; None: none kept.
    mcap_dir: Path | None = None
    # Every robot's configuration changed so (csfd bench roles: the ART-style
    # coordination baseline); None: as configured.
    configure: Callable[[Config], Config] | None = None
    # Robots taken off the field and put back at these playing times (csfd bench roles
    # --drop), as `csfd match --take-off/--put-back` does in real time.
    changes: tuple[RobotChange, ...] = ()


@dataclass(slots=True)
class _Watch:
    """What the match learns of one robot as it plays."""

    roles_s: dict[str, float] = field(default_factory=dict)
    cycles_at_kickoff: int = 0


class TaskTimes:
    """Wall time of every step of every task, by (robot, task name): the event loop runs each
    task's steps through `call_soon`, which `TimingLoop` wraps. Tasks of no robot (the world,
    the match) have robot ""."""

    def __init__(self) -> None:
        self.total_s: dict[tuple[str, str], float] = {}

    def timed(self, callback: Callable[..., object], context: contextvars.Context | None) -> Any:
        task = getattr(callback, "__self__", None)
        if not isinstance(task, asyncio.Task):
            return callback
        ctx = context if context is not None else contextvars.copy_context()
        key = (ctx.get(_ROBOT, ""), task.get_name())
        totals = self.total_s

        def run(*args: object) -> None:
            t0 = time.perf_counter()
            try:
                callback(*args)
            finally:
                totals[key] = totals.get(key, 0.0) + time.perf_counter() - t0

        return run


class TimingLoop(asyncio.SelectorEventLoop):
    """The standard event loop, with every task step timed into `times`."""

    def __init__(self) -> None:
        super().__init__()
        self.times = TaskTimes()

    def call_soon(
        self,
        callback: Callable[..., object],
        *args: object,
        context: contextvars.Context | None = None,
    ) -> asyncio.Handle:
        return super().call_soon(self.times.timed(callback, context), *args, context=context)


def _with_behaviour_mode(config: Config, mode: str | None) -> Config:
    behaviour = getattr(config, "behaviour", None)
    if mode is None or behaviour is None:
        return config
    if "mode" not in {f.name for f in dataclasses.fields(behaviour)}:
        raise FastMatchError("this build has no [behaviour] mode (no positioning-only team)")
    return dataclasses.replace(config, behaviour=dataclasses.replace(behaviour, mode=mode))


def _seeded(seed: int, *stream: int) -> int:
    """An integer seed of its own for `stream` (robot, part) drawn from the match's seed."""
    return int(np.random.SeedSequence([seed, *stream]).generate_state(1)[0])


def has_behaviour_mode(config_dir: Path = DEFAULT_CONFIG_DIR) -> bool:
    """Whether the configuration knows `[behaviour] mode` (the positioning-only baseline)."""
    configs = load_team(config_dir)
    behaviour = getattr(next(iter(configs.values())), "behaviour", None)
    return behaviour is not None and "mode" in {f.name for f in dataclasses.fields(behaviour)}


class FastMatch:
    """One fast match (see the module doc). Build it inside a running loop, then `run()`."""

    def __init__(
        self,
        options: FastOptions,
        progress: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self.options = options
        self.progress = progress
        self.stop = asyncio.Event()
        self.clock = VirtualClock(autojump=True)
        try:
            source = load_team(options.config_dir)
            self.match: MatchConfig = load_match_config(options.config_dir)
        except CsfdError as e:
            raise FastMatchError(str(e)) from e
        if not source:
            raise FastMatchError(f"no team members in {options.config_dir}/team.toml")
        self.digest = config_digest({"match": self.match, "team": source})
        self.robots = tuple(source)
        # csfd vs csfd: the other side's daemons, configured from ours (csfd.sim.versus).
        try:
            theirs = mirror_team(source) if options.opponents == VERSUS_PRESET else {}
        except VersusError as e:
            raise FastMatchError(str(e)) from e
        self.their_robots = tuple(theirs)
        # Either side's daemons can be taken off (UsageError before any work).
        self._pending = check_changes(options.changes, self.robots + self.their_robots)
        self.socket_dir = Path(tempfile.mkdtemp(prefix="csfd-fast-"))
        self.network = MemoryNetwork(self.clock, _seeded(options.seed, 0, 0), options.link)
        first = source[self.robots[0]]
        # The referee's box on the team's network, before the robots' buses (the draws from
        # the seed come in a fixed order): our daemons hear it and place themselves.
        referee_bus = self.network.bus(first.teamnet.max_message_bytes)
        self.referee_buses = [referee_bus]
        teams, buses, self_placing = {first.team.name: Team.US}, {}, {Team.US}
        self._networks = dict.fromkeys(self.robots, self.network)
        if theirs:  # the other team on a network of its own, its seed drawn apart from ours
            other = next(iter(theirs.values()))
            network = MemoryNetwork(self.clock, _seeded(options.seed, 0, 1), options.link)
            buses[other.team.name] = network.bus(other.teamnet.max_message_bytes)
            self.referee_buses.append(buses[other.team.name])
            teams[other.team.name] = Team.THEM
            self_placing.add(Team.THEM)
            self._networks |= dict.fromkeys(theirs, network)
        try:
            self.play = MatchPlay(
                self.match, first.field, self.robots, options.opponents, options.duration_s,
                options.seed, self_placing=frozenset(self_placing),
                referee_box=RefereeBox(referee_bus, teams, self.match.kickoff, buses=buses,
                                       mirrored=tuple(buses)),
                # where each daemon's localizer believes it starts, as in real time
                starts=[world_start(c, mirrored=False) for c in source.values()],
                their_robots={n: world_start(c, mirrored=True) for n, c in theirs.items()},
            )  # fmt: skip
        except HostError as e:
            shutil.rmtree(self.socket_dir, ignore_errors=True)
            raise FastMatchError(str(e)) from e
        self.referee_bus = referee_bus
        self.recorder: WorldRecorder | None = None
        if options.mcap_dir is not None:
            from csfd.gamelog.recorder import WorldRecorder

            self.recorder = WorldRecorder(
                options.mcap_dir, source[self.robots[0]].field, self.clock, seed=options.seed,
                config_digest=self.digest, opponents=options.opponents,
                max_bytes=source[self.robots[0]].log.mcap_max_bytes,
            )  # fmt: skip
            self.play.on_control = self.recorder.control
            self.recorder.start()
        self.daemons: dict[str, MatchDaemon] = {}
        everyone = source | theirs  # the other team's indices (seeds) after ours
        self._configs = {
            n: (i, self._private(c, i)) for i, (n, c) in enumerate(everyone.items(), 1)
        }
        # The colour of the world's +x goal: the one our team attacks.
        self._positive_x_goal = first.vision.opponent_goal
        for name in everyone:
            self.daemons[name] = self._build_daemon(name)
        self.robot_changes: list[dict[str, Any]] = []
        self.retired_exit_codes: dict[str, list[int | None]] = {}  # daemons taken off
        self.watch = {r: _Watch() for r in everyone}
        # Called after every step of the match (a test's scripted situation).
        self.on_step: Callable[[MatchPlay], None] | None = None
        self.world_s_wall = 0.0  # in the world's steps (physics, referee, opponents, stats)
        self.wall_s = 0.0
        self.match_wall_s = 0.0
        # This process's CPU time over the same span: what the match cost, however busy the
        # machine (wall time includes the waits for a core).
        self.match_cpu_s = 0.0
        self.world_s_at_kickoff = 0.0
        self.exit_codes: dict[str, int | None] = {}
        self._stages_at_kickoff: dict[str, dict[str, float]] = {}
        self._tasks_at_kickoff: dict[tuple[str, str], float] = {}
        self._frozen = False  # the start-up heap frozen (gc.freeze) while the match plays

    def _private(self, config: Config, index: int) -> Config:
        """The robot's configuration in this match: status socket in the match's directory,
        the laser's noise drawn from the match's seed, the baseline's behaviour mode."""
        o = self.options
        laser = config.laser
        laser = dataclasses.replace(
            laser, sim=dataclasses.replace(laser.sim, seed=_seeded(o.seed, index, 2) % 2**31)
        )
        status = dataclasses.replace(config.status, socket_dir=str(self.socket_dir))
        vision = dataclasses.replace(config.vision, enabled=config.vision.enabled and o.cameras)
        config = dataclasses.replace(config, laser=laser, status=status, vision=vision)
        if o.mcap_dir is not None:
            log = dataclasses.replace(config.log, mcap_dir=str(o.mcap_dir))
            config = dataclasses.replace(config, log=log)
        if o.configure is not None:
            config = o.configure(config)
        return _with_behaviour_mode(config, o.behaviour_mode)

    def _build_daemon(self, name: str) -> MatchDaemon:
        i, config = self._configs[name]
        bus = self._networks[name].bus(config.teamnet.max_message_bytes)
        return build_match_daemon(
            config, self.clock, world=self.play.world, config_dir=self.options.config_dir,
            bus=bus, seed=_seeded(self.options.seed, i, 1),
            opponent_goal_at_positive_x=opponent_goal_at_positive_x(config,
                                                                    self._positive_x_goal),
        )  # fmt: skip

    async def _apply_changes(self, tasks: dict[str, asyncio.Task[int]]) -> None:
        """Take robots off and put them back when their playing time has come, as the
        real-time launcher does: one taken off has its daemon stopped, then is carried off
        the field; one put back is placed at its start pose, then a fresh daemon of it starts
        (its figures in the summary are that daemon's; its game log goes on in a new file)."""
        ref = self.play.referee
        played = 0.0 if ref is None else ref.played_s
        while self._pending and self._pending[0].t_s <= played:
            c = self._pending.pop(0)
            if c.put_back:  # at its start pose, the other side's in its frame
                mirrored = c.robot in self.their_robots
                self.play.put_back(c.robot, world_start(self._configs[c.robot][1], mirrored))
                self.daemons[c.robot] = self._build_daemon(c.robot)
                self.watch[c.robot].cycles_at_kickoff = 0
                self._stages_at_kickoff.pop(c.robot, None)
                tasks[c.robot] = self._start_daemon(c.robot)
            else:
                self.daemons[c.robot].daemon.request_stop()
                (code,) = await asyncio.gather(tasks.pop(c.robot), return_exceptions=True)
                self.retired_exit_codes.setdefault(c.robot, []).append(
                    code if isinstance(code, int) else None
                )
                self.play.take_off(c.robot)
            event = "put_back" if c.put_back else "taken_off"
            self.robot_changes.append({"robot": c.robot, "event": event, "t_s": round(played, 2),
                                       "clock_s": self.clock.now_s()})  # fmt: skip

    def _start_daemon(self, name: str) -> asyncio.Task[int]:
        ctx = contextvars.copy_context()
        ctx.run(_ROBOT.set, name)
        return asyncio.get_running_loop().create_task(
            run_until_stopped(self.daemons[name].daemon), name=f"daemon-{name}", context=ctx
        )

    # -- the match ---------------------------------------------------------------------------

    def _status(self) -> dict[str, Any]:
        roles = {r: d.robot.last.role for r, d in self.daemons.items()}
        return self.play.status() | {"roles": roles, "wall_s": round(self.match_wall_s, 1)}

    async def _wait_ready(self, tasks: Mapping[str, asyncio.Task[int]]) -> None:
        deadline = self.clock.now_s() + START_TIMEOUT_S
        while not all(d.daemon.board.state == "running" for d in self.daemons.values()):
            if dead := [r for r, t in tasks.items() if t.done()]:
                raise FastMatchError(f"daemon {dead[0]} exited at start")
            if self.clock.now_s() >= deadline or self.stop.is_set():
                if self.stop.is_set():
                    return
                raise FastMatchError(f"the daemons did not start within {START_TIMEOUT_S} s")
            self.play.publish_referee(self.clock.now_s())  # STOPPED until the start
            await self.clock.sleep_until(self.clock.now_s() + self.match.control_period_s)

    async def _referee(self, tasks: dict[str, asyncio.Task[int]]) -> None:
        """Advance the match every STEP_PERIOD_S until the final whistle or a stop."""
        clock, play, period = self.clock, self.play, self.match.control_period_s
        t0, cpu0 = time.perf_counter(), time.process_time()
        next_sample = next_progress_wall = 0.0
        self.world_s_at_kickoff = play.world.time_s
        for r, d in self.daemons.items():
            self.watch[r].cycles_at_kickoff = d.robot.counters["cycles"]
        self._stages_at_kickoff = self.stage_s()
        self._tasks_at_kickoff = dict(_task_times())
        # The start-up heap (numpy, numba, scipy, every daemon's configuration, maps and
        # planners) out of the collector's way: a full collection traversed it all, 0.3 s of
        # CPU each (csfd.collector does the same for a daemon of its own process).
        gc.freeze()
        self._frozen = True
        while not play.finished and not self.stop.is_set():
            if dead := [r for r, t in tasks.items() if t.done()]:
                raise FastMatchError(f"daemon {dead[0]} stopped in the match (see the log)")
            now = clock.now_s()
            world_t0 = time.perf_counter()
            play.advance(now)
            self.world_s_wall += time.perf_counter() - world_t0
            if self._pending:
                await self._apply_changes(tasks)
            if self.on_step is not None:
                self.on_step(play)
            if now >= next_sample:
                for r, d in self.daemons.items():
                    role = d.robot.last.role if r in tasks else None  # None: taken off
                    if role is not None:
                        w = self.watch[r].roles_s
                        w[role] = w.get(role, 0.0) + period
                next_sample = max(next_sample + period, now)
            wall = time.perf_counter() - t0
            self.match_wall_s = wall
            if self.progress is not None and wall >= next_progress_wall:
                self.progress(self._status())
                next_progress_wall = wall + PROGRESS_PERIOD_S
            await clock.sleep_until(now + STEP_PERIOD_S)
        self.match_wall_s = time.perf_counter() - t0
        self.match_cpu_s = time.process_time() - cpu0

    async def run(self) -> dict[str, Any]:
        """Play the match to the final whistle (or `stop`); its summary."""
        t0 = time.perf_counter()
        tasks: dict[str, asyncio.Task[int]] = {}
        try:
            for bus in self.referee_buses:
                await bus.open()
            for r in self.daemons:
                tasks[r] = self._start_daemon(r)
            await self._wait_ready(tasks)
            if not self.stop.is_set():
                await self._referee(tasks)
        finally:
            if self._frozen:
                gc.unfreeze()
                self._frozen = False
            self.play.world.halt()
            for d in self.daemons.values():
                d.daemon.request_stop()
            codes = await asyncio.gather(*tasks.values(), return_exceptions=True)
            self.exit_codes = {
                r: c if isinstance(c, int) else None for r, c in zip(tasks, codes, strict=True)
            }
            for bus in self.referee_buses:
                await bus.close()
            shutil.rmtree(self.socket_dir, ignore_errors=True)
            self.wall_s = time.perf_counter() - t0
            if self.recorder is not None:
                self.recorder.summary(self.summary())
                await asyncio.to_thread(self.recorder.close)
        return self.summary()

    # -- the summary -------------------------------------------------------------------------

    def stage_s(self) -> dict[str, dict[str, float]]:
        """Per robot: seconds of wall time in each stage of its control cycle."""
        return {r: dict(d.robot.stages.total_s) for r, d in self.daemons.items()}

    def costs(self) -> dict[str, Any]:
        """Where the wall time of the match went, from the kick-off on, in ms per robot-cycle:
        the control cycle's stages (csfd.robot.StageTimes), the daemons' other tasks by
        component (TimingLoop; `control_cycle_rest` is the control loop's task beyond its
        stages) and the world (physics, referee, opponents, statistics)."""
        cycles = sum(
            d.robot.counters["cycles"] - self.watch[r].cycles_at_kickoff
            for r, d in self.daemons.items()
        )
        if cycles <= 0:
            return {"robot_cycles": 0}
        stages: dict[str, float] = {}
        for r, totals in self.stage_s().items():
            before = self._stages_at_kickoff.get(r, {})
            for stage, t in totals.items():
                stages[stage] = stages.get(stage, 0.0) + t - before.get(stage, 0.0)
        components: dict[str, float] = {}
        for key, t in _task_times().items():
            robot, name = key
            if not robot:
                continue
            c = component_of(name)
            components[c] = components.get(c, 0.0) + t - self._tasks_at_kickoff.get(key, 0.0)
        if "control_cycle" in components:
            components["control_cycle_rest"] = components.pop("control_cycle") - sum(
                stages.values()
            )

        def per_cycle(d: Mapping[str, float]) -> dict[str, float]:
            return {k: round(1000.0 * v / cycles, 4) for k, v in sorted(d.items())}

        return {
            "robot_cycles": cycles,
            "stages_ms": per_cycle(stages),
            "components_ms": per_cycle(components),
            "world_ms": round(1000.0 * self.world_s_wall / cycles, 4),
            "total_ms": round(1000.0 * self.match_wall_s / cycles, 4),
        }

    def summary(self) -> dict[str, Any]:
        world = self.play.summary(self.match_wall_s) | {"kicks": kicks_of(
            {r: d.pioneer for r, d in self.daemons.items()}
        )}  # fmt: skip
        distance = world["distance_m"]
        times = _task_times()
        match_wall_s = self.match_wall_s

        def robot(r: str) -> dict[str, Any]:
            d, w = self.daemons[r], self.watch[r]
            figures = d.daemon.stats.figures()
            p99 = figures.lateness_p99_since_start_s
            before = self._stages_at_kickoff.get(r, {})
            own_s = sum(
                t - self._tasks_at_kickoff.get(key, 0.0) for key, t in times.items() if key[0] == r
            )
            return {
                "loop_p99_ms": None if math.isnan(p99) else round(1000.0 * p99, 2),
                "overruns": figures.overruns,
                "skipped_ticks": figures.skipped_ticks,
                "distance_m": distance.get(r),
                "roles_s": {k: round(v, 1) for k, v in w.roles_s.items()},
                # The share of the match's wall time spent in this robot's tasks.
                "cpu_share": round(own_s / match_wall_s, 3) if times and match_wall_s else None,
                "control_ms_per_cycle": round(
                    1000.0
                    * sum(v - before.get(k, 0.0) for k, v in d.robot.stages.total_s.items())
                    / max(d.robot.counters["cycles"] - w.cycles_at_kickoff, 1),
                    3,
                ),  # fmt: skip
                "cycles": d.robot.counters["cycles"] - w.cycles_at_kickoff,
                "exit_code": self.exit_codes.get(r),
            }

        world_s = self.play.world.time_s - self.world_s_at_kickoff
        return {
            "mode": "fast",
            "duration_s": world["duration_s"],
            "world_s": round(world_s, 2),
            "wall_s": round(self.wall_s, 2),
            "match_wall_s": round(match_wall_s, 2),
            "speedup": round(world_s / match_wall_s, 2) if match_wall_s > 0 else None,
            "match_cpu_s": round(self.match_cpu_s, 2),
            # World seconds per CPU second of this process: the speed-up on a core of its own.
            "cpu_speedup": round(world_s / self.match_cpu_s, 2) if self.match_cpu_s > 0 else None,
            "finished": self.play.finished,
            # SIGINT/SIGTERM ended it early (a bench of several matches stops with it).
            "stopped": self.stop.is_set(),
            "opponents": self.options.opponents,
            "score": world["score"],
            "goals": world["goals"],
            "possession_share": world["possession_share"],
            "shots": world["shots"],
            "shots_on_target": world["shots_on_target"],
            "saves_share": world["saves_share"],
            "still_keeper_saves_share": world["still_keeper_saves_share"],
            "far_shots_on_target": world["far_shots_on_target"],
            "skills": team_skills(self.daemons[r].robot.skills.as_dict() for r in self.robots),
            "robots": {r: robot(r) for r in self.robots},
            **(
                {"opponent_robots": {r: robot(r) for r in self.their_robots}}
                if self.their_robots
                else {}
            ),  # fmt: skip
            # The share of the match's wall time spent stepping the world.
            "world_cpu_share": round(self.world_s_wall / match_wall_s, 3) if match_wall_s else None,
            "ball_distance_m": world["ball_distance_m"],
            "opponent_distance_m": {k: v for k, v in distance.items() if k not in self.robots},
            "kicks": world["kicks"],
            "costs": self.costs(),
            "robot_changes": self.robot_changes,
            "link": dataclasses.asdict(self.options.link),
            "behaviour_mode": self.options.behaviour_mode,
            "commit": commit_of(),
            "seed": self.options.seed,
            "config_digest": self.digest,
            "load_avg": [round(x, 2) for x in os.getloadavg()],
            "out_dir": None if self.options.mcap_dir is None else str(self.options.mcap_dir.parent),
        }


def _task_times() -> dict[tuple[str, str], float]:
    loop = asyncio.get_running_loop()
    return loop.times.total_s if isinstance(loop, TimingLoop) else {}


def fast_loop() -> TimingLoop:
    return TimingLoop()


async def play_fast(
    options: FastOptions,
    progress: Callable[[dict[str, Any]], None] | None = None,
    on_step: Callable[[MatchPlay], None] | None = None,
) -> dict[str, Any]:
    """Play one fast match; its summary. SIGINT/SIGTERM end it early with its summary.
    `on_step`: see `FastMatch.on_step`."""
    match = FastMatch(options, progress)
    match.on_step = on_step
    loop = asyncio.get_running_loop()
    stops = (signal.SIGINT, signal.SIGTERM)
    for sig in stops:
        loop.add_signal_handler(sig, match.stop.set)
    try:
        with match_logging(match.clock):
            return await match.run()
    finally:
        for sig in stops:
            with contextlib.suppress(ValueError, RuntimeError):
                loop.remove_signal_handler(sig)


def run_fast(
    options: FastOptions, progress: Callable[[dict[str, Any]], None] | None = None
) -> dict[str, Any]:
    """Play one fast match on a timing event loop of its own (the cost breakdown needs it):
    its summary."""
    loop = fast_loop()
    try:
        return loop.run_until_complete(play_fast(options, progress))
    finally:
        loop.run_until_complete(loop.shutdown_asyncgens())
        loop.close()
