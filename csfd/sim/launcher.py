"""`csfd match`: the world host and our four daemons as processes, in real time.

    summary = asyncio.run(run_match_processes(MatchOptions(config_dir=ETC, duration_s=20.0)))

It makes a private configuration directory for the match (a copy of the given one with each
robot's `[pioneer] port` and `[laser] port` on the world's ptys, its own status sockets and
its own loopback ports for the team mesh, so that two matches on one machine do not collide),
starts the world host (csfd.sim.host), then one `csfd run` daemon per robot in hardware mode,
waits until every daemon answers on its status socket, and starts the match. Every process
is in its own process group and is reaped on every path: the final whistle, Ctrl-C (SIGINT,
SIGTERM), the world dying (one error line), an error of ours.

Each camera's source is `truth:SOCKET`: the daemon renders the shared world from the world
host's ground-truth stream (csfd.sim.truth); `cameras=False` switches them off instead.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from csfd.behaviour.play import team_skills
from csfd.config import DEFAULT_CONFIG_DIR, Config, config_digest, load_team, robot_file
from csfd.errors import CsfdError, UsageError
from csfd.runinfo import SEED_ENV, commit
from csfd.sim.host import PUT_BACK, START_LINE, TAKE_OFF
from csfd.sim.match_config import load_match_config
from csfd.sim.referee_link import robot_endpoints
from csfd.status import request_status, socket_path

_LOGGER = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[2]
# The world host starts (imports numpy and pymunk, opens the ptys) within this bound.
WORLD_START_TIMEOUT_S = 120.0
# Every daemon answers on its status socket within this bound (four start-ups on a loaded
# 2-core machine have taken over a minute together). A bound against hangs.
DAEMON_START_TIMEOUT_S = 300.0
# A status request to a daemon.
STATUS_TIMEOUT_S = 1.0
# How often the launcher reads the daemons' status (roles, loop figures).
POLL_PERIOD_S = 1.0
# A daemon stops within 1 s of SIGTERM, the world within 2 s of the end of its stdin; past
# this bound a process group is killed.
STOP_TIMEOUT_S = 10.0


class MatchError(CsfdError):
    """The match cannot start or the world died."""


@dataclass(frozen=True, slots=True)
class MatchOptions:
    config_dir: Path = DEFAULT_CONFIG_DIR
    opponents: str = "zonal"
    duration_s: float = 600.0
    seed: int = 0
    out_dir: Path | None = None  # logs, the private config; a temporary directory if None
    cameras: bool = True  # the cameras render the shared world's ground truth; False: off
    view_port: int | None = None  # `csfd view` beside the match on this port; None: none
    # Robots taken off the field and put back mid-match (their daemons stopped, restarted).
    changes: tuple[RobotChange, ...] = ()


@dataclass(frozen=True, slots=True)
class RobotChange:
    """`csfd match --take-off NAME@T_S` / `--put-back NAME@T_S`: at playing time `t_s`."""

    robot: str
    t_s: float
    put_back: bool  # False: taken off

    @classmethod
    def parse(cls, spec: str, *, put_back: bool) -> RobotChange:
        """NAME@T_S, e.g. alpha@30; UsageError naming what is wrong."""
        name, sep, t = spec.partition("@")
        try:
            t_s = float(t)
        except ValueError:
            t_s = math.nan
        if not sep or not name or not (math.isfinite(t_s) and t_s >= 0.0):
            raise UsageError(f"{spec!r}: expected NAME@SECONDS of play, e.g. alpha@30")
        return cls(name, t_s, put_back)


@dataclass(slots=True)
class _RobotWatch:
    """What the launcher learns of one daemon from its status socket."""

    role: str | None = None
    roles_s: dict[str, float] = field(default_factory=dict)
    loop: dict[str, Any] = field(default_factory=dict)
    answered: bool = False
    skills: dict[str, Any] = field(default_factory=dict)  # its skills' starts and seconds
    kernels: dict[str, Any] = field(default_factory=dict)  # its warm-up (csfd.warmup)


def free_tcp_ports(n: int) -> list[int]:
    """n loopback TCP ports that were free a moment ago."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def referee_endpoint(configs: Mapping[str, Config]) -> str:
    """A free loopback endpoint for the referee's session, of the robots' protocol (tls/)."""
    listen = next((e for c in configs.values() for e in c.teamnet.listen), "tcp/")
    return f"{listen.split('/', 1)[0]}/127.0.0.1:{free_tcp_ports(1)[0]}"


def check_changes(changes: Sequence[RobotChange], robots: Sequence[str]) -> list[RobotChange]:
    """The changes in time order; UsageError for an unknown robot, or one put back that is
    not off the field (or taken off twice)."""
    ordered = sorted(changes, key=lambda c: c.t_s)
    off: set[str] = set()
    for c in ordered:
        if c.robot not in robots:
            raise UsageError(f"{c.robot!r} is not one of the team's robots {list(robots)}")
        if c.put_back != (c.robot in off):
            what = "put back while on the field" if c.put_back else "taken off twice"
            raise UsageError(f"{c.robot} {what} (at {c.t_s:g} s)")
        (off.discard if c.put_back else off.add)(c.robot)
    return ordered


def set_toml_key(text: str, section: str, key: str, value: object) -> str:
    """`text` (a TOML file) with `key` of `[section]` set to `value` (a string, number or
    bool): the key's line replaced, or added under the section's header, or the section
    appended. Enough for our flat files (no inline or dotted tables for that section)."""
    line = f"{key} = {json.dumps(value)}"
    lines = text.splitlines()
    current = None
    for i, raw in enumerate(lines):
        stripped = raw.strip()
        if stripped.startswith("["):
            current = stripped.strip("[] ")
        elif current == section and re.match(rf"{re.escape(key)}\s*=", stripped):
            lines[i] = line
            return "\n".join(lines) + "\n"
    for i, raw in enumerate(lines):
        if raw.strip() == f"[{section}]":
            lines.insert(i + 1, line)
            return "\n".join(lines) + "\n"
    return "\n".join([*lines, "", f"[{section}]", line]) + "\n"


def private_config(source: Path, target: Path, run_dir: Path, *, cameras: bool) -> Path:
    """A copy of `source` for one match: status sockets under `run_dir`, the team mesh on
    free loopback ports, the cameras off unless `cameras`. Device ports (and the cameras'
    ground-truth source) are set by `set_endpoints`."""
    etc = target / "etc"
    if etc.exists():
        raise UsageError(f"{target.parent} already holds a match (its {etc}): choose another --out")
    shutil.copytree(source, etc)
    robot_files = sorted((etc / "robots").glob("*.toml"))
    texts = {p: p.read_text() for p in robot_files}
    shipped = sorted({m for t in texts.values() for m in re.findall(r"127\.0\.0\.1:(\d+)", t)})
    fresh = dict(zip(shipped, map(str, free_tcp_ports(len(shipped))), strict=True))
    for p, text in texts.items():
        p.write_text(re.sub(r"127\.0\.0\.1:(\d+)", lambda m: f"127.0.0.1:{fresh[m[1]]}", text))
    team = etc / "team.toml"
    text = set_toml_key(team.read_text(), "status", "socket_dir", str(run_dir))  # our own
    if not cameras:
        text = set_toml_key(text, "vision", "enabled", False)
    team.write_text(text)
    return etc


def set_endpoints(
    etc: Path,
    endpoints: dict[str, dict[str, str]],
    truth: str | None = None,
    cameras: dict[str, tuple[str, ...]] | None = None,
) -> None:
    """Each robot's `[pioneer] port` and `[laser] port` on the world's devices, and with
    `truth`, each of its `cameras` (robot -> camera names) on the ground-truth stream."""
    for robot, ports in endpoints.items():
        path = robot_file(etc, robot)
        text = set_toml_key(path.read_text(), "pioneer", "port", ports["pioneer"])
        text = set_toml_key(text, "laser", "port", ports["laser"])
        if truth is not None and cameras is not None:
            for camera in cameras.get(robot, ()):
                text = set_toml_key(text, f"vision.cameras.{camera}", "source", f"truth:{truth}")
        path.write_text(text)


def commit_of() -> str:
    """The checkout's commit (12 hex digits, "+dirty" with uncommitted changes), or
    "unknown": csfd.runinfo's, the one every log and --json output quotes."""
    return commit()


def cpu_share(pid: int) -> float | None:
    """The CPU time process `pid` (all its threads) has used over its lifetime, as a share of
    one core; None when it is gone or /proc cannot say."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rpartition(") ")[2].split()
        uptime_s = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    tick = os.sysconf("SC_CLK_TCK")
    # Fields after "(comm) ": state is [0], utime [11], stime [12], starttime [19].
    cpu_s = (int(stat[11]) + int(stat[12])) / tick
    alive_s = uptime_s - int(stat[19]) / tick
    return round(cpu_s / alive_s, 3) if alive_s > 0 else None


async def _stop_group(proc: asyncio.subprocess.Process, name: str) -> None:
    """SIGTERM to `proc`'s process group, SIGKILL past STOP_TIMEOUT_S; reaped either way."""
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
    try:
        async with asyncio.timeout(STOP_TIMEOUT_S):
            await proc.wait()
    except TimeoutError:
        _LOGGER.error("%s did not stop within %.0f s: killed", name, STOP_TIMEOUT_S)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # whatever it left behind in its group
    await proc.wait()


class MatchRun:
    """One match's processes (see the module doc)."""

    def __init__(self, options: MatchOptions, progress: TextIO | None = None) -> None:
        self.options = options
        self.progress = progress  # a terminal for the live status line, or None
        self.source_configs = load_team(options.config_dir)
        self.robots = tuple(self.source_configs)
        self._pending = check_changes(options.changes, self.robots)
        self.changes_done: list[dict[str, Any]] = []
        # The roles held, each time they change (polled once a second): who covered for whom.
        self.role_changes: list[dict[str, Any]] = []
        self.digest = config_digest(
            {"match": load_match_config(options.config_dir), "team": self.source_configs}
        )
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        if options.out_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="csfd-match-")
            out = Path(self._tmp.name)
        else:
            out = options.out_dir
            out.mkdir(parents=True, exist_ok=True)
        self.out = out
        # The game logs (docs/logs.md) of every daemon and the world, kept with --out only.
        self.mcap_dir = None if options.out_dir is None else out / "mcap"
        # Short paths: a Unix socket's path has at most 107 bytes.
        self.run_dir = Path(tempfile.mkdtemp(prefix="csfd-match-run-"))
        try:
            self.etc = private_config(
                options.config_dir, out / "match", self.run_dir, cameras=options.cameras
            )
            if self.mcap_dir is not None:
                team = self.etc / "team.toml"
                team.write_text(set_toml_key(team.read_text(), "log", "mcap_dir",
                                             str(self.mcap_dir.resolve())))  # fmt: skip
        except BaseException:
            shutil.rmtree(self.run_dir, ignore_errors=True)
            self.close()
            raise
        self.world: asyncio.subprocess.Process | None = None
        self.daemons: dict[str, asyncio.subprocess.Process] = {}
        self.view: asyncio.subprocess.Process | None = None
        # The view hears the referee on a link of its own: zenoh peers do not forward.
        self.referee_endpoint = None if options.view_port is None else referee_endpoint(
            self.source_configs)  # fmt: skip
        self.watch = {r: _RobotWatch() for r in self.robots}
        self.world_status: dict[str, Any] = {}
        self.world_summary: dict[str, Any] | None = None
        self.world_lines: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        self._world_reader: asyncio.Future[None] | None = None
        self.stop = asyncio.Event()
        self.cpu: dict[str, float | None] = {}  # the daemons' CPU shares at the end
        self.world_cpu: float | None = None

    # -- processes ---------------------------------------------------------------------------

    async def _start_world(self) -> dict[str, Any]:
        o = self.options
        log = (self.out / "world.log").open("wb")
        self.world = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "csfd.sim.host", "--config-dir", str(self.etc),
            "--robots", ",".join(self.robots), "--link-dir", str(self.run_dir / "dev"),
            "--opponents", o.opponents, "--duration", str(o.duration_s), "--seed", str(o.seed),
            *(() if self.mcap_dir is None else ("--mcap-dir", str(self.mcap_dir))),
            *(() if self.referee_endpoint is None else ("--referee-listen", self.referee_endpoint)),
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE, stderr=log,
            cwd=REPO, process_group=0,
        )  # fmt: skip
        log.close()
        self._world_reader = asyncio.ensure_future(self._read_world())
        try:
            async with asyncio.timeout(WORLD_START_TIMEOUT_S):
                while True:
                    record = await self.world_lines.get()
                    if "endpoints" in record:
                        return record
                    if "eof" in record:
                        raise MatchError(f"the world host died at start ({self._world_tail()})")
        except TimeoutError:
            raise MatchError(
                f"the world host gave no endpoints within {WORLD_START_TIMEOUT_S} s"
            ) from None

    def _have_summary(self) -> bool:
        return self.world_summary is not None

    def _reader_done(self) -> bool:
        return self._world_reader is not None and self._world_reader.done()

    def _world_tail(self) -> str:
        lines = (self.out / "world.log").read_text(errors="replace").strip().splitlines()
        return lines[-1] if lines else "no output"

    async def _read_world(self) -> None:
        assert self.world is not None
        assert self.world.stdout is not None
        while line := await self.world.stdout.readline():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if "status" in record:
                self.world_status = record["status"]
            elif "summary" in record:
                self.world_summary = record["summary"]
            await self.world_lines.put(record)
        await self.world_lines.put({"eof": True})

    async def _start_daemons(self) -> None:
        for robot in self.robots:
            await self._start_daemon(robot)

    async def _start_daemon(self, robot: str, append: bool = False) -> None:
        """`csfd run` for `robot` in hardware mode on the world's devices (`append`: a
        restart after the robot was put back, its log goes on)."""
        log = (self.out / f"{robot}.log").open("ab" if append else "wb")
        self.daemons[robot] = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "csfd", "run", "--robot", robot,
            "--config-dir", str(self.etc),
            stdin=asyncio.subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            cwd=REPO, process_group=0, env=os.environ | {SEED_ENV: str(self.options.seed)},
        )  # fmt: skip
        log.close()

    async def _start_view(self, truth: str) -> None:
        """`csfd view` on the match's team and ground truth (docs/view.md), if asked for."""
        port = self.options.view_port
        if port is None:
            return
        log = (self.out / "view.log").open("wb")
        links = (*robot_endpoints(load_team(self.etc)), *filter(None, [self.referee_endpoint]))
        self.view = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "csfd", "view", "--config-dir", str(self.etc),
            "--port", str(port), "--truth", truth, "--no-multicast",
            *(a for ep in links for a in ("--connect", ep)),
            stdin=asyncio.subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            cwd=REPO, process_group=0,
        )  # fmt: skip
        log.close()
        if self.progress is not None:
            self.progress.write(f"view: ws://127.0.0.1:{port} (log: {self.out / 'view.log'})\n")

    async def _poll(self, robot: str, dt_s: float) -> None:
        config = self.source_configs[robot]
        path = socket_path(str(self.run_dir), config.robot.name)
        try:
            snap = await request_status(path, STATUS_TIMEOUT_S)
        except CsfdError:
            return
        w = self.watch[robot]
        w.answered = True
        w.loop = dict(snap.get("loop", {}))
        w.role = (snap.get("control") or {}).get("role")
        w.skills = dict((snap.get("control") or {}).get("skills") or {})
        w.kernels = dict(snap.get("kernels") or {})
        if w.role is not None and dt_s > 0:
            w.roles_s[w.role] = w.roles_s.get(w.role, 0.0) + dt_s

    async def _poll_all(self, dt_s: float) -> None:
        await asyncio.gather(*(self._poll(r, dt_s) for r in self.robots))

    def _dead_daemons(self) -> list[str]:
        return [r for r, p in self.daemons.items() if p.returncode is not None]

    async def _wait_daemons_ready(self) -> None:
        try:
            async with asyncio.timeout(DAEMON_START_TIMEOUT_S):
                while not all(w.answered for w in self.watch.values()):
                    if dead := self._dead_daemons():
                        raise MatchError(f"daemon {dead[0]} exited at start (see its log)")
                    if self.world is not None and self.world.returncode is not None:
                        raise MatchError(f"the world host died ({self._world_tail()})")
                    if self.stop.is_set():
                        return
                    await self._poll_all(0.0)
                    await asyncio.sleep(0.2)  # polling interval (the wait is bounded above)
        except TimeoutError:
            late = [r for r, w in self.watch.items() if not w.answered]
            raise MatchError(
                f"no status from {', '.join(late)} within {DAEMON_START_TIMEOUT_S} s"
            ) from None

    def _show(self) -> None:
        if self.progress is None:
            return
        s = self.world_status
        score = s.get("score", {})
        roles = " ".join(f"{r}:{self.watch[r].role or '-'}" for r in self.robots)
        phase = s.get("referee", s.get("phase", "?"))  # what our robots hear
        line = (
            f"{phase:>15} half {s.get('half', 0)} {s.get('played_s', 0.0):6.1f} s"
            f"  us {score.get('us', 0)} - {score.get('them', 0)} them  {roles}"
        )
        self.progress.write("\r\x1b[2K" + line)
        self.progress.flush()

    async def _play(self) -> bool:
        """Until the final whistle (True) or a stop request (False); MatchError if the world
        dies."""
        assert self.world is not None
        assert self.world.stdin is not None
        self.world.stdin.write(f"{START_LINE}\n".encode())
        await self.world.stdin.drain()
        last = time.monotonic()
        while not self.stop.is_set():
            if self._have_summary():
                return True
            if self.world.returncode is not None or self._reader_done():
                await self.world.wait()
                if self._have_summary():  # the final whistle, read as the world exited
                    return True
                raise MatchError(
                    f"the world host died (exit {self.world.returncode}: {self._world_tail()})"
                )
            now = time.monotonic()
            await self._poll_all(now - last)
            last = now
            await self._apply_changes()
            self._note_roles()
            self._show()
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(POLL_PERIOD_S):
                    await self.stop.wait()
        return False

    def _note_roles(self) -> None:
        roles = {r: self.watch[r].role for r in self.robots}
        if not self.role_changes or self.role_changes[-1]["roles"] != roles:
            played = float(self.world_status.get("played_s", 0.0))
            self.role_changes.append({"t_s": played, "roles": roles})

    async def _apply_changes(self) -> None:
        """Take robots off and put them back when their playing time has come: a robot taken
        off has its daemon stopped, then is carried off the field by the world; one put back
        is placed by the world, then its daemon starts again (and listens to its team before
        it claims a role, csfd.team)."""
        assert self.world is not None
        assert self.world.stdin is not None
        played = float(self.world_status.get("played_s", 0.0))
        while self._pending and self._pending[0].t_s <= played:
            c = self._pending.pop(0)
            if c.put_back:
                self.world.stdin.write(f"{PUT_BACK} {c.robot}\n".encode())
                await self.world.stdin.drain()
                await self._start_daemon(c.robot, append=True)
            else:
                await _stop_group(self.daemons[c.robot], f"daemon {c.robot}")
                self.world.stdin.write(f"{TAKE_OFF} {c.robot}\n".encode())
                await self.world.stdin.drain()
                self.watch[c.robot].role = None
            event = "put_back" if c.put_back else "taken_off"
            self.changes_done.append({"robot": c.robot, "event": event, "t_s": played})
            _LOGGER.info("%s %s at %.1f s of play", c.robot, event.replace("_", " "), played)

    async def _end_world(self) -> None:
        """Close the world's stdin (it stops and prints its summary), then reap it."""
        world = self.world
        if world is None:
            return
        if world.stdin is not None and not world.stdin.is_closing():
            world.stdin.close()
        try:
            async with asyncio.timeout(STOP_TIMEOUT_S):
                await world.wait()
                if self._world_reader is not None:
                    await self._world_reader
        except TimeoutError:
            pass
        await _stop_group(world, "the world host")

    async def run(self) -> dict[str, Any]:
        """Play the match; its summary. Every process is reaped when this returns or raises."""
        t0 = time.monotonic()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, self.stop.set)
        finished = False
        try:
            started = await self._start_world()
            cameras = {r: tuple(c.vision.cameras) for r, c in self.source_configs.items()}
            truth = started["truth"] if self.options.cameras else None
            set_endpoints(self.etc, started["endpoints"], truth, cameras)
            await self._start_view(started["truth"])
            if not self.stop.is_set():  # Ctrl-C while the world started: no daemons
                await self._start_daemons()
                await self._wait_daemons_ready()
            if not self.stop.is_set():
                finished = await self._play()
            await self._poll_all(0.0)  # the daemons' last figures
            self.cpu = {r: cpu_share(p.pid) for r, p in self.daemons.items()}
            self.world_cpu = None if self.world is None else cpu_share(self.world.pid)
        finally:
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
            await asyncio.gather(
                *(_stop_group(p, f"daemon {r}") for r, p in self.daemons.items()),
                *([_stop_group(self.view, "the view")] if self.view is not None else []),
                return_exceptions=True,
            )
            await self._end_world()
            if self.progress is not None:
                self.progress.write("\n")
            shutil.rmtree(self.run_dir, ignore_errors=True)
        return self._summary(finished, time.monotonic() - t0)

    def _summary(self, finished: bool, wall_s: float) -> dict[str, Any]:
        world = self.world_summary or {}
        distance = world.get("distance_m", {})

        def robot(r: str) -> dict[str, Any]:
            w = self.watch[r]
            # Over the whole match (the status' window is the last minute only).
            p99 = w.loop.get("lateness_p99_since_start_s", w.loop.get("lateness_p99_s"))
            return {
                "loop_p99_ms": None if p99 is None else round(1000.0 * p99, 2),
                "overruns": w.loop.get("overruns"),
                "skipped_ticks": w.loop.get("skipped_ticks"),
                "distance_m": distance.get(r),
                "roles_s": {k: round(v, 1) for k, v in w.roles_s.items()},
                "cpu_share": self.cpu.get(r),
                "warm_up_s": w.kernels.get("warm_up_s"),
                "compiled_after_warm_up": w.kernels.get("compiled_after_warm_up"),
                "exit_code": self.daemons[r].returncode if r in self.daemons else None,
            }

        return {
            "duration_s": world.get("duration_s", 0.0),
            "wall_s": round(wall_s, 2),
            "match_wall_s": world.get("wall_s"),
            "speedup": world.get("speedup"),
            "finished": finished,
            "opponents": self.options.opponents,
            "score": world.get("score", {"us": 0, "them": 0}),
            "goals": world.get("goals", []),
            "possession_share": world.get("possession_share", 0.0),
            "shots": world.get("shots", {"us": 0, "them": 0}),
            "shots_on_target": world.get("shots_on_target", {"us": 0, "them": 0}),
            "saves_share": world.get("saves_share"),
            "still_keeper_saves_share": world.get("still_keeper_saves_share"),
            "far_shots_on_target": world.get("far_shots_on_target", 0),
            "skills": team_skills(w.skills for w in self.watch.values()),
            "robots": {r: robot(r) for r in self.robots},
            "world_cpu_share": self.world_cpu,
            "ball_distance_m": world.get("ball_distance_m", 0.0),
            "opponent_distance_m": {k: v for k, v in distance.items() if k not in self.watch},
            "kicks": world.get("kicks", {}),
            "robot_changes": list(self.changes_done),
            "role_changes": list(self.role_changes),
            "commit": commit_of(),
            "seed": self.options.seed,
            "config_digest": self.digest,
            "load_avg": [round(x, 2) for x in os.getloadavg()],
            "out_dir": None if self._tmp is not None else str(self.out),
        }

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()


async def run_match_processes(
    options: MatchOptions, progress: TextIO | None = None
) -> dict[str, Any]:
    """Play one real-time match of our daemons in the shared world; its summary."""
    match = MatchRun(options, progress)
    try:
        return await match.run()
    finally:
        match.close()
