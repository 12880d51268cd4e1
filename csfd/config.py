"""Layered TOML configuration: etc/defaults.toml and etc/behaviour.toml, then etc/team.toml, then
etc/robots/<name>.toml.

Each layer may only set keys that the schema knows; every value is type- and range-checked,
and any problem becomes one ConfigError naming the file, the key and what was expected.
The schema is a tree of frozen dataclasses. A dataclass field's metadata may carry `min`,
`max` (inclusive bounds), `choices`, `check` (a function from the value to what is wrong with
it, or None) and `finite` (False lets a float be inf or nan; every other float must be
finite); nothing else is needed to declare a config section, so drivers and planners declare
theirs without importing this module.
Every value has exactly one source of defaults: etc/defaults.toml (the dataclasses have none).
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import math
import os
import tempfile
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from csfd.behaviour.params import BehaviourConfig
from csfd.coordination.params import CoordinationConfig
from csfd.errors import ConfigError
from csfd.model.field import FieldGeometry
from csfd.model.localization import LocalizationConfig
from csfd.model.roles import Role
from csfd.paths import default_config_dir
from csfd.sim.odometry_slip import OdometrySlip
from csfd.vision.config import VisionConfig
from drivers.lms200.config import LaserConfig
from drivers.p2os.config import PioneerConfig
from planners.params import PlannerConfig
from teamnet.config import TeamnetConfig, files_problem, name_problem

DEFAULT_CONFIG_DIR = default_config_dir()  # the checkout, /etc/csfd or the wheel (csfd.paths)
# sun_path of a Unix socket address holds 108 bytes on Linux, the terminating NUL included.
UNIX_SOCKET_PATH_MAX_BYTES = 107

LogFormat = Literal["human", "json"]
LogLevel = Literal["trace", "debug", "info", "warning", "error"]


@dataclass(frozen=True, slots=True)
class LoopConfig:
    """The control loop."""

    period_s: float = field(metadata={"min": 0.005, "max": 1.0})
    # A cycle whose compute time exceeds this fraction of the period counts as an overrun.
    overrun_fraction: float = field(metadata={"min": 0.1, "max": 1.0})
    # systemd watchdog pings go out every this many on-time cycles.
    watchdog_every_cycles: int = field(metadata={"min": 1, "max": 100})


@dataclass(frozen=True, slots=True)
class LogConfig:
    format: LogFormat
    level: LogLevel
    # Empty: log to stderr (journald takes it under systemd).
    file: str
    # The game log (csfd.gamelog, docs/logs.md): MCAP files in this directory; empty: off.
    mcap_dir: str
    # A log file is closed and the next one begun past this size (compressed bytes).
    mcap_max_bytes: int = field(metadata={"min": 65_536, "max": 2**40})
    # Every this many laser scans, one goes into the log (its size: docs/logs.md).
    mcap_scan_every: int = field(metadata={"min": 1, "max": 1000})


@dataclass(frozen=True, slots=True)
class StatusConfig:
    # Directory of the local status sockets, one `<robot>.sock` per daemon.
    socket_dir: str
    # Clients give up on a status request after this long.
    request_timeout_s: float = field(metadata={"min": 0.05, "max": 30.0})


@dataclass(frozen=True, slots=True)
class TeamConfig:
    # Names become zenoh key chunks and certificate names (teamnet.config.name_problem).
    name: str = field(metadata={"check": name_problem})
    members: tuple[str, ...] = field(metadata={"check": name_problem})

    def __post_init__(self) -> None:
        twice = sorted({m for m in self.members if self.members.count(m) > 1})
        if twice:
            raise ValueError(f"team.members names {', '.join(map(repr, twice))} more than once")


@dataclass(frozen=True, slots=True)
class StartPose:
    """Where the simulated robot starts, in the field frame."""

    x_m: float = field(metadata={"min": -15.0, "max": 15.0})
    y_m: float = field(metadata={"min": -10.0, "max": 10.0})
    theta_rad: float = field(metadata={"min": -7.0, "max": 7.0})


@dataclass(frozen=True, slots=True)
class RobotConfig:
    """Who this robot is. `name` must match the file name etc/robots/<name>.toml."""

    name: str = field(metadata={"check": name_problem})
    number: int = field(metadata={"min": 1, "max": 99})
    roles: tuple[Role, ...]
    sim_start: StartPose
    # The simulated base's odometry error (csfd.sim.pioneer); all zero: exact odometry.
    sim_odometry: OdometrySlip


@dataclass(frozen=True, slots=True)
class Config:
    """The merged configuration of one robot."""

    loop: LoopConfig
    log: LogConfig
    status: StatusConfig
    field: FieldGeometry
    team: TeamConfig
    robot: RobotConfig
    laser: LaserConfig
    pioneer: PioneerConfig
    coordination: CoordinationConfig
    planner: PlannerConfig
    teamnet: TeamnetConfig
    vision: VisionConfig
    behaviour: BehaviourConfig  # etc/behaviour.toml
    localization: LocalizationConfig


# ---------------------------------------------------------------------------------------------
# Loading


@dataclass(frozen=True, slots=True)
class _Layer:
    path: Path
    data: dict[str, Any]


def read_toml(path: Path, missing: str = "") -> dict[str, Any]:
    """A TOML file's tables; ConfigError (naming the file, in the user's words) if it is
    missing, unreadable or not TOML. `missing` says what the file is for, after "no such
    file"."""
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        if not path.parent.is_dir():
            where = path.parent if path.parent.name != "robots" else path.parent.parent
            raise ConfigError(
                str(path), "", f"no such file: {where} is not a directory (see --config-dir)"
            ) from None
        raise ConfigError(str(path), "", f"no such file{missing}") from None
    except PermissionError:
        raise ConfigError(str(path), "", "cannot read the file (permission denied)") from None
    except IsADirectoryError:
        raise ConfigError(str(path), "", "is a directory, not a TOML file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(str(path), "", f"not valid TOML ({e})") from None


def _merge(base: dict[str, Any], origin: dict[str, str], layer: _Layer, prefix: str = "") -> None:
    """Deep-merge a layer into `base`, remembering which file set each leaf key."""
    for key, value in layer.data.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], origin, _Layer(layer.path, value), dotted + ".")
        else:
            base[key] = value
            # Re-inserted, so `origin` lists leaves in the order the layers set them.
            origin.pop(dotted, None)
            origin[dotted] = str(layer.path)


def _describe(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin is tuple:
        return f"a list of {_describe(typing.get_args(tp)[0])}"
    if origin in (types.UnionType, typing.Union):
        return " or ".join(_describe(a) for a in typing.get_args(tp))
    if dataclasses.is_dataclass(tp):
        return "a table"
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "one of " + ", ".join(repr(m.value) for m in tp)
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


class _Builder:
    def __init__(self, origin: Mapping[str, str], fallback_file: str) -> None:
        self._origin = origin
        self._fallback = fallback_file

    def file_of(self, key: str) -> str:
        # A list item's file is the list's. A table can span layers: its file is the last
        # layer that set a key in it (the most specific, where a conflict was introduced).
        key = key.split("[", 1)[0]
        inside = [f for k, f in self._origin.items() if k.startswith(key + ".")]
        if inside:
            return inside[-1]
        if key in self._origin:
            return self._origin[key]
        # A key inside a table that a single layer set as a whole: that layer's file.
        parent = key
        while "." in parent:
            parent = parent.rsplit(".", 1)[0]
            if parent in self._origin:
                return self._origin[parent]
        return self._fallback

    def fail(self, key: str, expected: str) -> typing.NoReturn:
        raise ConfigError(self.file_of(key), key, expected)

    def value(self, tp: Any, raw: Any, key: str, meta: Mapping[str, Any]) -> Any:
        origin = typing.get_origin(tp)
        if dataclasses.is_dataclass(tp) and isinstance(tp, type):
            if not isinstance(raw, dict):
                self.fail(key, "a table")
            return self.table(tp, raw, key)
        if origin in (types.UnionType, typing.Union):
            args = typing.get_args(tp)
            if raw is None and type(None) in args:
                return None
            (inner,) = [a for a in args if a is not type(None)]
            return self.value(inner, raw, key, meta)
        if origin is Literal:
            if raw not in typing.get_args(tp):
                self.fail(key, _describe(tp) + f", got {raw!r}")
            return raw
        if origin is tuple:
            if not isinstance(raw, list):
                self.fail(key, _describe(tp))
            (item, _ellipsis) = typing.get_args(tp)
            return tuple(self.value(item, v, f"{key}[{i}]", meta) for i, v in enumerate(raw))
        if origin is dict:
            if not isinstance(raw, dict):
                self.fail(key, "a table")
            _k, item = typing.get_args(tp)
            return {k: self.value(item, v, f"{key}.{k}", meta) for k, v in raw.items()}
        if isinstance(tp, type) and issubclass(tp, enum.Enum):
            try:
                return tp(raw)
            except ValueError:
                self.fail(key, _describe(tp) + f", got {raw!r}")
        if tp is bool:
            if not isinstance(raw, bool):
                self.fail(key, f"a boolean, got {raw!r}")
            return raw
        if tp is int:
            if isinstance(raw, bool) or not isinstance(raw, int):
                self.fail(key, f"an integer, got {raw!r}")
            return self.bounded(raw, key, meta)
        if tp is float:
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                self.fail(key, f"a number, got {raw!r}")
            # NaN compares false with every bound, so it would pass any range check.
            if not math.isfinite(raw) and meta.get("finite", True):
                self.fail(key, f"a finite number, got {raw!r}")
            return self.bounded(float(raw), key, meta)
        if tp is str:
            if not isinstance(raw, str):
                self.fail(key, f"a string, got {raw!r}")
            choices = meta.get("choices")
            if choices is not None and raw not in choices:
                self.fail(key, f"one of {', '.join(map(repr, choices))}, got {raw!r}")
            return self.checked(raw, key, meta)
        raise TypeError(f"config schema type {tp!r} at {key} is not supported")

    def bounded(self, v: float, key: str, meta: Mapping[str, Any]) -> Any:
        lo, hi = meta.get("min"), meta.get("max")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.fail(key, f"a value in [{lo}, {hi}], got {v!r}")
        return self.checked(v, key, meta)

    def checked(self, v: Any, key: str, meta: Mapping[str, Any]) -> Any:
        check = meta.get("check")
        problem = check(v) if check is not None else None
        if problem is not None:
            self.fail(key, problem)
        return v

    def table(self, cls: type[Any], raw: Mapping[str, Any], prefix: str) -> Any:
        hints = typing.get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        dot = f"{prefix}." if prefix else ""
        for k in raw:
            if k not in fields:
                close = difflib.get_close_matches(k, fields, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                known = ", ".join(sorted(fields))
                self.fail(f"{dot}{k}", f"no such key ({hint}known keys: {known})")
        values: dict[str, Any] = {}
        for name, f in fields.items():
            key = f"{dot}{name}"
            if name not in raw:
                self.fail(key, f"{_describe(hints[name])} (the key is missing)")
            values[name] = self.value(hints[name], raw[name], key, f.metadata)
        try:
            return cls(**values)
        except (ValueError, TypeError) as e:
            self.fail(prefix, str(e))


def build(cls: type[Any], data: Mapping[str, Any], origin: Mapping[str, str], file: str) -> Any:
    """Build the dataclass tree `cls` from merged TOML `data`; raise ConfigError on any fault."""
    return _Builder(origin, file).table(cls, data, "")


def build_section(cls: type[Any], data: Mapping[str, Any], file: str) -> Any:
    """Build one config dataclass from a single table (scenarios, calibration files, ...)."""
    return build(cls, data, {}, file)


def robot_file(config_dir: Path, robot: str) -> Path:
    return config_dir / "robots" / f"{robot}.toml"


def _members(team_file: Path, team_layer: Mapping[str, Any]) -> list[str]:
    team = team_layer.get("team", {})
    members = team.get("members", []) if isinstance(team, dict) else []
    if not isinstance(members, list) or not all(isinstance(m, str) for m in members):
        raise ConfigError(str(team_file), "team.members", "a list of robot names")
    return members


def load_layers(config_dir: Path, robot: str | None) -> tuple[dict[str, Any], dict[str, str]]:
    """Read and merge the layers; the robot layer is skipped when `robot` is None."""
    defaults = config_dir / "defaults.toml"
    layers = [_Layer(defaults, read_toml(defaults, " (every configuration directory has one)"))]
    behaviour = config_dir / "behaviour.toml"  # the skills' and selection's parameters
    layers.append(_Layer(behaviour, read_toml(behaviour, " (the skills' parameters)")))
    team_file = config_dir / "team.toml"
    layers.append(_Layer(team_file, read_toml(team_file, " (it lists the team's members)")))
    if robot is not None:
        members = _members(team_file, layers[-1].data)
        if robot not in members:
            raise ConfigError(
                str(team_file),
                "",
                f"there is no robot {robot!r} in the team "
                f"(team.members: {', '.join(members) or 'none'})",
            )
        path = robot_file(config_dir, robot)
        missing = f" (robot {robot!r} is in team.members, so it needs this file)"
        layers.append(_Layer(path, read_toml(path, missing)))
    merged: dict[str, Any] = {}
    origin: dict[str, str] = {}
    for layer in layers:
        _merge(merged, origin, layer)
    return merged, origin


def _check_socket_dir(config: Config, blame: _Builder) -> None:
    """The status socket must fit a Unix socket address, and its directory be there (made
    if missing, as the daemon would) and writable."""
    directory = Path(config.status.socket_dir)
    sock = directory / f"{config.robot.name}.sock"
    if len(os.fsencode(sock)) > UNIX_SOCKET_PATH_MAX_BYTES:
        blame.fail(
            "status.socket_dir",
            f"a shorter directory: {str(sock)!r} is {len(os.fsencode(sock))} bytes, "
            f"a Unix socket path holds at most {UNIX_SOCKET_PATH_MAX_BYTES}",
        )
    # Tried, not judged by permission bits: root passes every access() check, and a
    # read-only file system or /proc refuses even root.
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as e:
        blame.fail(
            "status.socket_dir", f"a directory the daemon can write in: {directory} ({e.strerror})"
        )


def _robot_numbers(config_dir: Path, members: list[str], robot: str) -> dict[int, str]:
    """The shirt numbers of `robot`'s teammates that their files set (unreadable files are
    their own robot's problem, reported when that robot loads)."""
    numbers: dict[int, str] = {}
    for name in members:
        if name == robot:
            continue
        try:
            data = read_toml(robot_file(config_dir, name))
        except ConfigError:
            continue
        table = data.get("robot", {})
        number = table.get("number") if isinstance(table, dict) else None
        if isinstance(number, int):
            numbers.setdefault(number, name)
    return numbers


def _check_teamnet_files(config: Config, config_dir: Path, blame: _Builder) -> None:
    """The files the team link opens exist (else the daemon would fail after its devices
    started)."""
    problem = files_problem(config.teamnet, config.robot.name, config_dir)
    if problem is not None:
        blame.fail(*problem)


def load_config(config_dir: Path, robot: str, *, check_files: bool = False) -> Config:
    """The validated configuration of `robot`. `check_files`: also that the files the
    daemon opens exist (the team link's certificates or credentials), for commands that
    run it."""
    merged, origin = load_layers(config_dir, robot)
    own_file = str(robot_file(config_dir, robot))
    config: Config = build(Config, merged, origin, own_file)
    blame = _Builder(origin, own_file)
    if config.robot.name != robot:
        blame.fail("robot.name", f"{robot!r}, the name of the file")
    taken = _robot_numbers(config_dir, list(config.team.members), robot)
    if config.robot.number in taken:
        blame.fail(
            "robot.number",
            f"a number no teammate has: {taken[config.robot.number]!r} "
            f"is number {config.robot.number} too",
        )
    both = [r for r in config.teamnet.readers if r in config.team.members]
    if both:
        blame.fail(
            "teamnet.readers",
            f"names that are not team members: {', '.join(map(repr, both))} would write nothing",
        )
    _check_socket_dir(config, blame)
    if check_files:
        _check_teamnet_files(config, config_dir, blame)
    return config


def load_team(config_dir: Path) -> dict[str, Config]:
    """Every team member's configuration, by robot name (the roster)."""
    merged, _ = load_layers(config_dir, None)
    members = merged.get("team", {}).get("members", [])
    return {name: load_config(config_dir, name) for name in members}


def to_dict(value: Any) -> Any:
    """A config tree as plain JSON-able data (for logging the merged config and status)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_dict(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [to_dict(v) for v in value]
    if isinstance(value, dict):
        return {k: to_dict(v) for k, v in value.items()}
    if isinstance(value, enum.Enum):
        return value.value
    return value


def config_digest(value: Any) -> str:
    """A short fingerprint of a config tree (12 hex digits of the SHA-256 of its canonical
    JSON): two daemons, logs or match summaries with the same digest ran the same settings."""
    import hashlib
    import json

    canonical = json.dumps(to_dict(value), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()[:12]
