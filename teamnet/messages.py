"""The team's wire format: msgpack maps, one declared schema table per topic (sans-IO).

Every message is a msgpack map; the tables below (`HEADER`, `OBS_SCHEMA`, `UTIL_SCHEMA`,
`STATUS_SCHEMA`, `REFEREE_SCHEMA`) declare its fields in wire order with their types and
bounds, and drive the encoder, the validating decoder and the decoder's fast path
(teamnet.schema). The envelope:

| field | type | meaning |
|---|---|---|
| `v` | int | schema version (`SCHEMA_VERSION`); any other value is dropped |
| `k` | str | kind: `obs`, `util`, `status` or `referee` (must match the key's topic) |
| `src` | str | the sending robot (must match the key's robot and be in the roster), or `referee` |
| `ep` | int | the sender's session epoch, 0 .. 2**32-1, random per session |
| `seq` | int | per-sender, per-kind sequence number in the epoch, 0 .. 2**32-1 |
| `t_ms` | int | the sender's monotonic clock at sending, milliseconds |

The epoch is drawn from the seed in a fast match; a new epoch is a restarted sender.

Clocks of different robots are unrelated, so every stamp inside a message travels as an age
relative to `t_ms` (`age_ms` = t - stamp, an integer >= 0): a receiver puts the data on its
own clock as "received now, minus the age"; the flight itself is not in the age. It is
measured NTP-style from round trips: `util` carries an `echo` per teammate heard
(its last `t_ms`, and how long this robot held it before this message's `t_ms`), so the
original sender gets the round trip as (received now - its own t then) - held, on its own
clock alone (teamnet.policy.LatencyEstimate; csfd.modeling.fusion moves stamps back by it).

Floats in `obs` and `util` are sent as float32 (msgpack `use_single_float`): 1e-6 m
resolution within a 10 m field, and half the bytes; an `obs` with pose and ball (with their
covariances) and three obstacles is under 400 bytes, the largest a robot sends under 600
(csfd.modeling.world.own_observation). `status` keeps double precision.

Unknown extra fields are ignored (additive changes need no version bump); a change of meaning
bumps `SCHEMA_VERSION`. Version 2 added `ep`: with it a sender restart is recognised by its
epoch instead of a backwards sequence jump (version 1 took any seq 1000 or more below the
last as a restart, so one forged packet far ahead blinded receivers for ~100 s).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import msgpack

from csfd.model.geometry import Point, Pose2D
from csfd.model.referee import GamePhase, RefereeDecision, Side
from csfd.model.reports import UtilityReport
from csfd.model.roles import Role
from csfd.model.world import BallEstimate, Observation, ObstacleEstimate, PoseEstimate
from teamnet import schema
from teamnet.errors import DropReason, MessageError
from teamnet.keys import check_name
from teamnet.schema import (
    AgeMs,
    Columns,
    Group,
    Int,
    JsonMap,
    Name,
    Num,
    RoleName,
    RoleScores,
    Schema,
)

SCHEMA_VERSION: Final = 2
# The roles a `util` message may name: the wire names of the one Role vocabulary.
ROLES: Final = tuple(role.value for role in Role)
MAX_OBSTACLES: Final = 16
# Plausibility bounds: nothing on or near a soccer field is farther than this from the centre.
MAX_COORD_M: Final = 100.0
MAX_SPEED_M_S: Final = 20.0
MAX_UTILITY: Final = 1e6
MAX_SEQ: Final = 2**32 - 1
MAX_EPOCH: Final = 2**32 - 1
MAX_T_MS: Final = 2**63 - 1
DEFAULT_MAX_BYTES: Final = 4096

Kind = Literal["obs", "util", "status", "referee"]
KINDS: Final[tuple[Kind, ...]] = ("obs", "util", "status", "referee")
# The referee message: phases and sides by their wire names; a match of at most a day.
GAME_PHASES: Final = tuple(p.value for p in GamePhase)
SIDES: Final = tuple(s.value for s in Side)
MAX_GOALS: Final = 999
MAX_HALVES: Final = 9
MAX_GAME_S: Final = 86400.0
MAX_KICKOFF_POSES: Final = 8
# One echo per teammate heard (a roster of up to eight; the widest util stays within 600 bytes).
MAX_ECHOES: Final = 7

_C, _TAU, _V = MAX_COORD_M, 2 * math.pi, MAX_SPEED_M_S
_C2, _CT = MAX_COORD_M**2, MAX_COORD_M * 2 * math.pi  # bounds of the covariances' entries

# The declared tables (wire order). `v` and `k` come first and are checked on their own:
# they decide which table applies.
HEADER: Final = (
    Name("src", doc="the sending robot"),
    Int("ep", 0, MAX_EPOCH, doc="the sender's session epoch"),
    Int("seq", 0, MAX_SEQ, doc="per-kind sequence number within the epoch"),
    Int("t_ms", 0, MAX_T_MS, doc="the sender's clock at sending, ms"),
)
# The round-trip echo, in util (absent when nobody was heard; not in obs, whose largest is
# near its 600 bytes already; util goes out every cycle beside it). Its integers are
# bounded only by the wire's here: an absurd echo (negative, held too long, a stamp never
# sent) costs only itself, dropped and counted by the receiver's latency estimate, never
# the message it came with.
ECHO: Final = Columns(
    "echo",
    (
        Name("to", doc="the teammate echoed"),
        Int("t_ms", -MAX_T_MS, MAX_T_MS, doc="its last `t_ms` heard (its clock)"),
        Int("held_ms", -MAX_T_MS, MAX_T_MS, doc="how long before our `t_ms` it arrived, ms"),
    ),
    MAX_ECHOES,
    doc="round-trip echoes, one per teammate heard",
    optional=True,
)
OBS_SCHEMA: Final = Schema(
    "obs",
    (
        Group(
            "pose",
            (
                Num("x_m", -_C, _C, "field x"),
                Num("y_m", -_C, _C, "field y"),
                Num("th_rad", -_TAU, _TAU, "heading"),
                Num("sxy_m", 0.0, _C, "1-sigma position"),
                Num("sth_rad", 0.0, _TAU, "1-sigma heading"),
                AgeMs("age_ms"),
                Num("cxx", 0.0, _C2, "covariance x x, m^2"),
                Num("cxy", -_C2, _C2, "covariance x y, m^2"),
                Num("cxt", -_CT, _CT, "covariance x heading, m rad"),
                Num("cyy", 0.0, _C2, "covariance y y, m^2"),
                Num("cyt", -_CT, _CT, "covariance y heading, m rad"),
                Num("ctt", 0.0, _TAU * _TAU, "covariance heading heading, rad^2"),
            ),
            doc="the robot's pose estimate",
        ),
        Group(
            "ball",
            (
                Num("x_m", -_C, _C, "field x"),
                Num("y_m", -_C, _C, "field y"),
                Num("vx_m_s", -_V, _V, "velocity x"),
                Num("vy_m_s", -_V, _V, "velocity y"),
                Num("s_m", 0.0, _C, "1-sigma position (the ellipse's larger axis)"),
                AgeMs("age_ms", "the sighting's age relative to `t_ms`, ms"),
                Num("cxx", 0.0, _C2, "covariance x x, m^2"),
                Num("cxy", -_C2, _C2, "covariance x y, m^2"),
                Num("cyy", 0.0, _C2, "covariance y y, m^2"),
            ),
            nullable=True,
            doc="the ball as the robot's own cameras see it (never a teammate's), or nil",
        ),
        Columns(
            "obst",
            (
                Num("x_m", -_C, _C, "field x"),
                Num("y_m", -_C, _C, "field y"),
                Num("r_m", 0.0, _C, "radius"),
                Num("s_m", 0.0, _C, "1-sigma position"),
                AgeMs("age_ms"),
                Name("mate", nullable=True, doc="the teammate it is, or nil"),
            ),
            MAX_OBSTACLES,
            doc="obstacles, one list per column",
        ),
    ),
    single_float=True,
)
UTIL_SCHEMA: Final = Schema(
    "util",
    (
        RoleScores("u", -MAX_UTILITY, MAX_UTILITY, "utility per role it can play (unitless)"),
        RoleName("held", "the role it plays now, or nil"),
        RoleName("want", "the role it wants to switch to, or nil (keep the one held)"),
        ECHO,
    ),
    single_float=True,
)
STATUS_SCHEMA: Final = Schema(
    "status", (JsonMap("st", "the daemon's status snapshot"),), single_float=False
)
REFEREE_SCHEMA: Final = Schema(
    "referee",
    (
        Name("ph", doc="phase: " + ", ".join(GAME_PHASES)),
        Name("ko", nullable=True, doc="who kicks off next: us (the key's team) or them"),
        Group(
            "score",
            (Int("us", 0, MAX_GOALS, "the key's team"), Int("them", 0, MAX_GOALS, "the other")),
            doc="the score",
        ),
        Int("half", 1, MAX_HALVES, "the half, 1-based"),
        Num("clock_s", 0.0, MAX_GAME_S, "playing time of this half"),
        Num("played_s", 0.0, MAX_GAME_S, "playing time of the match"),
        Columns(
            "kop",
            (
                Num("x_m", -_C, _C, "field x"),
                Num("y_m", -_C, _C, "field y"),
                Num("th_rad", -_TAU, _TAU, "heading"),
            ),
            MAX_KICKOFF_POSES,
            doc="the key's team's kick-off poses, goalkeeper first",
        ),
    ),
    single_float=False,
)
SCHEMAS: Final[Mapping[str, Schema]] = {
    s.kind: s for s in (OBS_SCHEMA, UTIL_SCHEMA, STATUS_SCHEMA, REFEREE_SCHEMA)
}
_ROLE_SET: Final = frozenset(ROLES)
_ECHOED: Final = frozenset(kind for kind, s in SCHEMAS.items() if ECHO in s.parts)


@dataclass(frozen=True, slots=True)
class Echo:
    """A teammate's stamp sent back: `t_ms` on its clock, `held_ms` from its arrival here
    to the `t_ms` of the message carrying the echo (ours)."""

    to: str
    t_ms: int
    held_ms: int


@dataclass(frozen=True, slots=True)
class Header:
    sender: str
    seq: int
    stamp_s: float  # the sender's clock (only ms resolution travels)
    epoch: int = 0  # the sender's session epoch
    echoes: tuple[Echo, ...] = ()  # util only


@dataclass(frozen=True, slots=True)
class ObsMessage:
    """A robot's observation. On decode, the stamps inside are on the sender's clock."""

    header: Header
    observation: Observation
    kind: Kind = field(default="obs", init=False)


@dataclass(frozen=True, slots=True)
class UtilMessage:
    """A robot's utility report. On decode it is stamped at receipt (`now_s`), else with
    the header's (sender's) stamp."""

    header: Header
    report: UtilityReport
    kind: Kind = field(default="util", init=False)


@dataclass(frozen=True, slots=True)
class StatusMessage:
    header: Header
    status: Mapping[str, Any]
    kind: Kind = field(default="status", init=False)


@dataclass(frozen=True, slots=True)
class RefereeMessage:
    """The referee's decision for the team of the key it is put on (`src` is the referee)."""

    header: Header
    decision: RefereeDecision
    kind: Kind = field(default="referee", init=False)


Message = ObsMessage | UtilMessage | StatusMessage | RefereeMessage


# ---------------------------------------------------------------------------------------------
# Records <-> the tables' values


def _echo_rows(echoes: tuple[Echo, ...]) -> tuple[tuple[str, int, int], ...]:
    return tuple((e.to, e.t_ms, e.held_ms) for e in echoes)


def _obs_values(t_s: float, o: Observation) -> tuple[Any, ...]:
    p, b = o.pose, o.ball
    # A variance a hair below zero (rounding in a filter) must not make the obs unsendable.
    c = p.covariance_3x3
    c = (max(c[0], 0.0), c[1], c[2], c[3], max(c[4], 0.0), c[5], c[6], c[7], max(c[8], 0.0))
    pose = (p.pose.x_m, p.pose.y_m, p.pose.theta_rad, p.sigma_xy_m, p.sigma_theta_rad,
            t_s - p.stamp_s, c[0], c[1], c[2], c[4], c[5], c[8])  # fmt: skip
    ball = None if b is None else (b.position.x_m, b.position.y_m, b.vx_m_s, b.vy_m_s,
                                   b.sigma_m, t_s - b.stamp_s, *_ball_cov(b))  # fmt: skip
    rows = tuple((ob.position.x_m, ob.position.y_m, ob.radius_m, ob.sigma_m, t_s - ob.stamp_s,
                  ob.teammate) for ob in o.obstacles)  # fmt: skip
    return pose, ball, rows


def _ball_cov(b: BallEstimate) -> tuple[float, float, float]:
    cxx, cxy, _, cyy = b.covariance_2x2
    return max(cxx, 0.0), cxy, max(cyy, 0.0)


def _obs_message(h: Header, v: tuple[Any, ...], t: float) -> ObsMessage:
    (x, y, th, sxy, sth, age, cxx, cxy, cxt, cyy, cyt, ctt), b, rows = v
    cov = (cxx, cxy, cxt, cxy, cyy, cyt, cxt, cyt, ctt)
    pose = PoseEstimate(Pose2D(x, y, th), sxy, sth, t - age, cov)
    ball = None if b is None else BallEstimate(Point(b[0], b[1]), b[2], b[3], b[4], t - b[5],
                                               (b[6], b[7], b[7], b[8]))  # fmt: skip
    obstacles = tuple(
        ObstacleEstimate(Point(ox, oy), r, s, t - a, mate) for ox, oy, r, s, a, mate in rows
    )
    return ObsMessage(h, Observation(h.sender, pose, ball, obstacles, t))


def _util_message(h: Header, v: tuple[Any, ...], t: float) -> UtilMessage:
    u, held, want = v
    return UtilMessage(h, UtilityReport(h.sender, u, held, want, t))


def _status_message(h: Header, v: tuple[Any, ...], t: float) -> StatusMessage:
    return StatusMessage(h, v[0])


def _referee_values(d: RefereeDecision) -> tuple[Any, ...]:
    poses = tuple((p.x_m, p.y_m, p.theta_rad) for p in d.kickoff_poses)
    kickoff = None if d.kickoff is None else d.kickoff.value
    return (d.phase.value, kickoff, (d.score_us, d.score_them), d.half, d.half_clock_s,
            d.played_s, poses)  # fmt: skip


def _referee_message(h: Header, v: tuple[Any, ...], t: float) -> RefereeMessage:
    phase, kickoff, (us, them), half, clock_s, played_s, rows = v
    if phase not in GAME_PHASES:
        raise MessageError(DropReason.BAD_VALUE, f"ph={phase!r} is not one of {GAME_PHASES}")
    if kickoff is not None and kickoff not in SIDES:
        raise MessageError(DropReason.BAD_VALUE, f"ko={kickoff!r} is not one of {SIDES}")
    poses = tuple(Pose2D(x, y, th) for x, y, th in rows)
    side = None if kickoff is None else Side(kickoff)
    decision = RefereeDecision(GamePhase(phase), side, us, them, half, clock_s, played_s, poses)
    return RefereeMessage(h, decision)


_Build = Callable[[Header, tuple[Any, ...], float], Message]
_BUILD: Final[Mapping[str, _Build]] = {
    "obs": _obs_message,
    "util": _util_message,
    "status": _status_message,
    "referee": _referee_message,
}


# ---------------------------------------------------------------------------------------------
# Encoding

# Generated from the tables, as the decoder's fast path (obs and util; status has none).
_FAST_ENCODE: Final = {
    kind: enc
    for kind, table in SCHEMAS.items()
    if (enc := schema.compile_encoder((*HEADER, *table.parts), _ROLE_SET)) is not None
}


def encode(msg: Message) -> bytes:
    """The wire bytes of a message; raises MessageError if a value cannot go on the wire."""
    h = msg.header
    check_name(h.sender, "sender")
    if not (math.isfinite(h.stamp_s) and h.stamp_s >= 0):
        raise MessageError(DropReason.BAD_VALUE, f"stamp_s={h.stamp_s!r} must be >= 0")
    if isinstance(msg, ObsMessage):
        if msg.observation.robot != h.sender:
            raise MessageError(DropReason.FORGED, "observation.robot differs from the sender")
        body: tuple[Any, ...] = _obs_values(h.stamp_s, msg.observation)
    elif isinstance(msg, UtilMessage):
        r = msg.report
        if r.robot != h.sender:
            raise MessageError(DropReason.FORGED, "report.robot differs from the sender")
        body = (r.utilities, r.role_held, r.role_wanted, _echo_rows(h.echoes))
    elif isinstance(msg, RefereeMessage):
        body = _referee_values(msg.decision)
    else:
        body = (msg.status,)
    if h.echoes and msg.kind not in _ECHOED:
        raise MessageError(DropReason.BAD_VALUE, f"a {msg.kind} message carries no echoes")
    table = SCHEMAS[msg.kind]
    values = (h.sender, h.epoch, h.seq, schema.ms(h.stamp_s), *body)
    fast = _FAST_ENCODE.get(msg.kind)
    fields = None if fast is None else fast(values)
    if fields is None:  # the table's walk: slower, and names what cannot go on the wire
        fields = schema.encode_body((*HEADER, *table.parts), values, _ROLE_SET)
    data: bytes = msgpack.packb({"v": SCHEMA_VERSION, "k": msg.kind, **fields},
                                use_single_float=table.single_float)  # fmt: skip
    return data


# ---------------------------------------------------------------------------------------------
# Decoding and validation

# The fast path: one generated pass per table over a well-formed message (obs and util;
# status has none). Anything it does not accept goes through the checked walk, which names
# the error; so the fast path only decides *faster*, never differently (tests compare both).
_FAST: Final = {
    kind: fast
    for kind, table in SCHEMAS.items()
    if (fast := schema.compile_fast((*HEADER, *table.parts), _ROLE_SET)) is not None
}


def _message(kind: str, v: tuple[Any, ...], now_s: float | None) -> Message:
    src, ep, seq, t_ms = v[:4]
    body = v[4:]
    if kind in _ECHOED:
        *rest, rows = body
        body = tuple(rest)
        header = Header(src, seq, t_ms / 1000.0, ep, tuple(Echo(*row) for row in rows))
    else:
        header = Header(src, seq, t_ms / 1000.0, ep)
    return _BUILD[kind](header, body, header.stamp_s if now_s is None else now_s)


def _fast(raw: dict[Any, Any], now_s: float | None) -> Message | None:
    """The message in a decoded map if the fast path accepts it (a valid obs or util)."""
    v, kind = raw.get("v"), raw.get("k")
    if type(v) is not int or v != SCHEMA_VERSION or type(kind) is not str:
        return None
    fast = _FAST.get(kind)
    if fast is None:
        return None
    values = fast(raw)
    return None if values is None else _message(kind, values, now_s)


def _decode_checked(raw: dict[Any, Any], now_s: float | None) -> Message:
    """The validators' way: slower, and names what is wrong."""
    version = schema.get(raw, "v", "")
    if isinstance(version, bool) or version != SCHEMA_VERSION:
        raise MessageError(DropReason.VERSION, f"schema version {version!r} != {SCHEMA_VERSION}")
    kind = schema.get(raw, "k", "")
    if kind not in KINDS:
        raise MessageError(DropReason.UNKNOWN_KIND, f"kind {kind!r}")
    head = schema.decode_checked(HEADER, raw, _ROLE_SET)
    body = schema.decode_checked(SCHEMAS[kind].parts, raw, _ROLE_SET)
    return _message(kind, head + body, now_s)


def decode(data: bytes, max_bytes: int = DEFAULT_MAX_BYTES, now_s: float | None = None) -> Message:
    """The message in `data`; raises MessageError (with the DropReason) for anything invalid.

    An observation's stamps are put on the receiver's clock when `now_s` (the receiver's
    time of receipt) is given: stamp = now_s - age; else on the sender's: t - age."""
    if len(data) > max_bytes:
        raise MessageError(DropReason.OVERSIZED, f"{len(data)} bytes > {max_bytes}")
    try:
        raw = msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=True)
    except (ValueError, TypeError, msgpack.UnpackException) as e:
        raise MessageError(DropReason.NOT_MSGPACK, f"{type(e).__name__}: {e}") from None
    if not isinstance(raw, dict):
        raise MessageError(DropReason.NOT_A_MAP, f"a {type(raw).__name__}, not a map")
    fast = _fast(raw, now_s)
    if fast is not None:
        return fast
    return _decode_checked(raw, now_s)


def schema_markdown() -> str:
    """The declared tables as one markdown table (docs/teamnet.md quotes it; a test checks
    that the page shows the tables as declared)."""
    lines = [
        "| message | field | type | range | meaning |",
        "|---|---|---|---|---|",
        f"| all | `v` | int | {SCHEMA_VERSION} | schema version |",
        f"| all | `k` | str | {', '.join(KINDS)} | kind (the key's topic) |",
    ]
    tables = [("all", Schema("header", HEADER, False)), *SCHEMAS.items()]
    for kind, table in tables:
        for path, kind_of, bounds, doc in schema.table_rows(table):
            lines.append(f"| {kind} | `{path}` | {kind_of} | {bounds} | {doc} |")
    return "\n".join(lines) + "\n"


def to_jsonable(data: bytes) -> Any:
    """Any msgpack payload as JSON-able data (for inspection: bytes become hex strings)."""
    return _jsonable(msgpack.unpackb(data, raw=False, strict_map_key=False))


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, bytes):
        return {"hex": v.hex()}
    if isinstance(v, msgpack.ExtType):
        return {"ext": v.code, "hex": v.data.hex()}
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v
