"""The LMS200 codec against SICK's telegram listing (tests/vectors/lms200.toml), and its
round trips as properties."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.errors import FrameError
from drivers.lms200 import codec
from drivers.lms200.codec import (
    ConfigBlock,
    LaserStatus,
    MeasuredValues,
    MeasuringMode,
    Mode,
    ModeStatus,
    Telegram,
    Units,
    Variant,
    crc16,
)
from tests.conftest import REPO

VECTORS = tomllib.loads((REPO / "tests" / "vectors" / "lms200.toml").read_text())


def wire(name_part: str) -> bytes:
    (v,) = [v for v in VECTORS["telegram"] if name_part in v["name"]]
    return bytes.fromhex(v["wire"])


@pytest.mark.parametrize("vector", VECTORS["telegram"], ids=lambda v: v["name"])
def test_vector_parses_and_re_encodes_byte_for_byte(vector: dict[str, str]) -> None:
    raw = bytes.fromhex(vector["wire"])
    t = Telegram.from_bytes(raw)
    assert t.to_bytes() == raw
    assert crc16(raw[:-2]) == raw[-2] | raw[-1] << 8
    assert t.from_device == (raw[1] == 0x80)
    assert t.length_field == raw[2] | raw[3] << 8


def test_crc_trace_of_worked_example_1() -> None:
    # protocols.md 5.3: the CRC after each byte of 02 00 02 00 20 25.
    raw = bytes.fromhex("02 00 02 00 20 25")
    trace = [codec.crc16_reference(raw[: i + 1]) for i in range(len(raw))]
    assert trace == [0x0002, 0x0204, 0x040A, 0x0A14, 0x1408, 0x0835]


def test_fast_crc_on_the_full_b0_vector() -> None:
    values = MeasuredValues(tuple(range(0, 7220, 20)), Units.MM)
    raw = codec.reply(codec.Response.VALUES, values.to_data()).to_bytes()
    assert len(raw) > 64  # the vectorised path
    assert crc16(raw[:-2]) == codec.crc16_reference(raw[:-2])


def test_crc_is_not_a_textbook_crc16() -> None:
    # CRC-16/ARC (poly 8005, reflected) of the same bytes differs: a library CRC would be wrong.
    import binascii

    raw = bytes.fromhex("02 00 02 00 20 25")
    assert crc16(raw) != binascii.crc_hqx(raw, 0)
    assert crc16(raw) == 0x0835


def test_printed_power_on_crc_typo_is_rejected() -> None:
    typo = VECTORS["crc_typo"][0]
    good = wire("power-on")
    assert good[-2:] == bytes.fromhex(typo["correct"])
    with pytest.raises(FrameError, match="CRC"):
        Telegram.from_bytes(good[:-2] + bytes.fromhex(typo["printed"]))


def test_misspelled_password_vector_is_not_the_password() -> None:
    t = Telegram.from_bytes(wire("misspelled"))
    assert t.data[1:] != codec.DEFAULT_PASSWORD
    assert codec.select_mode(Mode.INSTALLATION, codec.DEFAULT_PASSWORD).to_bytes() == wire(
        "worked example 2"
    )


@pytest.mark.parametrize(
    ("built", "name"),
    [
        (codec.select_mode(Mode.ON_REQUEST), "worked example 1"),
        (codec.select_mode(Mode.CONTINUOUS_ALL), "start continuous"),
        (codec.select_mode(Mode.TEST_PASSWORD, b"SICK_LMS"), "test password"),
        (codec.set_baud(500000), "500 kbaud"),
        (codec.set_baud(38400), "38400"),
        (codec.set_baud(19200), "19200"),
        (codec.set_baud(9600), "9600 baud"),
        (codec.set_variant(Variant(180, 50)), "variant 180/0.5"),
        (codec.set_variant(Variant(180, 100)), "variant 180/1"),
        (codec.set_variant(Variant(100, 25)), "variant 100/0.25"),
        (codec.request_values(), "request all values"),
        (codec.read_config(), "read config"),
        (codec.request(codec.Command.STATUS), "status (31)"),
        (codec.request(codec.Command.ERRORS), "errors (32)"),
        (codec.request(codec.Command.TYPE), "type (3A)"),
        (codec.request(codec.Command.INIT), "init/reset"),
        (codec.reply(codec.Response.RESET_ACK), "reset acknowledged"),
        (codec.reply(codec.Response.NOT_ACKNOWLEDGED), "not acknowledged"),
        (codec.reply(codec.Response.MODE, b"\x00"), "mode reply ok"),
    ],
)
def test_builders_produce_the_listing_bytes(built: Telegram, name: str) -> None:
    assert built.to_bytes() == wire(name)


def test_reply_parsers_on_listing_telegrams() -> None:
    assert codec.parse_mode_reply(Telegram.from_bytes(wire("mode reply ok"))) == ModeStatus.OK
    v = codec.parse_variant_reply(Telegram.from_bytes(wire("variant accepted")))
    assert v.accepted
    assert v.variant == Variant(180, 50)
    assert codec.parse_type(Telegram.from_bytes(wire("type reply"))) == "LMS200;301063;V02.10 "
    assert codec.parse_type(Telegram.from_bytes(wire("power-on"))).startswith("LMS200;30106")
    with pytest.raises(FrameError):
        codec.parse_mode_reply(Telegram.from_bytes(wire("variant accepted")))


def test_toy_b0_decodes_with_unit_bits_and_no_return() -> None:
    values = codec.parse_values_reply(Telegram.from_bytes(wire("toy B0")))
    assert values.values == (1000, 2500, 0x1FFF)
    assert values.units == Units.MM
    assert values.scan_index is None
    d = codec.decode_ranges(values.values, values.units, MeasuringMode.MM8_FIELDS_DAZZLE)
    assert d.range_m[:2].tolist() == [1.0, 2.5]
    assert math.isnan(d.range_m[2])
    assert d.error_code.tolist() == [0, 0, 0x1FFF]


def test_count_word_units_cm_and_partial_bits() -> None:
    data = MeasuredValues((150, 0x1FF7), Units.CM, partial=True, partial_index=2).to_data()
    count = data[0] | data[1] << 8
    assert count == 2 | 2 << 11 | 1 << 13 | 0 << 14
    back = MeasuredValues.from_data(data)
    assert back.partial
    assert back.partial_index == 2
    assert back.units == Units.CM
    d = codec.decode_ranges(back.values, back.units, MeasuringMode.MM8_FIELDS_DAZZLE)
    assert d.range_m[0] == pytest.approx(1.5)
    assert math.isnan(d.range_m[1])


def test_realtime_indices_are_read_when_present() -> None:
    data = MeasuredValues((1, 2, 3), Units.MM, scan_index=7, telegram_index=9).to_data()
    back = MeasuredValues.from_data(data)
    assert (back.scan_index, back.telegram_index) == (7, 9)
    with pytest.raises(FrameError, match="announces"):
        MeasuredValues.from_data(data + b"\x00")


@pytest.mark.parametrize("code", range(0x1FF7, 0x2000))
def test_every_error_code_is_no_return_never_a_distance(code: int) -> None:
    d = codec.decode_ranges((code, 0x1FF6), Units.MM, MeasuringMode.MM8_FIELDS_DAZZLE)
    assert math.isnan(d.range_m[0])
    assert d.error_code[0] == code
    assert d.range_m[1] == pytest.approx(8.182)  # the largest distance is still a distance


@pytest.mark.parametrize(
    ("mode", "word", "range_m", "flags"),
    [
        (MeasuringMode.MM8_FIELDS_DAZZLE, 0x8000 | 1234, 1.234, 0b100),  # dazzle
        (MeasuringMode.MM8_FIELDS_DAZZLE, 0x2000 | 1234, 1.234, 0b001),  # field A
        (MeasuringMode.MM8_REFLECTOR3, 0xE000 | 500, 0.5, 7),  # reflector level 7
        (MeasuringMode.MM16_REFLECTOR2, 0x4000 | 0x2000, 8.192, 1),  # 14-bit distance
        (MeasuringMode.MM16_FIELDS_AB, 0x3FF7, math.nan, 0),  # 16 m mode error code
        (MeasuringMode.MM32_REFLECTOR1, 0x8000 | 20000, 20.0, 1),  # 15-bit distance
        (MeasuringMode.MM32_FIELD_A, 0x7FFF, math.nan, 0),
        (MeasuringMode.IMMEDIATE, 0xC000, 49.152, 0),
    ],
)
def test_flag_bits_depend_on_measuring_mode(
    mode: MeasuringMode, word: int, range_m: float, flags: int
) -> None:
    d = codec.decode_ranges((word,), Units.MM, mode)
    if math.isnan(range_m):
        assert math.isnan(d.range_m[0])
    else:
        assert d.range_m[0] == pytest.approx(range_m)
    assert d.flags[0] == flags


def test_reflectivity_mode_gives_no_ranges() -> None:
    d = codec.decode_ranges((100, 200), Units.MM, MeasuringMode.REFLECTIVITY)
    assert np.isnan(d.range_m).all()
    assert d.flags.tolist() == [100, 200]


def test_encode_ranges_codes() -> None:
    words = codec.encode_ranges(
        np.array([1.0, math.inf, math.nan, 9.0, 8.1824]), Units.MM, MeasuringMode.MM8_FIELDS_DAZZLE
    )
    assert words.tolist() == [1000, 0x1FFF, 0x1FFF, 0x1FF7, 0x1FF6]


@pytest.mark.parametrize(
    ("variant", "count", "period_s"),
    [
        (Variant(180, 100), 181, 1 / 75),
        (Variant(180, 50), 361, 2 / 75),
        (Variant(100, 100), 101, 1 / 75),
        (Variant(100, 50), 201, 2 / 75),
        (Variant(100, 25), 401, 4 / 75),
    ],
)
def test_variants(variant: Variant, count: int, period_s: float) -> None:
    assert variant.valid
    assert variant.value_count == count
    assert variant.scan_period_s == pytest.approx(period_s)
    a = variant.angles_rad()
    assert len(a) == count
    assert a[0] == pytest.approx(-math.radians(variant.angle_deg / 2))
    assert a[-1] == pytest.approx(math.radians(variant.angle_deg / 2))


def test_scan_rate_of_the_default_variant_is_37_5() -> None:
    assert 1 / codec.VARIANT_180_HALF.scan_period_s == pytest.approx(37.5)


@pytest.mark.parametrize("bad", [Variant(180, 25), Variant(90, 50), Variant(180, 10)])
def test_invalid_variants(bad: Variant) -> None:
    assert not bad.valid
    with pytest.raises(ValueError, match="variant|0.25"):
        bad.validate()


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="no 57600"):
        codec.set_baud(57600)
    with pytest.raises(ValueError, match="8-byte"):
        codec.select_mode(Mode.INSTALLATION, b"short")
    with pytest.raises(ValueError, match="takes no password"):
        codec.select_mode(Mode.CONTINUOUS_ALL, b"SICK_LMS")
    with pytest.raises(ValueError, match="status"):
        Telegram(0x80, 0xA0, b"\x00")  # from the LMS but no status
    with pytest.raises(ValueError, match="status"):
        Telegram(0x00, 0x20, b"\x25", 0x10)
    with pytest.raises(ValueError, match="longer"):
        Telegram(0x00, 0x77, bytes(900))


@pytest.mark.parametrize(
    "raw",
    [
        b"",
        b"\x02\x00\x01",
        bytes.fromhex("03 00 02 00 20 25 35 08"),  # no STX
        bytes.fromhex("02 00 03 00 20 25 35 08"),  # length disagrees
        bytes.fromhex("02 00 02 00 20 25 35 09"),  # CRC
        codec.reply(0xA0).to_bytes()[:4] + b"\x01\x00" + b"\x10",  # too short for status
    ],
)
def test_from_bytes_raises_frame_error(raw: bytes) -> None:
    with pytest.raises(FrameError):
        Telegram.from_bytes(raw)


def test_status_block_round_trip_and_indices() -> None:
    s = LaserStatus(
        software_version="V02.10 ",
        operating_mode=0x24,
        status=0,
        variant_type=1,
        measuring_mode=0,
        variant=Variant(180, 50),
        baud_word=0x1234,
        permanent_baud=False,
        address=0,
        units=1,
        laser_on=True,
        boot_prom_version="V01.00 ",
    )
    data = s.to_data()
    assert len(data) == codec.STATUS_DATA_BYTES
    # Indices count from the command byte (protocols.md 6.5).
    assert data[8 - 1] == 0x24
    assert data[107 - 1 : 111 - 1] == bytes.fromhex("B4 00 32 00")
    assert data[122 - 1] == 1
    assert LaserStatus.from_data(data) == s
    t = codec.reply(codec.Response.STATUS, data)
    # Length 0x9A (6.1): 4 header + 154 + 2 CRC = 160 bytes; the reference's "161 bytes"
    # counts the raw ACK byte that precedes the telegram.
    assert t.length_field == 0x9A
    assert len(t.to_bytes()) == 160


def test_config_block_short_write_updates_only_the_bytes_present() -> None:
    block = ConfigBlock.factory(Units.CM)
    assert len(block.raw) == codec.CONFIG_BLOCK_BYTES
    assert block.units == Units.CM
    assert block.measuring_mode == MeasuringMode.MM8_FIELDS_DAZZLE
    update = bytes(block.with_units(Units.MM).with_measuring_mode(MeasuringMode(5)).raw[:7])
    merged = block.merged(update)
    assert merged.units == Units.MM
    assert merged.measuring_mode == MeasuringMode.MM32_REFLECTOR1
    assert merged.raw[7:] == block.raw[7:]
    bad = ConfigBlock(bytes(6) + b"\x07")
    with pytest.raises(FrameError):
        _ = bad.units


def test_full_b0_stream_telegram_is_732_bytes() -> None:
    values = MeasuredValues(tuple(range(361)), Units.MM)
    raw = codec.reply(codec.Response.VALUES, values.to_data()).to_bytes()
    assert len(raw) == 732
    assert raw[2:4] == bytes.fromhex("D6 02")


# -- properties -------------------------------------------------------------------------------

host_telegrams = st.builds(
    Telegram,
    address=st.integers(0, 0x7F),
    command=st.integers(0, 0xFF),
    data=st.binary(max_size=64),
    status=st.none(),
)
device_telegrams = st.builds(
    Telegram,
    address=st.integers(0x80, 0xFF),
    command=st.integers(0, 0xFF),
    data=st.binary(max_size=64),
    status=st.integers(0, 0xFF),
)


@given(st.binary(max_size=codec.MAX_TELEGRAM_BYTES + 20))
def test_fast_crc_equals_the_listings_byte_loop(data: bytes) -> None:
    assert crc16(data) == codec.crc16_reference(data)


@given(st.one_of(host_telegrams, device_telegrams))
def test_telegram_round_trip(t: Telegram) -> None:
    assert Telegram.from_bytes(t.to_bytes()) == t


@given(st.one_of(host_telegrams, device_telegrams), st.integers(0, 200), st.integers(0, 7))
def test_any_single_bit_flip_is_caught(t: Telegram, pos: int, bit: int) -> None:
    raw = bytearray(t.to_bytes())
    i = 4 + pos % (len(raw) - 4)  # flip a bit after the header (payload or CRC)
    raw[i] ^= 1 << bit
    with pytest.raises(FrameError):
        Telegram.from_bytes(bytes(raw))


@given(
    st.lists(st.integers(0, 0xFFFF), max_size=401),
    st.sampled_from([Units.CM, Units.MM]),
    st.booleans(),
    st.integers(0, 3),
    st.one_of(st.none(), st.integers(0, 255)),
)
def test_measured_values_round_trip(
    values: list[int], units: Units, partial: bool, index: int, scan_index: int | None
) -> None:
    m = MeasuredValues(
        tuple(values), units, partial, index, scan_index, None if scan_index is None else 3
    )
    assert MeasuredValues.from_data(m.to_data()) == m


@given(
    st.lists(st.floats(0.0, 8.18), min_size=1, max_size=50),
    st.sampled_from([Units.CM, Units.MM]),
)
def test_encode_decode_ranges_within_half_a_unit(ranges: list[float], units: Units) -> None:
    mode = MeasuringMode.MM8_FIELDS_DAZZLE
    words = codec.encode_ranges(np.array(ranges), units, mode)
    back = codec.decode_ranges(words, units, mode).range_m
    ok = ~np.isnan(back)
    assert np.all(np.abs(back[ok] - np.array(ranges)[ok]) <= units.metres / 2 + 1e-9)
    # A range is only ever lost as "above the maximum", never turned into a wrong distance.
    assert np.all(words[~ok] == 0x1FF7)


def test_units_metres() -> None:
    assert Units.MM.metres == 0.001
    assert Units.CM.metres == 0.01
    assert Path(__file__).name == "test_codec.py"


_MODES = [m for m in MeasuringMode if m != MeasuringMode.REFLECTIVITY]


@given(
    st.lists(st.integers(0, 0xFFFF), max_size=401),
    st.sampled_from(list(MeasuringMode)),
    st.sampled_from(list(Units)),
)
def test_compiled_decode_equals_the_numpy_one(
    words: list[int], mode: MeasuringMode, units: Units
) -> None:
    w = np.array(words, dtype=np.uint16)
    got = codec.decode_ranges(w, units, mode)
    want = codec.decode_ranges_reference(w, units, mode)
    assert np.array_equal(got.range_m, want.range_m, equal_nan=True)
    assert np.array_equal(got.flags, want.flags)
    assert np.array_equal(got.error_code, want.error_code)
    assert got.flags.dtype == want.flags.dtype
    assert got.error_code.dtype == np.uint16


@given(
    st.lists(
        st.floats(-1.0, 100.0) | st.sampled_from([math.nan, math.inf, -math.inf, 0.0005, 0.0015]),
        max_size=401,
    ),
    st.sampled_from(_MODES),
    st.sampled_from(list(Units)),
    st.booleans(),
)
def test_compiled_encode_equals_the_numpy_one(
    ranges: list[float], mode: MeasuringMode, units: Units, with_flags: bool
) -> None:
    r = np.array(ranges, dtype=np.float64)
    flags = np.arange(len(ranges), dtype=np.uint16) % 4 if with_flags else None
    got = codec.encode_ranges(r, units, mode, flags)
    want = codec.encode_ranges_reference(r, units, mode, flags)
    assert got.dtype == np.uint16
    assert np.array_equal(got, want)
