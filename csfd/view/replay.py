"""`csfd view --replay`: a match's MCAP game logs (docs/logs.md) played back through the
view's server, in real time or at `rate` times it.

Every file under the directory (each robot's `<robot>-NNN.mcap`, rotated ones included, and
the world's `world-NNN.mcap`), or the one file, is read with the `mcap` reader in log-time
order, and the files are merged by log time. Every logged channel goes out as it is (its
topic, schema and encoding: `/robot/<r>/...`, `/world/...`, `/field`), and the view's own
`/field/scene` is built from the records as the live view builds it from teamnet (the same
csfd.view.scene): each robot's `world_model` (pose with covariance, its ball), `role`
(role, skill), `plan` (target, planned path), and the world's `truth` and `status` (the
scoreboard). So the layout of the
live view shows a replay too.

A file that ends early (a crash: no summary) is read as far as it goes; one line says so.
After the last message the server stays up (the app keeps the scene) until stopped.
"""

from __future__ import annotations

import asyncio
import heapq
import json
import logging
import time
from collections.abc import Awaitable, Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import foxglove
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Schema as McapSchema

from csfd.config import build_section, load_layers
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Pose2D
from csfd.view.errors import ViewError
from csfd.view.scene import (
    RobotRecord,
    Scene,
    TruthBody,
    TruthRecord,
    gone,
    match_line,
    scene,
)
from csfd.view.server import ChannelSpec
from csfd.view.state import covariance_of, frame_of

_LOGGER = logging.getLogger(__name__)

SUFFIX: Final = ".mcap"
# The scene is rebuilt this often (log time), the field with it this often.
SCENE_PERIOD_NS: Final = 100_000_000
FIELD_PERIOD_NS: Final = 1_000_000_000
# A robot whose last world model is older than this (log time) is not shown.
STALE_NS: Final = 1_000_000_000
# A gap in the logs longer than this is skipped at once (no scene every 0.1 s through it).
GAP_NS: Final = 1_000_000_000
JSON_ENCODING: Final = "json"
# The world's records the scene uses (docs/logs.md).
TRUTH_TOPIC: Final = "/world/truth"
MATCH_TOPIC: Final = "/world/status"


@dataclass(frozen=True, slots=True)
class Logged:
    """One message of a log file, with its channel's declaration."""

    log_time_ns: int
    topic: str
    schema: foxglove.Schema | None
    message_encoding: str
    data: bytes


def log_files(path: Path) -> list[Path]:
    """The MCAP files of `path` (a file, or every *.mcap under a directory), sorted."""
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise ViewError(f"--replay {path}: no such file or directory")
    files = sorted(p for p in path.rglob(f"*{SUFFIX}") if p.is_file())
    if not files:
        raise ViewError(f"--replay {path}: no {SUFFIX} files in it")
    return files


def _foxglove_schema(schema: McapSchema | None) -> foxglove.Schema | None:
    if schema is None:
        return None
    return foxglove.Schema(name=schema.name, encoding=schema.encoding, data=bytes(schema.data))


def file_messages(path: Path) -> Iterator[Logged]:
    """The messages of one file in log-time order; a damaged file as far as it reads."""
    schemas: dict[int, foxglove.Schema | None] = {}
    try:
        with path.open("rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                if schema is None:
                    fg_schema = None
                elif schema.id not in schemas:
                    fg_schema = schemas[schema.id] = _foxglove_schema(schema)
                else:
                    fg_schema = schemas[schema.id]
                yield Logged(message.log_time, channel.topic, fg_schema,
                             channel.message_encoding, bytes(message.data))  # fmt: skip
    except (McapError, OSError, ValueError, EOFError, KeyError, AssertionError) as e:
        _LOGGER.warning("replay: %s read as far as it goes (%s: %s)", path, type(e).__name__, e)


def declared_channels(files: list[Path]) -> tuple[ChannelSpec, ...]:
    """The channels in the summaries of `files` (the first declaration of a topic), to be
    made before the server serves (csfd.view.server.ViewServer says why). A file without a
    summary (cut short) declares none: its channels are made as the replay meets them."""
    specs: dict[str, ChannelSpec] = {}
    for path in files:
        try:
            with path.open("rb") as f:
                summary = make_reader(f).get_summary()
        except (McapError, OSError, ValueError, EOFError, KeyError, AssertionError):
            continue  # read as far as it goes when played
        if summary is None:
            continue
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            unsendable = schema is None and channel.message_encoding != JSON_ENCODING
            if channel.topic in specs or unsendable:
                continue
            specs[channel.topic] = ChannelSpec(
                channel.topic, _foxglove_schema(schema), channel.message_encoding
            )
    return tuple(specs.values())


def merged(files: list[Path]) -> Iterator[Logged]:
    """Every message of `files` in log-time order (each file's own order kept on ties)."""
    return heapq.merge(*(file_messages(p) for p in files), key=lambda m: m.log_time_ns)


def replay_field(path: Path, config_dir: Path) -> tuple[FieldGeometry, str]:
    """The field of the match: from its private configuration (`csfd match --out DIR`
    keeps it in DIR/match/etc), else from `config_dir`."""
    match_dir = path if path.is_dir() else path.parent
    candidates = [match_dir / "match" / "etc", match_dir.parent / "match" / "etc"]
    etc = next((c for c in candidates if (c / "defaults.toml").is_file()), None)
    etc = etc or config_dir
    merged_cfg, origin = load_layers(etc, None)
    file = origin.get("field.length_m", str(etc / "defaults.toml"))
    geometry: FieldGeometry = build_section(FieldGeometry, merged_cfg.get("field", {}), file)
    return geometry, str(merged_cfg.get("vision", {}).get("opponent_goal", "yellow"))


# -- the scene from the logged records -------------------------------------------------------


def _pose(d: Any) -> Pose2D | None:
    if not isinstance(d, Mapping) or "x_m" not in d:
        return None
    return Pose2D(float(d["x_m"]), float(d["y_m"]), float(d.get("theta_rad", 0.0)))


@dataclass(slots=True)
class _Robot:
    world_model: dict[str, Any] | None = None
    world_model_ns: int = 0
    role: dict[str, Any] | None = None
    plan: dict[str, Any] | None = None


class ReplayState:
    """The latest records of each robot and of the world, by log time."""

    def __init__(self, radius_m: float) -> None:
        self.robots: dict[str, _Robot] = {}
        self.truth: dict[str, Any] | None = None
        self.truth_ns = 0
        self.match: dict[str, Any] | None = None  # the world's last status line
        self._radius_m = radius_m

    def take(self, m: Logged) -> None:
        """Keep `m` if it is a record the scene is built from."""
        parts = m.topic.split("/")
        is_robot = len(parts) == 4 and parts[1] == "robot"
        world = m.topic in (TRUTH_TOPIC, MATCH_TOPIC)
        if m.message_encoding != JSON_ENCODING or not (is_robot or world):
            return
        try:
            record = json.loads(m.data)
        except ValueError:
            return
        if not isinstance(record, dict):
            return
        if m.topic == MATCH_TOPIC:
            self.match = record
            return
        if not is_robot:
            self.truth, self.truth_ns = record, m.log_time_ns
            return
        robot = self.robots.setdefault(parts[2], _Robot())
        if parts[3] == "world_model":
            robot.world_model, robot.world_model_ns = record, m.log_time_ns
        elif parts[3] == "role":
            robot.role = record
        elif parts[3] == "plan":
            robot.plan = record

    def _record(self, name: str, r: _Robot) -> RobotRecord | None:
        wm = r.world_model or {}
        pose_d = wm.get("pose")
        pose = _pose(pose_d)
        if pose is None or not isinstance(pose_d, Mapping):
            return None
        role, plan = r.role or {}, r.plan or {}
        ball = _pose(wm.get("ball"))
        waypoints = plan.get("waypoints")
        path = tuple(p.point for p in map(_pose, waypoints) if p is not None) if isinstance(
            waypoints, list) else ()  # fmt: skip
        skill = role.get("skill")
        seen = wm.get("opponents")
        opponents = tuple(
            p.point for o in (seen if isinstance(seen, list) else [])
            if isinstance(o, Mapping) and not o.get("teammate") and (p := _pose(o)) is not None
        )  # fmt: skip
        return RobotRecord(
            name, pose, covariance_of(pose_d), role=role.get("role") or None,
            skill=skill if isinstance(skill, str) and skill else None,
            ball=None if ball is None else ball.point, target=_pose(plan.get("target")), path=path,
            opponents=opponents,
        )  # fmt: skip

    def _truth(self, now_ns: int) -> TruthRecord | None:
        t = self.truth
        if t is None or now_ns - self.truth_ns > STALE_NS:
            return None
        bodies = tuple(
            TruthBody(str(b.get("name")), str(b.get("team")), pose, self._radius_m)
            for b in t.get("robots", [])
            if isinstance(b, Mapping) and (pose := _pose(b)) is not None
        )  # fmt: skip
        ball = _pose(t.get("ball"))
        return TruthRecord(float(t.get("t_s", 0.0)), bodies, None if ball is None else ball.point)

    def _match_line(self) -> str | None:
        m = self.match
        if m is None or "phase" not in m:
            return None
        score = m.get("score") or {}
        try:
            return match_line(str(m["phase"]), int(m.get("half", 0)),
                              float(m.get("played_s", 0.0)), int(score.get("us", 0)),
                              int(score.get("them", 0)))  # fmt: skip
        except (TypeError, ValueError, AttributeError):
            return None

    def scene_at(self, now_ns: int, fg: FieldGeometry, goal: str, with_field: bool) -> Scene:
        records, balls = [], []
        for name, r in self.robots.items():
            if now_ns - r.world_model_ns > STALE_NS:
                continue
            record = self._record(name, r)
            if record is None:
                continue
            records.append(record)
            b = (r.world_model or {}).get("ball")
            if record.ball is not None and isinstance(b, Mapping):
                balls.append((record.ball, float(b.get("sigma_m", 0.0))))
        frame = frame_of(records, balls, self._truth(now_ns), self._match_line())
        return scene(frame, fg, goal, with_field=with_field)


class Player:
    """Forwards the logs' messages to the server and publishes the scene, paced by the
    wall clock at `rate` times the logs' time."""

    def __init__(
        self,
        server: Any,
        field: tuple[FieldGeometry, str],
        rate: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], Awaitable[None]] = asyncio.sleep,
    ) -> None:
        """`clock` and `sleep` pace the replay (the wall clock unless a test gives its own)."""
        self.server = server
        self._clock, self._sleep = clock, sleep
        self.geometry, self.goal = field
        self.rate = rate
        self.state = ReplayState(self.geometry.robot_radius_m)
        self.forwarded = 0
        self.scenes = 0
        self.skipped_topics: set[str] = set()
        self._made: set[str] = set()
        self._shown: tuple[str, ...] = ()
        self._next_scene_ns: int | None = None
        self._field_due_ns = 0
        # The log time of the last scene that showed a robot (at the logs' end the daemons
        # have stopped: their last world models are stale).
        self.last_team_ns: int | None = None

    def _forward(self, m: Logged) -> None:
        if m.topic not in self._made:
            if m.schema is None and m.message_encoding != JSON_ENCODING:
                if m.topic not in self.skipped_topics:
                    self.skipped_topics.add(m.topic)
                    _LOGGER.warning("replay: %s has no schema: not forwarded", m.topic)
                return
            self.server.channel(m.topic, m.schema, m.message_encoding)
            self._made.add(m.topic)
        self.server.publish_raw(m.topic, m.data, m.log_time_ns)
        self.forwarded += 1

    def _scene(self, t_ns: int) -> None:
        with_field = t_ns >= self._field_due_ns
        if with_field:
            self._field_due_ns = t_ns + FIELD_PERIOD_NS
        s = self.state.scene_at(t_ns, self.geometry, self.goal, with_field)
        self.server.publish_scene(Scene(s.entities, gone(self._shown, s.entities)), t_ns)
        self._shown = tuple(e.id for e in s.entities if not e.id.startswith("field/"))
        self.scenes += 1
        if any(e.id.startswith("robot/") for e in s.entities):
            self.last_team_ns = t_ns

    def snapshot(self) -> Scene | None:
        """The whole scene (with the field) of the last one that showed a robot; None if
        none did."""
        if self.last_team_ns is None:
            return None
        return self.state.scene_at(self.last_team_ns, self.geometry, self.goal, with_field=True)

    def _scenes_until(self, t_ns: int) -> None:
        """The scenes due up to log time `t_ns` (at most one through a long gap)."""
        if self._next_scene_ns is None or t_ns - self._next_scene_ns > GAP_NS:
            self._next_scene_ns = t_ns
        while self._next_scene_ns <= t_ns:
            self._scene(self._next_scene_ns)
            self._next_scene_ns += SCENE_PERIOD_NS

    async def play(self, messages: Iterator[Logged]) -> None:
        start_wall_s = self._clock()
        start_ns: int | None = None
        for m in messages:
            if start_ns is None:
                start_ns = m.log_time_ns
            due_s = start_wall_s + (m.log_time_ns - start_ns) / 1e9 / self.rate
            delay_s = due_s - self._clock()
            if delay_s > 0:
                await self._sleep(delay_s)
            self._scenes_until(m.log_time_ns)
            self._forward(m)
            self.state.take(m)
        if self._next_scene_ns is not None:
            self._scene(self._next_scene_ns)  # the last records shown


async def replay(
    path: Path,
    config_dir: Path,
    host: str,
    port: int,
    rate: float,
    ready: Callable[[Any, int, Player], None] | None = None,
    done: Callable[[Player], None] | None = None,
    *,
    keep_serving: bool = True,
) -> None:
    """Serve the replay of `path` (see the module doc): until cancelled, or with
    `keep_serving=False` until the last message. `ready` is told when the server is up
    (with the number of files and the player), `done` after the last message."""
    from csfd.view.server import ViewServer

    files = log_files(path)
    field = replay_field(path, config_dir)
    server = ViewServer(host, port, name="csfd view (replay)", channels=declared_channels(files))
    try:
        player = Player(server, field, rate)
        if ready is not None:
            ready(server, len(files), player)
        await player.play(merged(files))
        if done is not None:
            done(player)
        if keep_serving:
            await asyncio.Event().wait()
    finally:
        server.close()
