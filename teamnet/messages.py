"""The team's wire format: msgpack maps, one schema per topic, validated on receipt (sans-IO).

Every message is a msgpack map with this envelope:

| field | type | meaning |
|---|---|---|
| `v` | int | schema version (`SCHEMA_VERSION`); any other value is dropped |
| `k` | str | kind: `obs`, `util` or `status` (must match the key's topic) |
| `src` | str | the sending robot (must match the key's robot and be in the roster) |
| `seq` | int | per-sender, per-kind sequence number, 0 .. 2**32-1, +1 per message |
| `t_ms` | int | the sender's monotonic clock at sending, milliseconds |

Clocks of different robots are unrelated, so every stamp inside a message travels as an age
relative to `t_ms` (`age_ms` = t - stamp, an integer >= 0): a receiver puts the data on its
own clock as "received now, minus the age" (WLAN latency is ignored: a few ms against a
100 ms cycle).

Floats are sent as float32 (msgpack `use_single_float`): 1e-6 m resolution within a 10 m
field, and half the bytes; an `obs` with pose, ball and three obstacles is 285 bytes.

`obs` body: `pose` {x_m, y_m, th_rad, sxy_m (1-sigma position), sth_rad (1-sigma heading),
age_ms}; `ball` {x_m, y_m, vx_m_s, vy_m_s, s_m, age_ms} or nil; `obst` in columns {x_m: [..],
y_m: [..], r_m: [..], s_m: [..], age_ms: [..], mate: [str|nil ..]} (columns carry the unit
names once, not once per obstacle).

`util` body: `u` {role: utility} for the roles the robot can play (utilities are unitless
scores, higher is better), `held` the role it plays now or nil, `want` the role it wants to
switch to or nil.

`status` body: `st`, a map of JSON-like values (the daemon's status snapshot; floats in
double precision).

Unknown extra fields are ignored (additive changes need no version bump); a change of meaning
bumps `SCHEMA_VERSION`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import msgpack

from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.world import BallEstimate, Observation, ObstacleEstimate, PoseEstimate
from teamnet.errors import DropReason, MessageError
from teamnet.keys import NAME_PATTERN, check_name

SCHEMA_VERSION: Final = 1
# The roles a `util` message may name: the wire names of the one Role vocabulary.
ROLES: Final = tuple(role.value for role in Role)
MAX_OBSTACLES: Final = 16
# Plausibility bounds: nothing on or near a soccer field is farther than this from the centre.
MAX_COORD_M: Final = 100.0
MAX_SPEED_M_S: Final = 20.0
MAX_AGE_S: Final = 60.0
MAX_UTILITY: Final = 1e6
MAX_SEQ: Final = 2**32 - 1
# The status snapshot is nested JSON-like data; this bounds the recursion of its check.
MAX_STATUS_DEPTH: Final = 8
DEFAULT_MAX_BYTES: Final = 4096

Kind = Literal["obs", "util", "status"]


@dataclass(frozen=True, slots=True)
class Header:
    sender: str
    seq: int
    stamp_s: float  # the sender's clock (only ms resolution travels)


@dataclass(frozen=True, slots=True)
class ObsMessage:
    """A robot's observation. On decode, the stamps inside are on the sender's clock."""

    header: Header
    observation: Observation
    kind: Kind = field(default="obs", init=False)


@dataclass(frozen=True, slots=True)
class Utilities:
    """What a robot tells its teammates about roles (coordination's input and output)."""

    utilities: Mapping[str, float]  # role -> utility, higher is better
    held: str | None  # the role the robot plays now
    wanted: str | None  # the role it wants to change to (None: keep the one held)


@dataclass(frozen=True, slots=True)
class UtilMessage:
    header: Header
    util: Utilities
    kind: Kind = field(default="util", init=False)


@dataclass(frozen=True, slots=True)
class StatusMessage:
    header: Header
    status: Mapping[str, Any]
    kind: Kind = field(default="status", init=False)


Message = ObsMessage | UtilMessage | StatusMessage


# ---------------------------------------------------------------------------------------------
# Encoding


def _finite(value: float, what: str, lo: float, hi: float) -> float:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise MessageError(DropReason.BAD_VALUE, f"{what}={value!r} not in [{lo}, {hi}]")
    return float(value)


def _age(t_s: float, stamp_s: float, what: str) -> int:
    # Data stamped a little after t (same cycle, rounding to ms) counts as age 0.
    age_s = _finite(max(0.0, t_s - stamp_s), f"{what}.age_ms", 0.0, MAX_AGE_S)
    return _ms(age_s)


def _header_map(kind: Kind, h: Header) -> dict[str, Any]:
    check_name(h.sender, "sender")
    if not 0 <= h.seq <= MAX_SEQ:
        raise MessageError(DropReason.BAD_VALUE, f"seq={h.seq} not in [0, {MAX_SEQ}]")
    if not (math.isfinite(h.stamp_s) and h.stamp_s >= 0):
        raise MessageError(DropReason.BAD_VALUE, f"stamp_s={h.stamp_s!r} must be >= 0")
    return {"v": SCHEMA_VERSION, "k": kind, "src": h.sender, "seq": h.seq, "t_ms": _ms(h.stamp_s)}


def _ms(stamp_s: float) -> int:
    return int(round(stamp_s * 1000.0))


def _obs_body(t_s: float, o: Observation) -> dict[str, Any]:
    p = o.pose
    c = MAX_COORD_M
    body: dict[str, Any] = {
        "pose": {
            "x_m": _finite(p.pose.x_m, "pose.x_m", -c, c),
            "y_m": _finite(p.pose.y_m, "pose.y_m", -c, c),
            "th_rad": _finite(p.pose.theta_rad, "pose.th_rad", -2 * math.pi, 2 * math.pi),
            "sxy_m": _finite(p.sigma_xy_m, "pose.sxy_m", 0.0, c),
            "sth_rad": _finite(p.sigma_theta_rad, "pose.sth_rad", 0.0, 2 * math.pi),
            "age_ms": _age(t_s, p.stamp_s, "pose"),
        }
    }
    b = o.ball
    v = MAX_SPEED_M_S
    body["ball"] = (
        None
        if b is None
        else {
            "x_m": _finite(b.position.x_m, "ball.x_m", -c, c),
            "y_m": _finite(b.position.y_m, "ball.y_m", -c, c),
            "vx_m_s": _finite(b.vx_m_s, "ball.vx_m_s", -v, v),
            "vy_m_s": _finite(b.vy_m_s, "ball.vy_m_s", -v, v),
            "s_m": _finite(b.sigma_m, "ball.s_m", 0.0, c),
            "age_ms": _age(t_s, b.stamp_s, "ball"),
        }
    )
    obst = o.obstacles
    if len(obst) > MAX_OBSTACLES:
        raise MessageError(DropReason.BAD_VALUE, f"{len(obst)} obstacles > {MAX_OBSTACLES}")
    for ob in obst:
        if ob.teammate is not None:
            check_name(ob.teammate, "obstacle teammate")
    body["obst"] = {
        "x_m": [_finite(ob.position.x_m, "obst.x_m", -c, c) for ob in obst],
        "y_m": [_finite(ob.position.y_m, "obst.y_m", -c, c) for ob in obst],
        "r_m": [_finite(ob.radius_m, "obst.r_m", 0.0, c) for ob in obst],
        "s_m": [_finite(ob.sigma_m, "obst.s_m", 0.0, c) for ob in obst],
        "age_ms": [_age(t_s, ob.stamp_s, "obst") for ob in obst],
        "mate": [ob.teammate for ob in obst],
    }
    return body


def _util_body(u: Utilities) -> dict[str, Any]:
    for role in (*u.utilities, u.held, u.wanted):
        if role is not None and role not in ROLES:
            raise MessageError(DropReason.BAD_VALUE, f"role {role!r} is not one of {ROLES}")
    return {
        "u": {r: _finite(x, f"u.{r}", -MAX_UTILITY, MAX_UTILITY) for r, x in u.utilities.items()},
        "held": u.held,
        "want": u.wanted,
    }


def encode(msg: Message) -> bytes:
    """The wire bytes of a message; raises MessageError if a value cannot go on the wire."""
    head = _header_map(msg.kind, msg.header)
    if isinstance(msg, ObsMessage):
        if msg.observation.robot != msg.header.sender:
            raise MessageError(DropReason.FORGED, "observation.robot differs from the sender")
        head.update(_obs_body(msg.header.stamp_s, msg.observation))
    elif isinstance(msg, UtilMessage):
        head.update(_util_body(msg.util))
    else:
        _check_json_like(msg.status, "st", 0)
        head["st"] = dict(msg.status)
        # Status values (uptimes, counters as floats) keep double precision.
        status_data: bytes = msgpack.packb(head)
        return status_data
    data: bytes = msgpack.packb(head, use_single_float=True)
    return data


# ---------------------------------------------------------------------------------------------
# Decoding and validation


def _get(m: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in m:
        raise MessageError(DropReason.MISSING, f"{where}{key}")
    return m[key]


def _map(v: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(v, dict):
        raise MessageError(DropReason.BAD_TYPE, f"{where} must be a map")
    return v


def _num(m: Mapping[str, Any], key: str, where: str, lo: float, hi: float) -> float:
    v: Any = m.get(key)
    t = type(v)
    # The common case first and cheaply (bool is not int here; NaN fails the comparison).
    if (t is float or t is int) and lo <= v <= hi:
        return float(v)
    v = _get(m, key, where)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MessageError(DropReason.BAD_TYPE, f"{where}{key} must be a number")
    return _finite(float(v), f"{where}{key}", lo, hi)


def _int(m: Mapping[str, Any], key: str, lo: int, hi: int) -> int:
    v = _get(m, key, "")
    if isinstance(v, bool) or not isinstance(v, int):
        raise MessageError(DropReason.BAD_TYPE, f"{key} must be an integer")
    if not lo <= v <= hi:
        raise MessageError(DropReason.BAD_VALUE, f"{key}={v} not in [{lo}, {hi}]")
    return v


def _age_s(m: Mapping[str, Any], where: str) -> float:
    v = _get(m, "age_ms", where)
    if isinstance(v, bool) or not isinstance(v, int):
        raise MessageError(DropReason.BAD_TYPE, f"{where}age_ms must be an integer")
    if not 0 <= v <= MAX_AGE_S * 1000:
        raise MessageError(
            DropReason.BAD_VALUE, f"{where}age_ms={v} not in [0, {MAX_AGE_S * 1000:.0f}]"
        )
    return v / 1000.0


def _name(v: Any, where: str) -> str:
    if not isinstance(v, str):
        raise MessageError(DropReason.BAD_TYPE, f"{where} must be a string")
    try:
        return check_name(v, where)
    except ValueError as e:
        raise MessageError(DropReason.BAD_VALUE, str(e)) from None


def _role(v: Any, where: str) -> str | None:
    if v is None:
        return None
    if not isinstance(v, str):
        raise MessageError(DropReason.BAD_TYPE, f"{where} must be a string or nil")
    if v not in ROLES:
        raise MessageError(DropReason.BAD_VALUE, f"{where}={v!r} is not one of {ROLES}")
    return v


def _check_json_like(v: Any, where: str, depth: int) -> None:
    if depth > MAX_STATUS_DEPTH:
        raise MessageError(DropReason.BAD_VALUE, f"{where} nests deeper than {MAX_STATUS_DEPTH}")
    if isinstance(v, Mapping):
        for k, x in v.items():
            if not isinstance(k, str):
                raise MessageError(DropReason.BAD_TYPE, f"{where} has a non-string key")
            _check_json_like(x, f"{where}.{k}", depth + 1)
    elif isinstance(v, list | tuple):
        for i, x in enumerate(v):
            _check_json_like(x, f"{where}[{i}]", depth + 1)
    elif isinstance(v, float):
        if not math.isfinite(v):
            raise MessageError(DropReason.BAD_VALUE, f"{where} is not finite")
    elif not (v is None or isinstance(v, bool | int | str)):
        raise MessageError(DropReason.BAD_TYPE, f"{where} is a {type(v).__name__}")


def _decode_obs(m: Mapping[str, Any], h: Header, t: float) -> ObsMessage:
    c = MAX_COORD_M
    p = _map(_get(m, "pose", ""), "pose")
    pose = PoseEstimate(
        Pose2D(
            _num(p, "x_m", "pose.", -c, c),
            _num(p, "y_m", "pose.", -c, c),
            _num(p, "th_rad", "pose.", -2 * math.pi, 2 * math.pi),
        ),
        _num(p, "sxy_m", "pose.", 0.0, c),
        _num(p, "sth_rad", "pose.", 0.0, 2 * math.pi),
        t - _age_s(p, "pose."),
    )
    raw_ball = _get(m, "ball", "")
    ball = None
    if raw_ball is not None:
        b = _map(raw_ball, "ball")
        v = MAX_SPEED_M_S
        ball = BallEstimate(
            Point(_num(b, "x_m", "ball.", -c, c), _num(b, "y_m", "ball.", -c, c)),
            _num(b, "vx_m_s", "ball.", -v, v),
            _num(b, "vy_m_s", "ball.", -v, v),
            _num(b, "s_m", "ball.", 0.0, c),
            t - _age_s(b, "ball."),
        )
    o = _map(_get(m, "obst", ""), "obst")
    cols = {k: _get(o, k, "obst.") for k in ("x_m", "y_m", "r_m", "s_m", "age_ms", "mate")}
    for k, col in cols.items():
        if not isinstance(col, list):
            raise MessageError(DropReason.BAD_TYPE, f"obst.{k} must be a list")
    n = len(cols["x_m"])
    if n > MAX_OBSTACLES or any(len(col) != n for col in cols.values()):
        raise MessageError(DropReason.BAD_VALUE, "obst columns differ in length or are too long")
    obstacles = []
    for i in range(n):
        row = {k: col[i] for k, col in cols.items()}
        w = f"obst[{i}]."
        mate = row["mate"]
        obstacles.append(
            ObstacleEstimate(
                Point(_num(row, "x_m", w, -c, c), _num(row, "y_m", w, -c, c)),
                _num(row, "r_m", w, 0.0, c),
                _num(row, "s_m", w, 0.0, c),
                t - _age_s(row, w),
                None if mate is None else _name(mate, f"{w}mate"),
            )
        )
    return ObsMessage(h, Observation(h.sender, pose, ball, tuple(obstacles), t))


def _decode_util(m: Mapping[str, Any], h: Header) -> UtilMessage:
    u = _map(_get(m, "u", ""), "u")
    utilities: dict[str, float] = {}
    for role in u:
        _role(role, "u")
        utilities[role] = _num(u, role, "u.", -MAX_UTILITY, MAX_UTILITY)
    util = Utilities(
        utilities, _role(_get(m, "held", ""), "held"), _role(_get(m, "want", ""), "want")
    )
    return UtilMessage(h, util)


# The fast path: one pass over a well-formed obs or util message, with the same checks as
# the validators above inlined (type is float or int, never bool; NaN fails every bound).
# Anything it does not accept goes through those validators, which name the error; so the
# fast path only decides *faster*, never differently (tests compare both on mutated input).
_NUMBER: Final = (float, int)
_OBS_COLUMNS: Final = ("x_m", "y_m", "r_m", "s_m", "age_ms", "mate")
_ROLE_SET: Final = frozenset(ROLES)
_MAX_AGE_MS: Final = MAX_AGE_S * 1000
_name_ok = NAME_PATTERN.fullmatch


def _fast(raw: dict[Any, Any], now_s: float | None) -> Message | None:
    """The message in a decoded map if it is a valid obs or util message, else None."""
    try:
        v, kind, src, seq, t_ms = raw["v"], raw["k"], raw["src"], raw["seq"], raw["t_ms"]
    except KeyError:
        return None
    if not (
        type(v) is int
        and v == SCHEMA_VERSION
        and type(src) is str
        and _name_ok(src)
        and type(seq) is int
        and 0 <= seq <= MAX_SEQ
        and type(t_ms) is int
        and 0 <= t_ms <= 2**63 - 1
    ):
        return None
    header = Header(src, seq, t_ms / 1000.0)
    try:
        if kind == "obs":
            return _fast_obs(raw, header, header.stamp_s if now_s is None else now_s)
        if kind == "util":
            return _fast_util(raw, header)
    except (KeyError, TypeError):
        return None
    return None


def _fast_obs(m: dict[Any, Any], h: Header, t: float) -> ObsMessage | None:
    c, tau, num, max_age = MAX_COORD_M, 2 * math.pi, _NUMBER, _MAX_AGE_MS
    p = m["pose"]
    if type(p) is not dict:
        return None
    x, y, th, sxy, sth, age = p["x_m"], p["y_m"], p["th_rad"], p["sxy_m"], p["sth_rad"], p["age_ms"]
    if not (
        type(x) in num
        and -c <= x <= c
        and type(y) in num
        and -c <= y <= c
        and type(th) in num
        and -tau <= th <= tau
        and type(sxy) in num
        and 0.0 <= sxy <= c
        and type(sth) in num
        and 0.0 <= sth <= tau
        and type(age) is int
        and 0 <= age <= max_age
    ):
        return None
    pose = PoseEstimate(
        Pose2D(float(x), float(y), float(th)), float(sxy), float(sth), t - age / 1000.0
    )
    b = m["ball"]
    ball = None
    if b is not None:
        if type(b) is not dict:
            return None
        bx, by, bs, age = b["x_m"], b["y_m"], b["s_m"], b["age_ms"]
        vx, vy = b["vx_m_s"], b["vy_m_s"]
        vm = MAX_SPEED_M_S
        if not (
            type(bx) in num
            and -c <= bx <= c
            and type(by) in num
            and -c <= by <= c
            and type(vx) in num
            and -vm <= vx <= vm
            and type(vy) in num
            and -vm <= vy <= vm
            and type(bs) in num
            and 0.0 <= bs <= c
            and type(age) is int
            and 0 <= age <= max_age
        ):
            return None
        ball = BallEstimate(
            Point(float(bx), float(by)), float(vx), float(vy), float(bs), t - age / 1000.0
        )
    o = m["obst"]
    if type(o) is not dict:
        return None
    cols = [o[k] for k in _OBS_COLUMNS]
    n = len(cols[0])
    if n > MAX_OBSTACLES or any(type(col) is not list or len(col) != n for col in cols):
        return None
    obstacles = []
    for ox, oy, r, s, age, mate in zip(*cols, strict=True):
        if not (
            type(ox) in num
            and -c <= ox <= c
            and type(oy) in num
            and -c <= oy <= c
            and type(r) in num
            and 0.0 <= r <= c
            and type(s) in num
            and 0.0 <= s <= c
            and type(age) is int
            and 0 <= age <= max_age
            and (mate is None or (type(mate) is str and _name_ok(mate)))
        ):
            return None
        obstacles.append(
            ObstacleEstimate(
                Point(float(ox), float(oy)), float(r), float(s), t - age / 1000.0, mate
            )
        )
    return ObsMessage(h, Observation(h.sender, pose, ball, tuple(obstacles), t))


def _fast_util(m: dict[Any, Any], h: Header) -> UtilMessage | None:
    u, held, want = m["u"], m["held"], m["want"]
    roles = _ROLE_SET
    if (
        type(u) is not dict
        or not (held is None or held in roles)
        or not (want is None or want in roles)
    ):
        return None
    lim = MAX_UTILITY
    utilities: dict[str, float] = {}
    for role, x in u.items():
        if not (role in roles and type(x) in _NUMBER and -lim <= x <= lim):
            return None
        utilities[role] = float(x)
    return UtilMessage(h, Utilities(utilities, held, want))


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


def _decode_checked(raw: dict[Any, Any], now_s: float | None) -> Message:
    """The validators' way: slower, and names what is wrong."""
    version = _get(raw, "v", "")
    if isinstance(version, bool) or version != SCHEMA_VERSION:
        raise MessageError(DropReason.VERSION, f"schema version {version!r} != {SCHEMA_VERSION}")
    kind = _get(raw, "k", "")
    if kind not in ("obs", "util", "status"):
        raise MessageError(DropReason.UNKNOWN_KIND, f"kind {kind!r}")
    header = Header(
        _name(_get(raw, "src", ""), "src"),
        _int(raw, "seq", 0, MAX_SEQ),
        _int(raw, "t_ms", 0, 2**63 - 1) / 1000.0,
    )
    if kind == "obs":
        return _decode_obs(raw, header, header.stamp_s if now_s is None else now_s)
    if kind == "util":
        return _decode_util(raw, header)
    st = _map(_get(raw, "st", ""), "st")
    _check_json_like(st, "st", 0)
    return StatusMessage(header, st)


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
