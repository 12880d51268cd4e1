"""The game logs of one or several matches, read back with the `mcap` reader.

A match is a directory that holds MCAP files directly (a robot's rotated files and the
world's, e.g. `csfd match --out DIR`'s DIR/mcap); `find_matches(root)` gives `root` itself
when it holds files, else every directory below it that does, in name order. Only the
channels the report needs are decoded (the index lets the reader skip the rest).
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader

from csfd.gamelog.channels import WORLD_PREFIX, robot_topic, topic_robot
from csfd.gamelog.errors import GamelogError
from csfd.gamelog.writer import SUFFIX

_LOGGER = logging.getLogger(__name__)

# The robot channels the report reads.
REPORT_CHANNELS = ("role", "world_model")
WORLD_CHANNELS = ("truth", "referee", "status", "summary")


def find_matches(root: Path) -> list[Path]:
    """The match directories at or below `root` (see the module doc)."""
    if not root.is_dir():
        raise GamelogError(f"{root} is not a directory")
    if any(root.glob(f"*{SUFFIX}")):
        return [root]
    found = sorted({p.parent for p in root.rglob(f"*{SUFFIX}")})
    if not found:
        raise GamelogError(f"no MCAP files ({SUFFIX}) in or below {root}")
    return found


@dataclass(frozen=True, slots=True)
class RoleSample:
    t_s: float
    role: str | None
    target: tuple[float, float] | None


@dataclass(frozen=True, slots=True)
class EstimateSample:
    t_s: float
    pose: tuple[float, float]
    ball: tuple[float, float] | None


@dataclass(frozen=True, slots=True)
class TruthSample:
    t_s: float
    phase: str
    played_s: float
    ball: tuple[float, float]
    robots: Mapping[str, tuple[float, float, str]]  # name -> (x, y, team)


@dataclass(slots=True)
class RobotLog:
    name: str
    roles: list[RoleSample] = field(default_factory=list)
    estimates: list[EstimateSample] = field(default_factory=list)


@dataclass(slots=True)
class MatchLog:
    """What the report needs of one match, in time order."""

    directory: Path
    robots: dict[str, RobotLog] = field(default_factory=dict)
    truth: list[TruthSample] = field(default_factory=list)
    referee: list[dict[str, Any]] = field(default_factory=list)
    status: dict[str, Any] | None = None  # the last
    summary: dict[str, Any] | None = None
    run: list[dict[str, str]] = field(default_factory=list)  # each file's `run` record
    unreadable: list[str] = field(default_factory=list)  # files (or their ends) not read

    def robot(self, name: str) -> RobotLog:
        if name not in self.robots:
            self.robots[name] = RobotLog(name)
        return self.robots[name]


def _point(d: Mapping[str, Any] | None) -> tuple[float, float] | None:
    return None if d is None else (float(d["x_m"]), float(d["y_m"]))


def _messages(path: Path, topics: list[str] | None) -> Iterator[tuple[str, dict[str, Any]]]:
    """The JSON messages of `topics`: by the index, or for a file without its summary (a
    crash) from its start until it ends (EndOfFile or a torn record is raised there)."""
    yielded = 0
    try:
        with path.open("rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(topics=topics):
                if channel.message_encoding == "json":
                    yielded += 1
                    yield channel.topic, json.loads(message.data)
        return
    except McapError:
        if yielded:
            raise
    with path.open("rb") as f:
        messages = NonSeekingReader(f).iter_messages(topics=topics, log_time_order=False)
        for _schema, channel, message in messages:
            if channel.message_encoding == "json":
                yield channel.topic, json.loads(message.data)


def _metadata(path: Path) -> dict[str, dict[str, str]]:
    with path.open("rb") as f:
        try:
            return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
        except McapError:
            pass
    found: dict[str, dict[str, str]] = {}
    # Without a summary: the records before the messages.
    with path.open("rb") as f, contextlib.suppress(McapError, EOFError):
        for m in NonSeekingReader(f).iter_metadata():
            found[m.name] = dict(m.metadata)
    return found


def _add(log: MatchLog, topic: str, body: dict[str, Any]) -> None:
    robot = topic_robot(topic)
    if robot is not None:
        name, channel = robot
        t = float(body["t_s"])
        if channel == "role":
            log.robot(name).roles.append(RoleSample(t, body.get("role"), _point(body["target"])))
        elif channel == "world_model":
            pose = _point(body["pose"])
            assert pose is not None
            log.robot(name).estimates.append(EstimateSample(t, pose, _point(body.get("ball"))))
        return
    channel = topic.removeprefix(f"{WORLD_PREFIX}/")
    if channel == "truth":
        robots = {r["name"]: (r["x_m"], r["y_m"], r["team"]) for r in body["robots"]}
        log.truth.append(
            TruthSample(
                body["t_s"],
                body["phase"],
                body["played_s"],
                _point(body["ball"]) or (0.0, 0.0),
                robots,
            )  # fmt: skip
        )
    elif channel == "referee":
        log.referee.append(body)
    elif channel == "status":
        log.status = body
    elif channel == "summary":
        log.summary = body


def read_match(directory: Path, advance: Callable[[int], None] | None = None) -> MatchLog:
    """Every MCAP file of one match (`advance(1)` after each file, for a progress bar). A
    file that cannot be read, or whose end is torn (a crash before its summary), is read as
    far as it goes and named in `unreadable`."""
    log = MatchLog(directory)
    for path in sorted(directory.glob(f"*{SUFFIX}")):
        try:
            meta = _metadata(path)
        except (McapError, OSError, ValueError, EOFError):
            meta = {}  # a torn file: its messages are still read below, all topics
        try:
            if "run" in meta:
                log.run.append(meta["run"])
            robot = meta.get("log", {}).get("robot")
            topics = None
            if robot:
                topics = [robot_topic(robot, c) for c in REPORT_CHANNELS]
            elif meta.get("log", {}).get("writer") == "world":
                topics = [f"{WORLD_PREFIX}/{c}" for c in WORLD_CHANNELS]
            for topic, body in _messages(path, topics):
                _add(log, topic, body)
        except (McapError, OSError, ValueError, KeyError, EOFError) as e:
            _LOGGER.info("%s: read as far as it goes (%s: %s)", path, type(e).__name__, e)
            log.unreadable.append(f"{path.name}: {type(e).__name__}: {e}")
        if advance is not None:
            advance(1)
    for r in log.robots.values():
        r.roles.sort(key=lambda s: s.t_s)
        r.estimates.sort(key=lambda s: s.t_s)
    log.truth.sort(key=lambda s: s.t_s)
    return log


def count_files(directories: list[Path]) -> int:
    return sum(len(list(d.glob(f"*{SUFFIX}"))) for d in directories)
