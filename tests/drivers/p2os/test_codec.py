"""The P2OS codec against the reference's byte vectors, plus property tests."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.errors import FrameError
from drivers.p2os import codec
from drivers.p2os.codec import (
    ClientCommand,
    ConfigPac,
    EncoderPac,
    Identity,
    Odometer,
    RawSip,
    decode_command,
    decode_config,
    decode_encoder,
    decode_identity,
    decode_packet,
    decode_sip,
    encode_command,
    encode_config,
    encode_encoder,
    encode_identity,
    encode_packet,
    encode_sip,
    unwrap_delta,
    unwrap_delta_15bit,
)
from drivers.p2os.commands import COMMAND_TABLE, COMMANDS, ArgType, Command
from drivers.p2os.models import ROBOT_MODELS, params_for

VECTORS = Path(__file__).resolve().parents[2] / "vectors" / "p2os.toml"


def h(s: str) -> bytes:
    return bytes.fromhex(s)


def load_vectors() -> list[dict[str, Any]]:
    with VECTORS.open("rb") as f:
        packets: list[dict[str, Any]] = tomllib.load(f)["packet"]
    return packets


@pytest.mark.parametrize("vec", load_vectors(), ids=lambda v: v["name"])
def test_reference_vectors_build_and_parse(vec: dict[str, Any]) -> None:
    body, wire = h(vec["body"]), h(vec["wire"])
    assert encode_packet(body) == wire
    assert decode_packet(wire) == body


def test_commands_build_the_reference_bytes() -> None:
    assert encode_command(Command.SYNC0) == h("FA FB 03 00 00 00")
    assert encode_command(Command.OPEN) == h("FA FB 03 01 00 01")
    assert encode_command(Command.OPEN, 1) == h("FA FB 06 01 3B 01 00 02 3B")
    assert encode_command(Command.ENABLE, 1) == h("FA FB 06 04 3B 01 00 05 3B")
    assert encode_command(Command.VEL, 200) == h("FA FB 06 0B 3B C8 00 D3 3B")
    assert encode_command(Command.RVEL, -30) == h("FA FB 06 15 1B 1E 00 33 1B")
    assert encode_command(Command.POLLING, b"\x01\x02") == h("FA FB 07 03 2B 02 01 02 05 2E")
    assert encode_command(Command.DIGOUT, 0x0101) == h("FA FB 06 1E 3B 01 01 1F 3C")


def test_argument_encodings() -> None:
    # Negative ints are magnitude with 0x1B, not two's complement.
    assert codec.int_arg(-1) == h("1B 01 00")
    assert codec.int_arg(0) == h("3B 00 00")
    assert codec.int_arg(32767) == h("3B FF 7F")
    # Two-byte arguments: 0x3B + the raw LE16 even when the high byte is >= 0x80 (Player form).
    assert codec.two_byte_arg(0xF6, 0x0A) == h("3B 0A F6")
    assert codec.str_arg(b"hi") == h("2B 02 68 69")
    with pytest.raises(ValueError, match="outside"):
        codec.int_arg(70000)
    with pytest.raises(ValueError, match="takes an argument"):
        encode_command(Command.VEL)
    with pytest.raises(TypeError):
        encode_command(Command.POLLING, 3)
    with pytest.raises(ValueError, match="unknown"):
        encode_command(99)


def test_decode_command_forms_a_server_must_accept() -> None:
    assert decode_command(h("01")) == ClientCommand(1)
    assert decode_command(h("01 3B 01 00")) == ClientCommand(1, 1)
    assert decode_command(h("07 3B")) == ClientCommand(7)  # Player's SETO: a bare type byte
    assert decode_command(h("15 1B 1E 00")) == ClientCommand(21, -30)
    assert decode_command(h("03 2B 02 01 02")) == ClientCommand(3, text=b"\x01\x02")
    assert decode_command(h("03 2B 03 01 02 00")) == ClientCommand(3, text=b"\x01\x02")
    # ARIA's VEL2 left -10, right +10: `20 1B F6 09` is the pattern 0xF60A in 16 bits.
    vel2 = decode_command(h("20 1B F6 09"))
    assert vel2.raw16 == 0xF60A
    assert vel2.name == "VEL2"


def test_command_table_is_complete_and_named_as_the_manual() -> None:
    numbers = {d.number for d in COMMAND_TABLE}
    assert numbers == {c.value for c in Command}
    assert COMMANDS[4].name == "ENABLE"
    assert COMMANDS[30].arg is ArgType.TWO_BYTES
    assert COMMANDS[3].arg is ArgType.STRING
    assert COMMANDS[0].name == "SYNC0 / PULSE"
    assert len(COMMAND_TABLE) == len(numbers)


def test_identity_vector() -> None:
    body = h("02 52 6F 62 6F 74 00 50 69 6F 6E 65 65 72 00 70 32 64 65 00")
    ident = decode_identity(body)
    assert ident == Identity("Robot", "Pioneer", "p2de")
    assert encode_identity(ident) == body
    with pytest.raises(FrameError):
        decode_identity(h("02 41 00"))


def test_standard_sip_vector_decodes_to_the_documented_values() -> None:
    body = decode_packet(
        h(
            "FA FB 1E 33 E8 03 F4 01 00 04 64 00 64 00 7D 00 00 00 04 01 00 00 01 00 D0 07"
            " 05 00 00 FF 00 45 FB"
        )
    )
    sip = decode_sip(body)
    assert sip == RawSip(
        status=0x33, xpos=1000, ypos=500, thpos=1024, lvel=100, rvel=100, battery=125,
        stall_bump=0, control=1024, flags=1, compass=0, sonars=((0, 2000),), anport=5,
        grip_state=0, analog=0, digin=0xFF, digout=0,
    )  # fmt: skip
    assert sip.moving
    assert sip.motors_enabled
    assert encode_sip(sip) == body
    p2de = params_for("p2de")
    assert codec.sip_heading_rad(sip, p2de) == pytest.approx(math.pi / 2)
    v, w = codec.sip_velocity(sip, p2de)
    assert v == pytest.approx(0.1)
    assert w == 0.0
    ((number, range_m),) = codec.sip_sonar_m(sip, p2de)
    assert number == 0
    assert range_m == pytest.approx(0.536)


def test_stall_and_bumper_bits_follow_the_parsers() -> None:
    base = RawSip(0x32, 0, 0, 0, 0, 0, 120, 0, 0, 0, 0)
    left = RawSip(**{**_fields(base), "stall_bump": 0x0001})
    right = RawSip(**{**_fields(base), "stall_bump": 0x0100})
    bumps = RawSip(**{**_fields(base), "stall_bump": 0xFE02})
    assert (left.left_stalled, left.right_stalled) == (True, False)
    assert (right.left_stalled, right.right_stalled) == (False, True)
    assert (bumps.rear_bumpers, bumps.front_bumpers) == (0x01, 0x7F)


def _fields(s: RawSip) -> dict[str, Any]:
    return {k: getattr(s, k) for k in RawSip.__slots__}


def test_short_or_foreign_sips_raise_frame_errors() -> None:
    with pytest.raises(FrameError):
        decode_sip(h("20 00"))
    with pytest.raises(FrameError):
        decode_sip(h("32 00 00"))
    good = encode_sip(RawSip(0x32, 0, 0, 0, 0, 0, 120, 0, 0, 0, 0, sonars=((1, 5),)))
    with pytest.raises(FrameError):
        decode_sip(good[:-1])


def test_conversion_factors_per_model() -> None:
    for sub in ("p2dx", "p2de", "p2ce", "p2at", "pion1m"):
        assert sub in ROBOT_MODELS
    assert params_for("P2DX").dist_conv_mm == 0.84
    assert params_for("p2at").dist_conv_mm == 1.32
    assert params_for("p2dx").angle_units_per_rev == 4096
    assert params_for("pion1m").angle_units_per_rev == 1024
    pion = params_for("pion1m")
    sip = RawSip(0x33, 0, 0, 256, 100, 100, 120, 0, 0, 1, 0)
    assert codec.sip_heading_rad(sip, pion) == pytest.approx(math.pi / 2)
    assert codec.sip_velocity(sip, pion)[0] == pytest.approx(0.25332)
    # omega = (r - l) * VelConv * DiffConv / 2
    turning = RawSip(0x33, 0, 0, 0, -100, 100, 120, 0, 0, 1, 0)
    assert codec.sip_velocity(turning, params_for("p2dx"))[1] == pytest.approx(200 * 0.0056 / 2)
    with pytest.raises(KeyError, match="known"):
        params_for("r2d2")


def test_unwrap_both_counter_widths() -> None:
    # The reference's checks (4.3).
    assert unwrap_delta(5, 32760) == 13
    assert unwrap_delta(3, 4090) == 9
    assert unwrap_delta_15bit(5, 32760) == 13
    assert unwrap_delta_15bit(3, 4090) == -4087  # ARIA misreads a 12-bit wrap
    assert unwrap_delta(4000, 4090) == -90


@given(
    start=st.integers(0, 0x7FFF),
    steps=st.lists(st.integers(-2047, 2047), max_size=60),
    modulus=st.sampled_from([4096, 32768]),
)
def test_odometer_follows_the_true_path_through_wraps(
    start: int, steps: list[int], modulus: int
) -> None:
    p = params_for("p2dx")
    odo = Odometer(p, max_step_mm=1e9)
    true = start % modulus
    odo.update(RawSip(0x32, true, 0, 0, 0, 0, 120, 0, 0, 0, 0))
    total = true
    for s in steps:
        total += s
        odo.update(RawSip(0x32, total % modulus, 0, 0, 0, 0, 120, 0, 0, 0, 0))
    assert odo.x_mm == pytest.approx(total * p.dist_conv_mm)


def test_odometer_ignores_impossible_jumps() -> None:
    odo = Odometer(params_for("p2dx"), max_step_mm=500.0)
    odo.update(RawSip(0x32, 100, 0, 0, 0, 0, 120, 0, 0, 0, 0))
    odo.update(RawSip(0x32, 1900, 0, 0, 0, 0, 120, 0, 0, 0, 0))  # 1.5 m in one SIP
    assert odo.jumps == 1
    assert odo.x_mm == pytest.approx(84.0)


def example_config() -> ConfigPac:
    return ConfigPac(
        "Pioneer", "p2dx", "DX001", 0, 360, 2200, 300, 2000, 1000, "alpha", 100, 0, 0, 0,
        1, 0, 110, 16570, 2000, 2, 200, 1, 400, 100, 500, 2200, 300, 300, 100, 50, 0, 300, 300,
        40, 10, 0,
    )  # fmt: skip


def test_config_packet_round_trip() -> None:
    cfg = example_config()
    body = encode_config(cfg)
    assert body[:8] == b"\x20Pioneer"
    assert decode_config(body) == cfg
    assert decode_packet(encode_packet(body)) == body
    with pytest.raises(FrameError):
        decode_config(body[:40])


def test_encoder_packet_round_trip() -> None:
    e = EncoderPac(-123456, 654321)
    assert decode_encoder(encode_encoder(e)) == e


# --- properties --------------------------------------------------------------------------------

u16 = st.integers(0, 0xFFFF)
s16 = st.integers(-0x8000, 0x7FFF)
u8 = st.integers(0, 0xFF)

sips = st.builds(
    RawSip,
    status=st.sampled_from(sorted(codec.STANDARD_SIP_TYPES)),
    xpos=u16, ypos=u16, thpos=s16, lvel=s16, rvel=s16, battery=u8, stall_bump=u16,
    control=s16, flags=u16, compass=u8,
    sonars=st.lists(st.tuples(u8, u16), max_size=16).map(tuple),
    anport=u8, grip_state=u8, analog=u8, digin=u8, digout=u8,
    extra=st.binary(max_size=20),
)  # fmt: skip


@given(sips)
def test_sip_round_trip(sip: RawSip) -> None:
    assert decode_sip(encode_sip(sip)) == sip


@given(st.binary(min_size=1, max_size=codec.MAX_BODY_BYTES))
def test_packet_round_trip(body: bytes) -> None:
    assert decode_packet(encode_packet(body)) == body


@given(
    st.sampled_from([d for d in COMMAND_TABLE if d.arg is ArgType.INT]), st.integers(-32767, 32767)
)
def test_int_command_round_trip(d: Any, value: int) -> None:
    assert decode_command(decode_packet(encode_command(d.number, value))) == ClientCommand(
        d.number, value
    )


@given(st.integers(0, 0xFFFF))
def test_two_byte_command_round_trip(pattern: int) -> None:
    cmd = decode_command(decode_packet(encode_command(Command.VEL2, pattern)))
    assert cmd.raw16 == pattern


@given(st.binary(max_size=120).filter(lambda b: b"\x00" not in b))
def test_string_command_round_trip(text: bytes) -> None:
    assert decode_command(decode_packet(encode_command(Command.TTY2, text))).text == text


@given(st.binary(min_size=1, max_size=60))
def test_decode_command_never_raises(body: bytes) -> None:
    decode_command(body)


@given(st.binary(max_size=80))
def test_decoders_raise_only_frame_errors(body: bytes) -> None:
    for fn in (decode_sip, decode_config, decode_identity, decode_encoder, decode_packet):
        try:
            fn(body)
        except FrameError:
            pass
