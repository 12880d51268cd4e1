"""The wire format: golden vectors, round trips, and every kind of bad input rejected."""

from __future__ import annotations

import math
import re
from typing import Any

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.model.geometry import Point, Pose2D
from csfd.model.reports import UtilityReport
from csfd.model.sensing import BallSighting
from csfd.model.world import BallEstimate, Observation, ObstacleEstimate, PoseEstimate
from csfd.modeling import ball
from csfd.modeling.world import PUBLISHED_PLAYERS, own_observation
from teamnet import keys
from teamnet.errors import DropReason, InvalidName, MessageError
from teamnet.messages import (
    MAX_EPOCH,
    MAX_OBSTACLES,
    MAX_SEQ,
    ROLES,
    Header,
    ObsMessage,
    StatusMessage,
    UtilMessage,
    decode,
    encode,
    to_jsonable,
)

# Our own format, so the vectors pin it: a change here is a wire-format change (bump `v`).
# Version 2's vectors are version 1's (88 a1 76 01 ...) with the map one entry longer
# (89), v = 2, and `ep` = 5 (a2 65 70 05) after `src`, edited by hand. The obs vector grew
# the pose's and the ball's covariances (additive: same version), re-encoded.
# All values are exact in float32, so the decoded message equals the original.
T = 100.0
OBS = Observation(
    "alpha",
    PoseEstimate(Pose2D(-1.5, 0.25, 0.5), 0.0625, 0.03125, T - 0.01),
    BallEstimate(Point(1.0, -0.5), 0.5, -0.25, 0.125, T - 0.03),
    (ObstacleEstimate(Point(2.0, 1.0), 0.25, 0.125, T - 0.02, "bravo"),),
    T,
)
OBS_HEX = (
    "89a17602a16ba36f6273a3737263a5616c706861a2657005a373657107a4745f6d73ce000186a0a4706f7365"
    "8ca3785f6dcabfc00000a3795f6dca3e800000a674685f726164ca3f000000a57378795f6dca3d800000a773"
    "74685f726164ca3d000000a66167655f6d730aa3637878ca3b800000a3637879ca00000000a3637874ca0000"
    "0000a3637979ca3b800000a3637974ca00000000a3637474ca3a800000a462616c6c89a3785f6dca3f800000"
    "a3795f6dcabf000000a676785f6d5f73ca3f000000a676795f6d5f73cabe800000a3735f6dca3e000000a661"
    "67655f6d731ea3637878ca3c800000a3637879ca00000000a3637979ca3c800000a46f62737486a3785f6d91"
    "ca40000000a3795f6d91ca3f800000a3725f6d91ca3e800000a3735f6d91ca3e000000a66167655f6d739114"
    "a46d61746591a5627261766f"
)
UTIL = UtilityReport(
    "alpha", {"active": -2.5, "strategic": -4.0, "support": -3.0}, "support", "active", T
)
UTIL_HEX = (
    "89a17602a16ba47574696ca3737263a5616c706861a2657005a373657108a4745f6d73ce000186a0a17583a6"
    "616374697665cac0200000a9737472617465676963cac0800000a7737570706f7274cac0400000a468656c64"
    "a7737570706f7274a477616e74a6616374697665"
)


def test_golden_obs_vector() -> None:
    data = encode(ObsMessage(Header("alpha", 7, T, 5), OBS))
    assert data.hex() == OBS_HEX
    msg = decode(bytes.fromhex(OBS_HEX))
    assert isinstance(msg, ObsMessage)
    assert msg.header == Header("alpha", 7, T, 5)
    assert msg.observation.pose.pose == OBS.pose.pose
    assert msg.observation.ball is not None
    assert OBS.ball is not None
    assert msg.observation.ball.position == OBS.ball.position
    assert msg.observation.obstacles[0].teammate == "bravo"
    # Stamps travel as whole-millisecond ages relative to t.
    assert msg.observation.pose.stamp_s == pytest.approx(T - 0.01, abs=1e-9)
    assert msg.observation.ball.stamp_s == pytest.approx(T - 0.03, abs=1e-9)


def test_golden_util_vector() -> None:
    data = encode(UtilMessage(Header("alpha", 8, T, 5), UTIL))
    assert data.hex() == UTIL_HEX
    msg = decode(data)
    assert isinstance(msg, UtilMessage)
    assert msg.report == UTIL


def test_typical_observation_fits_the_400_byte_budget() -> None:
    t = 86_400.0 * 30  # a month of uptime, a long sequence: the widest integers
    obst = tuple(
        ObstacleEstimate(Point(1.234 + i, -2.345), 0.25, 0.1, t - 0.2, None) for i in range(3)
    )
    obs = Observation(
        "charlie",
        PoseEstimate(Pose2D(-2.13, 1.234, 0.77), 0.05, 0.02, t - 0.2),
        BallEstimate(Point(1.5, -0.3), 0.4, -0.2, 0.03, t - 0.2),
        obst,
        t,
    )
    data = encode(ObsMessage(Header("charlie", 2**31, t), obs))
    assert len(data) <= 400


def test_the_largest_observation_a_robot_sends_fits_600_bytes() -> None:
    # The widest of everything: a 32-character name, the largest sequence and clock, ages
    # of a minute (3-byte integers), full covariances, the ball, and more players than the
    # robot publishes.
    name = "r" * 32
    t = 2.0**40  # ms beyond 2**32: a 9-byte integer, as wide as MAX_T_MS
    cov3 = (0.5, -0.25, 0.125, -0.25, 0.5, 0.0625, 0.125, 0.0625, 0.03125)
    pose = PoseEstimate(Pose2D(-2.13, 1.234, 0.77), 0.05, 0.02, t - 59.0, cov3)
    track, _ = ball.step(ball.BallTrack(), [BallSighting(Point(3.0, 0.5), 3.0, t - 0.1)],
                         pose, t)  # fmt: skip
    players = [ObstacleEstimate(Point(0.1 * i, -2.345), 0.25, 0.1, t - 59.0) for i in range(40)]
    obs = own_observation(name, pose, track, players, t)
    assert obs.ball is not None
    assert len(obs.obstacles) == PUBLISHED_PLAYERS
    data = encode(ObsMessage(Header(name, MAX_SEQ, t, MAX_EPOCH), obs))
    assert len(data) <= 600


def test_status_round_trip_and_json_view() -> None:
    status = {"state": "playing", "loop": {"overruns": 0, "period_s": 0.1}, "roles": ["a"]}
    data = encode(StatusMessage(Header("bravo", 1, 5.0), status))
    msg = decode(data)
    assert isinstance(msg, StatusMessage)
    assert msg.status == status
    assert to_jsonable(data)["st"] == status


def _raw(**changes: object) -> bytes:
    m = msgpack.unpackb(bytes.fromhex(UTIL_HEX))
    for k, v in changes.items():
        if v is _DELETE:
            del m[k]
        else:
            m[k] = v
    return msgpack.packb(m)


_DELETE = object()


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"", DropReason.NOT_MSGPACK),
        (b"\xc1", DropReason.NOT_MSGPACK),  # never-used msgpack byte
        (bytes.fromhex(UTIL_HEX)[:-3], DropReason.NOT_MSGPACK),  # truncated
        (bytes.fromhex(UTIL_HEX) + b"\x00garbage", DropReason.NOT_MSGPACK),  # trailing bytes
        (msgpack.packb([1, 2, 3]), DropReason.NOT_A_MAP),
        (_raw(v=1), DropReason.VERSION),  # version 1 had no epoch
        (_raw(v=3), DropReason.VERSION),
        (_raw(v=True), DropReason.VERSION),
        (_raw(v=_DELETE), DropReason.MISSING),
        (_raw(k="cmd"), DropReason.UNKNOWN_KIND),
        (_raw(src=_DELETE), DropReason.MISSING),
        (_raw(src=7), DropReason.BAD_TYPE),
        (_raw(src="al/pha"), DropReason.BAD_VALUE),
        (_raw(src="**"), DropReason.BAD_VALUE),
        (_raw(ep=_DELETE), DropReason.MISSING),
        (_raw(ep=-1), DropReason.BAD_VALUE),
        (_raw(ep=2**32), DropReason.BAD_VALUE),
        (_raw(ep=True), DropReason.BAD_TYPE),
        (_raw(seq=-1), DropReason.BAD_VALUE),
        (_raw(seq=2**32), DropReason.BAD_VALUE),
        (_raw(seq=1.0), DropReason.BAD_TYPE),
        (_raw(t_ms="now"), DropReason.BAD_TYPE),
        (_raw(u={"active": "high"}), DropReason.BAD_TYPE),
        (_raw(u={"active": float("nan")}), DropReason.BAD_VALUE),
        (_raw(u={"active": float("inf")}), DropReason.BAD_VALUE),
        (_raw(u={"attacker": 1.0}), DropReason.BAD_VALUE),
        (_raw(u=[1.0]), DropReason.BAD_TYPE),
        (_raw(held="keeper"), DropReason.BAD_VALUE),
        (_raw(want=3), DropReason.BAD_TYPE),
        (_raw(want=_DELETE), DropReason.MISSING),
    ],
)
def test_bad_messages_are_rejected_with_their_reason(data: bytes, reason: DropReason) -> None:
    with pytest.raises(MessageError) as e:
        decode(data)
    assert e.value.reason is reason


def _obs_raw(path: tuple[str, ...], value: object) -> bytes:
    m = msgpack.unpackb(bytes.fromhex(OBS_HEX))
    inner = m
    for k in path[:-1]:
        inner = inner[k]
    if value is _DELETE:
        del inner[path[-1]]
    else:
        inner[path[-1]] = value
    return msgpack.packb(m)


@pytest.mark.parametrize(
    ("path", "value", "reason"),
    [
        (("pose",), _DELETE, DropReason.MISSING),
        (("pose",), None, DropReason.BAD_TYPE),
        (("pose", "x_m"), 1e9, DropReason.BAD_VALUE),
        (("pose", "x_m"), True, DropReason.BAD_TYPE),
        (("pose", "sxy_m"), -0.1, DropReason.BAD_VALUE),
        (("pose", "age_ms"), -5, DropReason.BAD_VALUE),
        (("pose", "age_ms"), 0.5, DropReason.BAD_TYPE),
        (("ball", "vx_m_s"), 1e3, DropReason.BAD_VALUE),
        (("ball", "s_m"), _DELETE, DropReason.MISSING),
        (("obst", "x_m"), [1.0, 2.0], DropReason.BAD_VALUE),  # columns of unequal length
        (("obst", "mate"), "bravo", DropReason.BAD_TYPE),
        (("obst", "mate"), ["Bravo!"], DropReason.BAD_VALUE),
    ],
)
def test_bad_observation_fields(path: tuple[str, ...], value: object, reason: DropReason) -> None:
    with pytest.raises(MessageError) as e:
        decode(_obs_raw(path, value))
    assert e.value.reason is reason


def test_oversized_is_rejected_before_parsing() -> None:
    data = bytes.fromhex(OBS_HEX)
    with pytest.raises(MessageError) as e:
        decode(data, max_bytes=len(data) - 1)
    assert e.value.reason is DropReason.OVERSIZED
    assert decode(data, max_bytes=len(data)).kind == "obs"


def test_too_many_obstacles_cannot_be_sent_or_received() -> None:
    many = tuple(ObstacleEstimate(Point(0.0, 0.0), 0.2, 0.1, T) for _ in range(MAX_OBSTACLES + 1))
    obs = Observation("alpha", OBS.pose, None, many, T)
    with pytest.raises(MessageError):
        encode(ObsMessage(Header("alpha", 0, T), obs))
    n = MAX_OBSTACLES + 1
    m = msgpack.unpackb(bytes.fromhex(OBS_HEX))
    m["obst"] = {k: [v[0]] * n for k, v in m["obst"].items()}
    with pytest.raises(MessageError) as e:
        decode(msgpack.packb(m))
    assert e.value.reason is DropReason.BAD_VALUE


def test_values_that_cannot_go_on_the_wire() -> None:
    bad_pose = PoseEstimate(Pose2D(math.nan, 0.0, 0.0), 0.1, 0.1, T)
    with pytest.raises(MessageError):
        encode(ObsMessage(Header("alpha", 0, T), Observation("alpha", bad_pose, None, (), T)))
    with pytest.raises(MessageError):  # an observation of another robot under our name
        encode(ObsMessage(Header("bravo", 0, T), OBS))
    with pytest.raises(MessageError):
        encode(
            UtilMessage(
                Header("alpha", 0, T), UtilityReport("alpha", {"striker": 1.0}, None, None, T)
            )
        )
    with pytest.raises(MessageError):
        encode(StatusMessage(Header("alpha", 0, T), {"x": object()}))
    with pytest.raises(InvalidName):
        encode(UtilMessage(Header("Alpha", 0, T), UTIL))


@pytest.mark.parametrize(
    ("status", "named"),
    [
        ({"devices": {"laser": {"range_m": [1.0, math.nan]}}}, "st.devices.laser.range_m[1]"),
        ({"a": [{"b": object()}]}, "st.a[0].b is a object"),
        ({"a": {1: 2}}, "st.a has a non-string key"),
    ],
)
def test_a_status_that_cannot_go_on_the_wire_is_named_to_the_value(
    status: dict[object, object], named: str
) -> None:
    with pytest.raises(MessageError, match=re.escape(named)):
        encode(StatusMessage(Header("alpha", 0, T), status))  # type: ignore[arg-type]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_never_raise_anything_else(data: bytes) -> None:
    try:
        decode(data)
    except MessageError:
        pass


_json = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**63 - 1) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=10,
)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.text(max_size=5), _json, max_size=4))
def test_any_json_like_status_round_trips(status: dict[str, object]) -> None:
    msg = decode(encode(StatusMessage(Header("goalie", 3, 1.0), status)))
    assert isinstance(msg, StatusMessage)
    assert msg.status == status


_coord = st.floats(-50, 50, allow_nan=False, width=32)
_sigma = st.floats(0, 5, allow_nan=False, width=32)
_age = st.integers(0, 5000).map(lambda ms: ms / 1000.0)


@st.composite
def _observations(draw: st.DrawFn) -> Observation:
    t = draw(st.integers(10_000, 10**9)) / 1000.0
    pose = PoseEstimate(
        Pose2D(draw(_coord), draw(_coord), draw(st.floats(-3.0, 3.0, width=32))),
        draw(_sigma),
        draw(_sigma),
        t - draw(_age),
    )
    ball = draw(
        st.none()
        | st.builds(
            lambda x, y, vx, vy, s, a: BallEstimate(Point(x, y), vx, vy, s, t - a),
            _coord,
            _coord,
            _sigma,
            _sigma,
            _sigma,
            _age,
        )
    )
    obst = draw(
        st.lists(
            st.builds(
                lambda x, y, r, s, a, mate: ObstacleEstimate(Point(x, y), r, s, t - a, mate),
                _coord,
                _coord,
                _sigma,
                _sigma,
                _age,
                st.none() | st.sampled_from(["alpha", "bravo"]),
            ),
            max_size=MAX_OBSTACLES,
        )
    )
    return Observation("charlie", pose, ball, tuple(obst), t)


@settings(max_examples=200, deadline=None)
@given(_observations(), st.integers(0, 2**32 - 1))
def test_observations_round_trip(obs: Observation, seq: int) -> None:
    data = encode(ObsMessage(Header("charlie", seq, obs.stamp_s), obs))
    msg = decode(data)
    assert isinstance(msg, ObsMessage)
    got = msg.observation
    assert msg.header.seq == seq
    assert got.pose.pose == obs.pose.pose  # float32 values survive exactly
    assert got.pose.stamp_s == pytest.approx(obs.pose.stamp_s, abs=1e-6)
    assert (got.ball is None) == (obs.ball is None)
    assert [o.position for o in got.obstacles] == [o.position for o in obs.obstacles]
    assert [o.teammate for o in got.obstacles] == [o.teammate for o in obs.obstacles]
    # Encoding what we decoded gives the same bytes: nothing drifts through a relay.
    assert encode(ObsMessage(msg.header, got)) == data


def test_keys() -> None:
    assert keys.topic_key("csf", "alpha", "obs") == "csf/csf/alpha/obs"
    assert keys.alive_key("csf", "alpha") == "csf/csf/alpha/alive"
    assert keys.parse_key("csf/csf/alpha/util") == keys.ParsedKey("csf", "alpha", "util")
    for bad in ("csf/csf/alpha", "csf/csf/alpha/cmd", "x/csf/alpha/obs", "csf/c*/alpha/obs"):
        assert keys.parse_key(bad) is None
    with pytest.raises(InvalidName):
        keys.topic_key("csf", "a/b", "obs")


@pytest.mark.parametrize("vector", [OBS_HEX, UTIL_HEX], ids=["obs", "util"])
def test_every_truncation_and_any_garbage_around_a_message_is_rejected(vector: str) -> None:
    data = bytes.fromhex(vector)
    for n in range(len(data)):
        with pytest.raises(MessageError):
            decode(data[:n])
    for garbage in (b"\x00", b"\xff\xfe", b"\x93\x01\x02\x03"):
        with pytest.raises(MessageError):
            decode(garbage + data)
        with pytest.raises(MessageError):
            decode(data + garbage)


# The decoder's fast path must decide exactly like the validators: the same message for
# valid input, and no message where they reject (they then name the reason).
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**40), 2**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["alpha", "Bravo", "", "support", "x" * 40, "a/b"]),
    st.binary(max_size=3),
    st.just([]),
    st.just({}),
    st.lists(st.floats(-200, 200), max_size=3),
)
# Around the bounds (coordinates 100 m, angles 2 pi, speeds 20 m/s, ages 60000 ms), drawn
# as often as everything else together.
_BOUND_VALUES = [-100.5, -7.0, -1, 0, 0.5, 6.5, 7.0, 21.0, 99.0, 101.0, 60000, 60001]
_VALUES = st.one_of(st.sampled_from(_BOUND_VALUES), _SCALARS)
_TEMPLATES = [
    msgpack.unpackb(encode(ObsMessage(Header("alpha", 7, T, 5), OBS))),
    msgpack.unpackb(encode(UtilMessage(Header("alpha", 7, T, 5), UTIL))),
]


def _paths(v: object, prefix: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    out: list[tuple[object, ...]] = [prefix] if prefix else []
    if isinstance(v, dict):
        for k, x in v.items():
            out += _paths(x, (*prefix, k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            out += _paths(x, (*prefix, i))
    return out


@settings(max_examples=1500, deadline=None)
@given(st.data())
def test_the_fast_path_decides_like_the_validators(data: st.DataObject) -> None:
    from teamnet.messages import _decode_checked, _fast

    raw = msgpack.unpackb(msgpack.packb(data.draw(st.sampled_from(_TEMPLATES))))
    mutations = data.draw(st.integers(0, 3))
    for _ in range(mutations):
        path = data.draw(st.sampled_from(_paths(raw)))
        parent: Any = raw
        for step in path[:-1]:
            parent = parent[step]
        if data.draw(st.booleans()) or isinstance(parent, list):
            parent[path[-1]] = data.draw(_VALUES)
        else:
            del parent[path[-1]]
    now = data.draw(st.sampled_from([None, 500.0]))
    fast = _fast(raw, now)
    try:
        checked = _decode_checked(raw, now)
    except MessageError:
        assert fast is None
        return
    # Whatever the validators accept, the fast path decodes too (and alike): it exists for
    # every obs and util message, not only for the unmutated templates.
    assert fast == checked


def fast_path_decides_like_the_validators(
    template: object, path: tuple[object, ...], value: object
) -> None:
    """`template` with the item at `path` set to `value` (or, `value` _DELETE, removed from
    its mapping; a list item is not removed): the fast path decodes it as the validators
    do, and drops exactly what they refuse."""
    from teamnet.messages import _decode_checked, _fast

    raw = msgpack.unpackb(msgpack.packb(template))
    parent: Any = raw
    for step in path[:-1]:
        parent = parent[step]
    if value is _DELETE:
        if isinstance(parent, list):
            return
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    fast = _fast(raw, None)
    try:
        checked = _decode_checked(raw, None)
    except MessageError:
        assert fast is None, (path, value)
        return
    assert fast == checked, (path, value)


def test_the_fast_path_decides_like_the_validators_on_every_single_change() -> None:
    values: list[object] = [*_BOUND_VALUES, None, True, "alpha", "x" * 40, b"", [], {}, math.nan]
    for template in _TEMPLATES:
        for path in _paths(template):
            for value in [*values, _DELETE]:
                fast_path_decides_like_the_validators(template, path, value)


@settings(max_examples=200, deadline=None)
@given(_observations(), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1))
def test_the_generated_encoder_builds_what_the_table_walk_builds(
    obs: Observation, seq: int, epoch: int
) -> None:
    from teamnet import schema
    from teamnet.messages import _FAST_ENCODE, HEADER, OBS_SCHEMA, _obs_values

    values = ("charlie", epoch, seq, schema.ms(obs.stamp_s), *_obs_values(obs.stamp_s, obs))
    walked = schema.encode_body((*HEADER, *OBS_SCHEMA.parts), values, frozenset(ROLES))
    assert _FAST_ENCODE["obs"](values) == walked


def test_the_generated_encoder_refuses_what_the_table_walk_refuses() -> None:
    # Every value that cannot go on the wire makes the fast encoder give up, and the walk
    # then names it (encode raises MessageError either way).
    for bad in (math.nan, math.inf, -math.inf, 1e9, -1e9):
        pose = PoseEstimate(Pose2D(bad, 0.0, 0.0), 0.1, 0.1, T)
        with pytest.raises(MessageError):
            encode(ObsMessage(Header("alpha", 0, T), Observation("alpha", pose, None, (), T)))
