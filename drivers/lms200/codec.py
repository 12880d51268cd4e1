"""SICK LMS200 telegrams, sans-IO: framing, CRC, the command set and the B0 measured values.

Everything here is pure: bytes in, frozen values out, and back. No asyncio, no serial.
Section numbers refer to docs/reference/protocols.md (SICK-TL is SICK's "LMS2xx Telegram
listing", whose page numbers that reference cites).

Direction is carried by the address byte: a telegram to the LMS has an address 0x00-0x7F and no
status byte; a telegram from the LMS has address 0x80 + its address and ends in a status byte
before the CRC (5.1).
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt
from numba import njit

from drivers.errors import FrameError
from drivers.lms200._kernels import decode_words, encode_words
from drivers.lms200._kernels import warm_up as kernels_warm_up

# Re-exported: the settings are the codec's vocabulary too (kept apart for a light config).
from drivers.lms200.settings import BAUD_RATES as BAUD_RATES
from drivers.lms200.settings import MIRROR_PERIOD_S as MIRROR_PERIOD_S
from drivers.lms200.settings import POWER_ON_BAUD as POWER_ON_BAUD
from drivers.lms200.settings import Units as Units
from drivers.lms200.settings import Variant as Variant

FloatArray = npt.NDArray[np.float64]

STX = 0x02  # start of every telegram (5.1)
ACK = 0x06  # single raw byte: a telegram with our address and a good CRC was received (5.2)
NAK = 0x15  # single raw byte: our address but a bad CRC; wait >= 30 ms before resending (5.2)
REPLY_ADDRESS_BIT = 0x80  # the LMS answers from 0x80 + its address (5.1)
CRC_POLY = 0x8005  # SICK's generator polynomial, used in SICK's own non-textbook way (5.3)
MAX_TELEGRAM_BYTES = 812  # the largest response the LMS sends (5.1: 401 values give 812)
# The length field counts command + data (+ status from the LMS); the frame adds STX, address,
# the two length bytes and the two CRC bytes.
FRAME_OVERHEAD_BYTES = 6
MAX_LENGTH_FIELD = MAX_TELEGRAM_BYTES - FRAME_OVERHEAD_BYTES
HEALTHY_STATUS = 0x10  # status byte of a healthy LMS200 (type 6, no error) (5.1)
BITS_PER_BYTE_ON_LINE = 10  # 8N1: start bit, 8 data bits, stop bit (5.1)
DEFAULT_PASSWORD = b"SICK_LMS"  # installation-mode password, factory default (6.1)


def crc16_reference(data: bytes | bytearray | memoryview) -> int:
    """SICK's CRC16 over `data` (STX up to the last data or status byte), as in SICK-TL p.107.

    Not a textbook CRC-16: each step shifts (XORing the polynomial in when bit 15 falls out) and
    then XORs in the previous byte (high) with the current byte (low) (5.3). This byte loop is
    the listing's algorithm; crc16() computes the same value faster for long telegrams.
    """
    crc = 0
    prev = 0
    for b in data:
        top = crc & 0x8000
        crc = (crc << 1) & 0xFFFF
        if top:
            crc ^= CRC_POLY
        crc ^= (prev << 8) | b
        prev = b
    return crc


# The listing's byte loop itself, compiled (over a uint8 array; the tests hold it to the
# interpreted loop).
_crc16_kernel = cast(
    "Callable[[npt.NDArray[np.uint8]], int]", njit(cache=True, nogil=True)(crc16_reference)
)


_COMPILED_CRC_MIN_BYTES = 16  # below this the plain loop costs less than the call


def crc16(data: bytes | bytearray | memoryview) -> int:
    """SICK's CRC16 (see crc16_reference); compiled for all but the shortest telegrams (every
    scan's 700-odd bytes are checked twice, by the simulated LMS and by the driver)."""
    if len(data) < _COMPILED_CRC_MIN_BYTES:
        return crc16_reference(data)
    return int(_crc16_kernel(np.frombuffer(data, dtype=np.uint8)))


def warm_up() -> None:
    """Load (or on a cold cache, compile) the codec's kernels before the first telegram (the
    client and the simulator call this when they are made)."""
    data = bytes(_COMPILED_CRC_MIN_BYTES)
    crc16(data)
    crc16(bytearray(data))
    kernels_warm_up()


def line_time_s(n_bytes: int, baud: int) -> float:
    """How long `n_bytes` occupy an 8N1 line at `baud`."""
    return n_bytes * BITS_PER_BYTE_ON_LINE / baud


# ---------------------------------------------------------------------------------------------
# Commands, responses and sub-commands (6.1), in the telegram listing's terms


class Command(enum.IntEnum):
    """Host -> LMS command bytes."""

    INIT = 0x10  # initialise and reset; answered 91h, then 90h after the reboot
    SELECT_MODE = 0x20  # operating mode / baud rate; answered A0h
    REQUEST_VALUES = 0x30  # measured values on request (mode 25h); answered B0h
    STATUS = 0x31  # status; answered B1h (152 data bytes)
    ERRORS = 0x32  # error/test telegram; answered B2h
    TYPE = 0x3A  # LMS type string; answered BAh
    VARIANT = 0x3B  # angular range and resolution; answered BBh
    PERMANENT_BAUD = 0x66  # whether the baud rate survives a power cycle; answered E6h
    READ_CONFIG = 0x74  # read the configuration block; answered F4h
    WRITE_CONFIG = 0x77  # write the configuration block (installation mode); answered F7h


class Response(enum.IntEnum):
    """LMS -> host response bytes: command + 0x80, except for the reset and the power-on."""

    POWER_ON = 0x90  # unsolicited, with the type string, after power-on or reset
    RESET_ACK = 0x91  # the answer to 10h, before the unit reboots
    NOT_ACKNOWLEDGED = 0x92  # a well-framed but logically wrong command
    MODE = 0xA0
    VALUES = 0xB0
    STATUS = 0xB1
    ERRORS = 0xB2
    MEAN_VALUES = 0xB6  # mode 26h: means of n scans (STB _parseSickScanProfileB6)
    SUBRANGE_VALUES = 0xB7  # mode 27h: the values of a subrange (STB _parseSickScanProfileB7)
    TYPE = 0xBA
    VARIANT = 0xBB
    PERMANENT_BAUD = 0xE6
    CONFIG = 0xF4
    WRITE_CONFIG = 0xF7


def response_to(command: int) -> int:
    """The response code the LMS answers `command` with (6.1)."""
    return Response.RESET_ACK if command == Command.INIT else command | 0x80


class Mode(enum.IntEnum):
    """Sub-commands of 20h: operating modes and baud rates (SICK-TL pp.40-44)."""

    INSTALLATION = 0x00  # followed by the 8-byte password
    DIAGNOSTIC = 0x10
    MIN_PER_SEGMENT = 0x20
    MIN_PER_SEGMENT_ON_OBJECT = 0x21
    MIN_VERTICAL = 0x22
    MIN_VERTICAL_ON_OBJECT = 0x23
    CONTINUOUS_ALL = 0x24  # all values, continuously: the B0 stream
    ON_REQUEST = 0x25  # values only on request (factory default, power-on mode)
    MEAN_CONTINUOUS = 0x26
    SUBRANGE_CONTINUOUS = 0x27
    MEAN_SUBRANGE = 0x28
    WITH_FIELD_DATA = 0x29
    PARTIAL_SCANS = 0x2A
    PARTIAL_SCANS_REFLECTIVITY = 0x2B
    MIN_IN_SUBRANGE = 0x2C
    NAVIGATION = 0x2E
    TEST_PASSWORD = 0x30  # followed by the 8-byte password; does not change the mode
    BAUD_38400 = 0x40
    BAUD_19200 = 0x41
    BAUD_9600 = 0x42
    BAUD_500000 = 0x48
    RANGE_REFLECTIVITY = 0x50  # LMS2xx-S14 only


BAUD_MODES: dict[int, Mode] = {
    9600: Mode.BAUD_9600,
    19200: Mode.BAUD_19200,
    38400: Mode.BAUD_38400,
    500000: Mode.BAUD_500000,
}


class ModeStatus(enum.IntEnum):
    """The data byte of A0h (SICK-TL Table 7-19 with its typo fixed, 5.4)."""

    OK = 0x00
    WRONG_PASSWORD = 0x01
    LMS_FAULT = 0x02


class MeasuringMode(enum.IntEnum):
    """Offset 5 of the configuration block: what the value words' top bits mean (6.3, 6.4)."""

    MM8_FIELDS_DAZZLE = 0x00  # 13-bit distance; bit 13 field A, 14 field B, 15 dazzle
    MM8_REFLECTOR3 = 0x01  # 13-bit distance; bits 13-15 an 8-level reflector value
    MM8_FIELDS_ABC = 0x02  # 13-bit distance; bits 13-15 fields A, B, C
    MM16_REFLECTOR2 = 0x03  # 14-bit distance; bits 14-15 reflector
    MM16_FIELDS_AB = 0x04  # 14-bit distance; bits 14-15 fields A, B
    MM32_REFLECTOR1 = 0x05  # 15-bit distance; bit 15 reflector
    MM32_FIELD_A = 0x06  # 15-bit distance; bit 15 field A
    IMMEDIATE = 0x0F  # 16-bit distance, no flags
    REFLECTIVITY = 0x3F  # 16-bit reflectivity instead of a range

    @property
    def distance_bits(self) -> int:
        if self in (MeasuringMode.IMMEDIATE, MeasuringMode.REFLECTIVITY):
            return 16
        if self in (MeasuringMode.MM32_REFLECTOR1, MeasuringMode.MM32_FIELD_A):
            return 15
        if self in (MeasuringMode.MM16_REFLECTOR2, MeasuringMode.MM16_FIELDS_AB):
            return 14
        return 13

    @property
    def first_error_code(self) -> int:
        """The smallest value word that is an error code, not a distance (6.4, Table 10-13).

        0x1FF7-0x1FFF in the 8 m modes; the 16 and 32 m modes use the same low nibbles on
        0x3FFx and 0x7FFx; for the 16-bit modes we assume 0xFFF7-0xFFFF likewise.
        """
        return (1 << self.distance_bits) - 9


class ErrorCode(enum.IntEnum):
    """Special values in the distance bits, 8 m modes (Table 10-13); never a distance."""

    ABOVE_MAXIMUM = 0x1FF7
    CHANNEL1_ERROR = 0x1FFA
    LOW_SNR = 0x1FFB
    OVERFLOW = 0x1FFD
    DAZZLED = 0x1FFE
    NO_ECHO = 0x1FFF


# ---------------------------------------------------------------------------------------------
# The telegram


@dataclass(frozen=True, slots=True)
class Telegram:
    """One framed telegram. `status` is None exactly for host -> LMS telegrams (address < 0x80)."""

    address: int
    command: int
    data: bytes = b""
    status: int | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.address <= 0xFF or not 0 <= self.command <= 0xFF:
            raise ValueError("address and command are bytes")
        if self.from_device != (self.status is not None):
            raise ValueError("telegrams from the LMS (address >= 0x80) and only they carry status")
        if self.status is not None and not 0 <= self.status <= 0xFF:
            raise ValueError("status is a byte")
        if self.length_field > MAX_LENGTH_FIELD:
            raise ValueError(f"telegram longer than {MAX_TELEGRAM_BYTES} bytes")

    @property
    def from_device(self) -> bool:
        return bool(self.address & REPLY_ADDRESS_BIT)

    @property
    def length_field(self) -> int:
        return 1 + len(self.data) + (0 if self.status is None else 1)

    def to_bytes(self) -> bytes:
        body = bytearray((STX, self.address))
        body += struct.pack("<H", self.length_field)
        body.append(self.command)
        body += self.data
        if self.status is not None:
            body.append(self.status)
        body += struct.pack("<H", crc16(body))
        return bytes(body)

    @classmethod
    def from_bytes(cls, raw: bytes) -> Telegram:
        """Parse exactly one whole telegram; FrameError on any fault."""
        if len(raw) < FRAME_OVERHEAD_BYTES + 1 or raw[0] != STX:
            raise FrameError("not a telegram: too short or no STX")
        (length,) = struct.unpack_from("<H", raw, 2)
        if len(raw) != FRAME_OVERHEAD_BYTES - 2 + length + 2:
            raise FrameError(f"length field {length} does not match {len(raw)} bytes")
        (crc,) = struct.unpack_from("<H", raw, len(raw) - 2)
        if crc != crc16(raw[:-2]):
            raise FrameError("CRC mismatch")
        return cls.from_checked_bytes(raw)

    @classmethod
    def from_checked_bytes(cls, raw: bytes) -> Telegram:
        """Parse a telegram whose framing and CRC the caller has already checked (the framer)."""
        address = raw[1]
        payload = raw[4:-2]
        if address & REPLY_ADDRESS_BIT:
            if len(payload) < 2:
                raise FrameError("a telegram from the LMS needs a command and a status byte")
            return cls(address, payload[0], bytes(payload[1:-1]), payload[-1])
        return cls(address, payload[0], bytes(payload[1:]))

    def describe(self) -> str:
        return f"{self.command:02X}h[{len(self.data)}]"


def request(command: int, data: bytes = b"", address: int = 0) -> Telegram:
    """A host -> LMS telegram."""
    return Telegram(address, command, data)


def reply(
    command: int, data: bytes = b"", address: int = 0, status: int = HEALTHY_STATUS
) -> Telegram:
    """An LMS -> host telegram from the LMS at `address`."""
    return Telegram(address | REPLY_ADDRESS_BIT, command, data, status)


# ---------------------------------------------------------------------------------------------
# Command builders (host side)


def select_mode(mode: Mode, password: bytes | None = None, address: int = 0) -> Telegram:
    """20h: change operating mode; installation and password test take the 8-byte password."""
    if mode in (Mode.INSTALLATION, Mode.TEST_PASSWORD):
        if password is None or len(password) != 8:
            raise ValueError("installation mode and the password test need an 8-byte password")
        return request(Command.SELECT_MODE, bytes((mode,)) + password, address)
    if password is not None:
        raise ValueError(f"mode {mode.name} takes no password")
    return request(Command.SELECT_MODE, bytes((mode,)), address)


def set_baud(baud: int, address: int = 0) -> Telegram:
    """20h 4xh: change the baud rate; the answer comes at the old rate (6.1)."""
    try:
        return select_mode(BAUD_MODES[baud], address=address)
    except KeyError:
        raise ValueError(f"the LMS200 has no {baud} baud rate (only {BAUD_RATES})") from None


VARIANT_180_HALF = Variant(180, 50)  # the LMS200's default and what the robots use (6.1)

# A B0h telegram besides its values: the frame, the command and status bytes, the count word.
_B0_FIXED_BYTES = FRAME_OVERHEAD_BYTES + 2 + 2
REALTIME_INDEX_BYTES = 2  # scan index and telegram index, with availability bit 1 (6.3)


def values_telegram_bytes(value_count: int, realtime_indices: bool = False) -> int:
    """The length on the line of a B0h with `value_count` values: 732 for 361 (6.4)."""
    return _B0_FIXED_BYTES + 2 * value_count + (REALTIME_INDEX_BYTES if realtime_indices else 0)


def fits_one_telegram(variant: Variant, realtime_indices: bool) -> bool:
    """Whether a whole scan of `variant` fits the LMS's 812-byte limit (5.1). 401 values with
    real-time indices would need 814: the LMS has no such telegram."""
    return values_telegram_bytes(variant.value_count, realtime_indices) <= MAX_TELEGRAM_BYTES


def set_variant(variant: Variant, address: int = 0) -> Telegram:
    return request(
        Command.VARIANT, struct.pack("<HH", variant.angle_deg, variant.resolution_cdeg), address
    )


@dataclass(frozen=True, slots=True)
class VariantReply:
    accepted: bool
    variant: Variant


def parse_variant_reply(t: Telegram) -> VariantReply:
    _expect(t, Response.VARIANT, 5)
    angle, res = struct.unpack_from("<HH", t.data, 1)
    return VariantReply(t.data[0] == 0x01, Variant(angle, res))


def parse_variant_request(t: Telegram) -> Variant:
    _expect(t, Command.VARIANT, 4)
    angle, res = struct.unpack_from("<HH", t.data, 0)
    return Variant(angle, res)


def parse_mode_reply(t: Telegram) -> ModeStatus:
    _expect(t, Response.MODE, 1)
    try:
        return ModeStatus(t.data[0])
    except ValueError:
        raise FrameError(f"A0h with unknown status {t.data[0]:02X}h") from None


def parse_type(t: Telegram) -> str:
    """BAh (and the 90h power-on telegram): the ASCII type string such as 'LMS200;30106'."""
    if t.command not in (Response.TYPE, Response.POWER_ON):
        raise FrameError(f"expected BAh or 90h, got {t.describe()}")
    return t.data.decode("ascii", errors="replace")


def _expect(t: Telegram, command: int, min_data: int) -> None:
    if t.command != command:
        raise FrameError(f"expected {command:02X}h, got {t.describe()}")
    if len(t.data) < min_data:
        raise FrameError(f"{command:02X}h needs {min_data} data bytes, got {len(t.data)}")


# ---------------------------------------------------------------------------------------------
# The configuration block (74h / 77h / F4h / F7h), 6.3

CONFIG_BLOCK_BYTES = 34  # the full 77h block (SICK-TL Table 7-123)
CONFIG_OFFSET_AVAILABILITY = 4
CONFIG_OFFSET_MEASURING_MODE = 5
CONFIG_OFFSET_UNITS = 6
AVAILABILITY_REALTIME_INDICES = 0x02  # bit 1: append scan and telegram indices to B0 (6.3)
# Factory values for the first 12 bytes (6.3); the contours etc. after them are left zero.
FACTORY_CONFIG_HEAD = bytes.fromhex("0000 46 00 00 00 00 00 00 02 02 02")


@dataclass(frozen=True, slots=True)
class ConfigBlock:
    """The LMS configuration block: raw bytes after the command byte, with named accessors."""

    raw: bytes

    def __post_init__(self) -> None:
        if not CONFIG_OFFSET_UNITS < len(self.raw) <= CONFIG_BLOCK_BYTES:
            raise ValueError(f"a config block has 7 to {CONFIG_BLOCK_BYTES} bytes")

    @classmethod
    def factory(cls, units: Units = Units.MM) -> ConfigBlock:
        raw = bytearray(FACTORY_CONFIG_HEAD + bytes(CONFIG_BLOCK_BYTES - len(FACTORY_CONFIG_HEAD)))
        raw[CONFIG_OFFSET_UNITS] = units
        return cls(bytes(raw))

    @property
    def measuring_mode(self) -> MeasuringMode:
        try:
            return MeasuringMode(self.raw[CONFIG_OFFSET_MEASURING_MODE])
        except ValueError:
            raise FrameError(f"unknown measuring mode {self.raw[5]:02X}h") from None

    @property
    def units(self) -> Units:
        value = self.raw[CONFIG_OFFSET_UNITS]
        if value not in (Units.CM, Units.MM):
            raise FrameError(f"unknown units byte {value:02X}h")
        return Units(value)

    @property
    def realtime_indices(self) -> bool:
        return bool(self.raw[CONFIG_OFFSET_AVAILABILITY] & AVAILABILITY_REALTIME_INDICES)

    def with_units(self, units: Units) -> ConfigBlock:
        raw = bytearray(self.raw)
        raw[CONFIG_OFFSET_UNITS] = units
        return ConfigBlock(bytes(raw))

    def with_measuring_mode(self, mode: MeasuringMode) -> ConfigBlock:
        raw = bytearray(self.raw)
        raw[CONFIG_OFFSET_MEASURING_MODE] = mode
        return ConfigBlock(bytes(raw))

    def merged(self, update: bytes) -> ConfigBlock:
        """This block with its first len(update) bytes replaced (a short 77h, 6.2)."""
        return ConfigBlock(update[:CONFIG_BLOCK_BYTES] + self.raw[len(update) :])


def read_config(address: int = 0) -> Telegram:
    return request(Command.READ_CONFIG, b"", address)


def write_config(block: ConfigBlock, address: int = 0) -> Telegram:
    """77h: needs installation mode; writes EEPROM, so send it only when F4h differs (7.2)."""
    return request(Command.WRITE_CONFIG, block.raw, address)


def parse_config_reply(t: Telegram) -> ConfigBlock:
    _expect(t, Response.CONFIG, CONFIG_OFFSET_UNITS + 1)
    return ConfigBlock(t.data[:CONFIG_BLOCK_BYTES])


def parse_write_config_reply(t: Telegram) -> tuple[bool, ConfigBlock]:
    _expect(t, Response.WRITE_CONFIG, CONFIG_OFFSET_UNITS + 2)
    return t.data[0] == 0x01, ConfigBlock(t.data[1 : 1 + CONFIG_BLOCK_BYTES])


# ---------------------------------------------------------------------------------------------
# The B1h status telegram (6.5): indices count from the command byte (index 0)

STATUS_DATA_BYTES = 152


@dataclass(frozen=True, slots=True)
class LaserStatus:
    """The fields of B1h that drivers use (6.5)."""

    software_version: str
    operating_mode: int
    status: int
    variant_type: int
    measuring_mode: int
    variant: Variant
    baud_word: int  # raw: the reference does not give its encoding, so nothing interprets it
    permanent_baud: bool
    address: int
    units: int
    laser_on: bool
    boot_prom_version: str

    def to_data(self) -> bytes:
        d = bytearray(STATUS_DATA_BYTES + 1)  # index 0 is the command byte slot
        d[1:8] = self.software_version.encode("ascii")[:7].ljust(7)
        d[8] = self.operating_mode
        d[9] = self.status
        d[18] = self.variant_type
        d[102] = self.measuring_mode
        struct.pack_into("<HH", d, 107, self.variant.angle_deg, self.variant.resolution_cdeg)
        struct.pack_into("<H", d, 116, self.baud_word)
        d[119] = int(self.permanent_baud)
        d[120] = self.address
        d[122] = self.units
        d[123] = int(self.laser_on)
        d[124:131] = self.boot_prom_version.encode("ascii")[:7].ljust(7)
        return bytes(d[1:])

    @classmethod
    def from_data(cls, data: bytes) -> LaserStatus:
        if len(data) < STATUS_DATA_BYTES:
            raise FrameError(f"B1h needs {STATUS_DATA_BYTES} data bytes, got {len(data)}")
        d = b"\x00" + data  # so that the indices read as in the listing

        angle, res = struct.unpack_from("<HH", d, 107)
        (baud_word,) = struct.unpack_from("<H", d, 116)
        return cls(
            software_version=d[1:8].decode("ascii", errors="replace"),
            operating_mode=d[8],
            status=d[9],
            variant_type=d[18],
            measuring_mode=d[102],
            variant=Variant(angle, res),
            baud_word=baud_word,
            permanent_baud=bool(d[119]),
            address=d[120],
            units=d[122],
            laser_on=bool(d[123]),
            boot_prom_version=d[124:131].decode("ascii", errors="replace"),
        )


def parse_status_reply(t: Telegram) -> LaserStatus:
    _expect(t, Response.STATUS, STATUS_DATA_BYTES)
    return LaserStatus.from_data(t.data)


# ---------------------------------------------------------------------------------------------
# The B0h measured values (6.4)

COUNT_MASK = 0x03FF  # bits 0-9: number of values (STB masks 10 bits; Player's 0x3F is wrong)
PARTIAL_INDEX_SHIFT = 11  # bits 11-12: partial-scan index in interlaced output
PARTIAL_FLAG = 0x2000  # bit 13: 1 = a partial (interlaced) scan
UNITS_SHIFT = 14  # bits 14-15: units


@dataclass(frozen=True, slots=True)
class MeasuredValues:
    """A decoded B0h telegram in device terms: raw 16-bit value words and the count word."""

    values: tuple[int, ...]
    units: Units
    partial: bool = False
    partial_index: int = 0
    scan_index: int | None = None  # real-time indices, present if availability bit 1 is set
    telegram_index: int | None = None

    def to_data(self) -> bytes:
        count = (
            len(self.values)
            | (self.partial_index & 0x3) << PARTIAL_INDEX_SHIFT
            | (PARTIAL_FLAG if self.partial else 0)
            | int(self.units) << UNITS_SHIFT
        )
        out = struct.pack(f"<H{len(self.values)}H", count, *self.values)
        if self.scan_index is not None:
            out += bytes((self.scan_index & 0xFF, (self.telegram_index or 0) & 0xFF))
        return out

    @classmethod
    def from_data(cls, data: bytes) -> MeasuredValues:
        if len(data) < 2:
            raise FrameError("B0h without a count word")
        (count,) = struct.unpack_from("<H", data, 0)
        n = count & COUNT_MASK
        unit_bits = count >> UNITS_SHIFT
        if unit_bits == 3:
            raise FrameError("B0h count word has the reserved units 11b")
        extra = len(data) - 2 - 2 * n
        if extra not in (0, 2):
            raise FrameError(f"B0h announces {n} values but carries {len(data) - 2} bytes")
        values = np.frombuffer(data, dtype="<u2", count=n, offset=2)
        scan_index = telegram_index = None
        if extra == 2:
            scan_index, telegram_index = data[-2], data[-1]
        return cls(
            values=tuple(values.tolist()),
            units=Units(unit_bits),
            partial=bool(count & PARTIAL_FLAG),
            partial_index=(count >> PARTIAL_INDEX_SHIFT) & 0x3,
            scan_index=scan_index,
            telegram_index=telegram_index,
        )


def request_values(address: int = 0) -> Telegram:
    """30h 01h: all values, once (mode 25h)."""
    return request(Command.REQUEST_VALUES, b"\x01", address)


# ---------------------------------------------------------------------------------------------
# Modes 26h (mean values, B6h), 27h (a subrange, B7h) and 2Ah (partial scans, B0h). protocols.md
# lists the modes (6.1) but not these layouts; they are those a public LMS2xx host library
# parses (STB SickLMS2xx.cc: _switchSickOperatingMode, _parseSickScanProfileB6/B7/B0).
# The number of scans a mean may span: SICK-TL's own limits are not in our reference; these
# are the simulator's (one byte on the wire; 1 would be no mean at all).
MEAN_SCANS_MIN = 2
MEAN_SCANS_MAX = 250


def select_mean_mode(scans: int, address: int = 0) -> Telegram:
    """20h 26h n: continuous B6h, each the mean of `scans` scans."""
    if not MEAN_SCANS_MIN <= scans <= MEAN_SCANS_MAX:
        raise ValueError(f"a mean spans {MEAN_SCANS_MIN}..{MEAN_SCANS_MAX} scans, not {scans}")
    return request(Command.SELECT_MODE, bytes((Mode.MEAN_CONTINUOUS, scans)), address)


def select_subrange_mode(first: int, last: int, address: int = 0) -> Telegram:
    """20h 27h first last (LE16, 1-based value indices, 1..401): continuous B7h."""
    if not 1 <= first <= last <= MAX_VALUES:
        raise ValueError(f"a subrange is 1 <= first <= last <= {MAX_VALUES}, not {first}..{last}")
    data = bytes((Mode.SUBRANGE_CONTINUOUS,)) + struct.pack("<HH", first, last)
    return request(Command.SELECT_MODE, data, address)


MAX_VALUES = 401  # the most values a scan has (100 deg at 0.25 deg)


@dataclass(frozen=True, slots=True)
class MeanValues:
    """A B6h telegram: the mean of `scans` scans, then the values as in B0h."""

    scans: int
    values: MeasuredValues

    def to_data(self) -> bytes:
        return bytes((self.scans,)) + self.values.to_data()

    @classmethod
    def from_data(cls, data: bytes) -> MeanValues:
        if len(data) < 3:
            raise FrameError("B6h without its scan count and count word")
        return cls(scans=data[0], values=MeasuredValues.from_data(data[1:]))


@dataclass(frozen=True, slots=True)
class SubrangeValues:
    """A B7h telegram: the subrange's first and last value indices (1-based), then the
    values as in B0h."""

    first: int
    last: int
    values: MeasuredValues

    def to_data(self) -> bytes:
        return struct.pack("<HH", self.first, self.last) + self.values.to_data()

    @classmethod
    def from_data(cls, data: bytes) -> SubrangeValues:
        if len(data) < 6:
            raise FrameError("B7h without its indices and count word")
        first, last = struct.unpack_from("<HH", data, 0)
        values = MeasuredValues.from_data(data[4:])
        if len(values.values) != last - first + 1:
            raise FrameError(f"B7h {first}..{last} carries {len(values.values)} values")
        return cls(first=first, last=last, values=values)


def parse_mean_reply(t: Telegram) -> MeanValues:
    _expect(t, Response.MEAN_VALUES, 3)
    return MeanValues.from_data(t.data)


def parse_subrange_reply(t: Telegram) -> SubrangeValues:
    _expect(t, Response.SUBRANGE_VALUES, 6)
    return SubrangeValues.from_data(t.data)


def parse_values_reply(t: Telegram) -> MeasuredValues:
    _expect(t, Response.VALUES, 2)
    return MeasuredValues.from_data(t.data)


@dataclass(frozen=True, slots=True)
class DecodedRanges:
    """Value words turned into SI: ranges in metres (NaN = no return) and the flag bits."""

    range_m: FloatArray
    flags: npt.NDArray[np.uint16]  # the bits above the distance bits, shifted down
    error_code: npt.NDArray[np.uint16]  # the 0x1FFx-style code where no return, else 0


def decode_ranges(
    words: npt.NDArray[np.uint16] | tuple[int, ...], units: Units, mode: MeasuringMode
) -> DecodedRanges:
    """Split value words by the measuring mode (6.4); error codes become NaN, never a distance.

    In mode 3Fh the words carry reflectivity, not range: every range is NaN and the
    reflectivity is returned as the flags. Compiled (drivers.lms200._kernels); the same as
    decode_ranges_reference.
    """
    w = np.ascontiguousarray(words, dtype=np.uint16)
    if mode == MeasuringMode.REFLECTIVITY:
        return decode_ranges_reference(w, units, mode)
    rng, flags, error_code = decode_words(
        w, mode.distance_bits, mode.first_error_code, units.metres
    )
    return DecodedRanges(rng, flags, error_code)


def decode_ranges_reference(
    words: npt.NDArray[np.uint16] | tuple[int, ...], units: Units, mode: MeasuringMode
) -> DecodedRanges:
    """decode_ranges in numpy, the readable version (the tests hold the compiled one to it).

    In mode 3Fh the words carry reflectivity, not range: every range is NaN and the
    reflectivity is returned as the flags.
    """
    w = np.asarray(words, dtype=np.uint16)
    bits = mode.distance_bits
    if mode == MeasuringMode.REFLECTIVITY:
        nan = np.full(w.shape, math.nan)
        return DecodedRanges(nan, w.copy(), np.zeros_like(w))
    mask = np.uint16((1 << bits) - 1)
    dist = w & mask
    flags = (w >> np.uint16(bits)).astype(np.uint16) if bits < 16 else np.zeros_like(w)
    invalid = dist >= mode.first_error_code
    rng = dist.astype(np.float64) * units.metres
    rng[invalid] = math.nan
    return DecodedRanges(rng, flags, np.where(invalid, dist, 0).astype(np.uint16))


def encode_ranges(
    range_m: FloatArray,
    units: Units,
    mode: MeasuringMode,
    flags: npt.NDArray[np.uint16] | None = None,
) -> npt.NDArray[np.uint16]:
    """The inverse for a simulated LMS: metres to value words, rounded to the unit.

    NaN or inf becomes NO_ECHO (0x1FFF-style); a finite range the distance bits cannot hold
    becomes ABOVE_MAXIMUM (0x1FF7-style). Compiled (drivers.lms200._kernels); the same as
    encode_ranges_reference.
    """
    if mode == MeasuringMode.REFLECTIVITY:
        raise ValueError("mode 3Fh carries reflectivity, not ranges")
    bits = mode.distance_bits
    r = np.ascontiguousarray(range_m, dtype=np.float64).ravel()
    words = encode_words(r, units.metres, mode.first_error_code, (1 << bits) - 1)
    if flags is not None and bits < 16:
        words = words | (np.asarray(flags, dtype=np.int64).ravel() << bits)
    return words.astype(np.uint16).reshape(np.shape(range_m))


def encode_ranges_reference(
    range_m: FloatArray,
    units: Units,
    mode: MeasuringMode,
    flags: npt.NDArray[np.uint16] | None = None,
) -> npt.NDArray[np.uint16]:
    """encode_ranges in numpy, the readable version (the tests hold the compiled one to it).

    NaN or inf becomes NO_ECHO (0x1FFF-style); a finite range the distance bits cannot hold
    becomes ABOVE_MAXIMUM (0x1FF7-style).
    """
    if mode == MeasuringMode.REFLECTIVITY:
        raise ValueError("mode 3Fh carries reflectivity, not ranges")
    bits = mode.distance_bits
    first_error = mode.first_error_code
    no_echo = (1 << bits) - 1
    r = np.asarray(range_m, dtype=np.float64)
    finite = np.isfinite(r)
    counts = np.zeros(r.shape, dtype=np.int64)
    counts[finite] = np.rint(np.clip(r[finite], 0.0, None) / units.metres).astype(np.int64)
    words = np.where(finite, np.where(counts >= first_error, first_error, counts), no_echo)
    if flags is not None and bits < 16:
        words = words | (np.asarray(flags, dtype=np.int64) << bits)
    return words.astype(np.uint16)
