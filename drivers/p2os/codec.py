"""The P2OS codec, sans-IO: packets, checksums, command arguments, SIPs, CONFIGpac, SYNC2.

Everything here is a pure function of bytes (docs/reference/protocols.md sections 1-4).
Device units (position units, angle units, mm/s, volts x 10) stay in `RawSip`; `sip_*`
functions and `Odometer` convert them to SI with a model's `RobotParams`.

Packet: FA FB, count N = len(body) + 2, body, checksum (big-endian; the only big-endian field).
Checksum (1.2): the sum of the body's 16-bit words taken high byte first, kept to 16 bits, and an
odd last byte XORed (not added) into the low byte.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from drivers.errors import FrameError
from drivers.p2os.commands import COMMANDS, ArgTag, ArgType, Command
from drivers.p2os.models import RobotParams

HEADER = b"\xfa\xfb"
# The count byte counts body + 2 checksum bytes; a body has at least one byte (1.1).
MIN_COUNT = 3
# Receivers reject larger counts at once (7.1); TCM2-MAN: the count is below 201.
MAX_COUNT = 200
# Keep every packet we build under 200 bytes in total (1.1; Player refuses more).
MAX_PACKET_BYTES = 200
# A packet besides its body: the two header bytes, the count and the two checksum bytes.
PACKET_OVERHEAD_BYTES = 5
MAX_BODY_BYTES = MAX_PACKET_BYTES - PACKET_OVERHEAD_BYTES

# Standard SIP types (4.1): Player accepts 0x30-0x34, ARIA 0x32 (stopped) and 0x33 (moving).
SIP_STOPPED = 0x32
SIP_MOVING = 0x33
STANDARD_SIP_TYPES = frozenset(range(0x30, 0x35))
CONFIG_PAC = 0x20
ENCODER_PAC = 0x90
SYNC2_REPLY = 0x02

# An ARGINT/ARGNINT value is a 16-bit magnitude.
MAX_INT_ARG = 0xFFFF


def checksum(body: bytes) -> int:
    """The P2OS checksum of a packet body (1.2)."""
    c = 0
    n = len(body) - (len(body) & 1)
    for i in range(0, n, 2):
        c = (c + (body[i] << 8) + body[i + 1]) & 0xFFFF
    if len(body) & 1:
        c ^= body[-1]
    return c


def encode_packet(body: bytes) -> bytes:
    """Frame a body: header, count, body, checksum."""
    if not body:
        raise FrameError("a P2OS packet body has at least one byte")
    if len(body) > MAX_BODY_BYTES:
        raise FrameError(f"body of {len(body)} bytes; a packet must stay under 200 bytes")
    return HEADER + bytes([len(body) + 2]) + body + checksum(body).to_bytes(2, "big")


def decode_packet(packet: bytes) -> bytes:
    """The body of exactly one whole packet; FrameError on any fault."""
    if len(packet) < 3 + MIN_COUNT or packet[:2] != HEADER:
        raise FrameError("not a P2OS packet (header or length)")
    count = packet[2]
    if not MIN_COUNT <= count <= MAX_COUNT or len(packet) != 3 + count:
        raise FrameError(f"count byte {count} does not match {len(packet)} bytes")
    body = packet[3:-2]
    if checksum(body) != int.from_bytes(packet[-2:], "big"):
        raise FrameError("bad checksum")
    return body


# ---------------------------------------------------------------------------------------------
# Client commands


def int_arg(value: int) -> bytes:
    """0x3B + LE16 value, or 0x1B + LE16 |value| for negatives (1.3; not two's complement)."""
    if not -MAX_INT_ARG <= value <= MAX_INT_ARG:
        raise ValueError(f"P2OS int argument {value} outside +-{MAX_INT_ARG}")
    tag = ArgTag.ARGINT if value >= 0 else ArgTag.ARGNINT
    return bytes([tag]) + abs(value).to_bytes(2, "little")


def two_byte_arg(high: int, low: int) -> bytes:
    """Two raw bytes as 0x3B + LE16(high << 8 | low), the Player form (section 3)."""
    if not (0 <= high <= 0xFF and 0 <= low <= 0xFF):
        raise ValueError(f"bytes out of range: {high}, {low}")
    return bytes([ArgTag.ARGINT, low, high])


def str_arg(text: bytes) -> bytes:
    """0x2B + a length byte + the characters (no NUL)."""
    if len(text) > MAX_BODY_BYTES - 3:
        raise ValueError(f"string argument of {len(text)} bytes is too long")
    return bytes([ArgTag.ARGSTR, len(text)]) + text


def encode_command(cmd: int, arg: int | bytes | None = None) -> bytes:
    """A whole client packet for `cmd` with the argument its table entry says it takes.

    INT commands take an int (negative values are sent as magnitude with 0x1B); TWO_BYTES
    commands take the 16-bit pattern (high byte << 8 | low byte); STRING commands take bytes;
    NONE commands nothing. OPEN/CLOSE may also be given an int (as ARIA sends `OPEN 1`).
    """
    d = COMMANDS.get(cmd)
    if d is None:
        raise ValueError(f"unknown P2OS command {cmd}")
    head = bytes([cmd])
    if arg is None:
        if d.arg not in (ArgType.NONE,):
            raise ValueError(f"{d.name} takes an argument ({d.arg.value})")
        return encode_packet(head)
    if d.arg is ArgType.STRING:
        if not isinstance(arg, bytes):
            raise TypeError(f"{d.name} takes a bytes argument")
        return encode_packet(head + str_arg(arg))
    if not isinstance(arg, int) or isinstance(arg, bool):
        raise TypeError(f"{d.name} takes an int argument")
    if d.arg is ArgType.TWO_BYTES:
        if not 0 <= arg <= 0xFFFF:
            raise ValueError(f"{d.name} takes a 16-bit pattern, got {arg}")
        return encode_packet(head + two_byte_arg(arg >> 8, arg & 0xFF))
    if d.arg is ArgType.NONE and cmd not in (Command.OPEN, Command.CLOSE, Command.PULSE):
        raise ValueError(f"{d.name} takes no argument")
    return encode_packet(head + int_arg(arg))


@dataclass(frozen=True, slots=True)
class ClientCommand:
    """A client command as the server decodes it."""

    number: int
    # The integer argument (ARGNINT already negated), None if there was none.
    value: int | None = None
    # The string argument (a trailing NUL removed), None if there was none.
    text: bytes | None = None

    @property
    def raw16(self) -> int | None:
        """The 16-bit pattern of a 2-byte argument: ARGNINT is negated in 16 bits (section 3)."""
        return None if self.value is None else self.value & 0xFFFF

    @property
    def name(self) -> str:
        d = COMMANDS.get(self.number)
        return d.name if d else f"unknown({self.number})"


def decode_command(body: bytes) -> ClientCommand:
    """Decode a client packet body, as tolerantly as the server must (1.3): bare commands,
    a bare type byte with no value (Player's `07 3B`), int, negative int, and strings with or
    without a trailing NUL. Never raises on a non-empty body; anything unparseable becomes a
    command without an argument."""
    if not body:
        raise FrameError("empty command body")
    number, rest = body[0], body[1:]
    if len(rest) >= 3 and rest[0] in (ArgTag.ARGINT, ArgTag.ARGNINT):
        magnitude = int.from_bytes(rest[1:3], "little")
        return ClientCommand(number, -magnitude if rest[0] == ArgTag.ARGNINT else magnitude)
    if rest and rest[0] == ArgTag.ARGSTR:
        if len(rest) == 1:
            return ClientCommand(number, text=b"")
        text = rest[2 : 2 + rest[1]]
        if text.endswith(b"\x00"):
            text = text[:-1]
        return ClientCommand(number, text=text)
    return ClientCommand(number)


# ---------------------------------------------------------------------------------------------
# SYNC2 reply: the robot's identity


@dataclass(frozen=True, slots=True)
class Identity:
    """Robot name, class and subclass from the SYNC2 reply (2.1)."""

    name: str
    robot_class: str
    subclass: str


def encode_identity(identity: Identity) -> bytes:
    """The SYNC2 reply body: 02, then three NUL-terminated strings."""
    parts = (identity.name, identity.robot_class, identity.subclass)
    return bytes([SYNC2_REPLY]) + b"".join(p.encode("latin-1") + b"\x00" for p in parts)


def decode_identity(body: bytes) -> Identity:
    if not body or body[0] != SYNC2_REPLY:
        raise FrameError("not a SYNC2 reply")
    strings = body[1:].split(b"\x00")
    if len(strings) < 3:
        raise FrameError("SYNC2 reply without name, class and subclass")
    name, cls, sub = (s.decode("latin-1") for s in strings[:3])
    return Identity(name, cls, sub)


# ---------------------------------------------------------------------------------------------
# Standard SIP (4.2)


_SIP_HEAD = struct.Struct("<BHHhhhBHhHBB")  # status .. sonar count: 20 bytes
_SONAR = struct.Struct("<BH")
_SIP_TAIL = struct.Struct("<BBBBB")  # anport, grip state, analog, digin, digout


@dataclass(frozen=True, slots=True)
class RawSip:
    """A standard SIP in device units, field for field as on the wire."""

    status: int  # 0x32 stopped, 0x33 moving
    xpos: int  # u16, 15 low bits used; wraps (4.3)
    ypos: int
    thpos: int  # s16 angle units
    lvel: int  # s16 wheel velocity units
    rvel: int
    battery: int  # volts x 10
    stall_bump: int  # bit 0 left stall, 1-7 rear bumpers, 8 right stall, 9-15 front bumpers
    control: int  # s16 heading servo setpoint, angle units
    flags: int  # bit 0 motors enabled (ARIA/ARCOS meaning)
    compass: int
    sonars: tuple[tuple[int, int], ...] = ()  # (sonar number, range units)
    anport: int = 5
    grip_state: int = 0
    analog: int = 0
    digin: int = 0xFF
    digout: int = 0
    # Fields of later firmware after DIGOUT, kept raw (P2OS-era robots send none).
    extra: bytes = b""

    @property
    def moving(self) -> bool:
        return self.status == SIP_MOVING

    @property
    def motors_enabled(self) -> bool:
        return bool(self.flags & 0x01)

    @property
    def left_stalled(self) -> bool:
        return bool(self.stall_bump & 0x0001)

    @property
    def right_stalled(self) -> bool:
        return bool(self.stall_bump & 0x0100)

    @property
    def rear_bumpers(self) -> int:
        return (self.stall_bump >> 1) & 0x7F

    @property
    def front_bumpers(self) -> int:
        return (self.stall_bump >> 9) & 0x7F


def encode_sip(sip: RawSip) -> bytes:
    """The body of a standard SIP (type byte first)."""
    if len(sip.sonars) > 255:
        raise ValueError("at most 255 sonar readings")
    try:
        head = _SIP_HEAD.pack(
            sip.status, sip.xpos, sip.ypos, sip.thpos, sip.lvel, sip.rvel, sip.battery,
            sip.stall_bump, sip.control, sip.flags, sip.compass, len(sip.sonars),
        )  # fmt: skip
        sonars = b"".join(_SONAR.pack(n, r) for n, r in sip.sonars)
        tail = _SIP_TAIL.pack(sip.anport, sip.grip_state, sip.analog, sip.digin, sip.digout)
    except struct.error as e:
        raise ValueError(f"SIP field out of range: {e}") from e
    return head + sonars + tail + sip.extra


def decode_sip(body: bytes) -> RawSip:
    """Decode a standard SIP body; FrameError if it is not one or is too short."""
    if not body or body[0] not in STANDARD_SIP_TYPES:
        raise FrameError("not a standard SIP")
    if len(body) < _SIP_HEAD.size:
        raise FrameError(f"standard SIP of {len(body)} bytes is too short")
    (status, x, y, th, lv, rv, batt, sb, ctl, flags, compass, n) = _SIP_HEAD.unpack_from(body)
    end = _SIP_HEAD.size + _SONAR.size * n
    if len(body) < end + _SIP_TAIL.size:
        raise FrameError(f"standard SIP with {n} sonar readings is too short")
    sonars = tuple(_SONAR.unpack_from(body, _SIP_HEAD.size + _SONAR.size * i) for i in range(n))
    anport, grip, analog, digin, digout = _SIP_TAIL.unpack_from(body, end)
    return RawSip(
        status, x, y, th, lv, rv, batt, sb, ctl, flags, compass, sonars,
        anport, grip, analog, digin, digout, bytes(body[end + _SIP_TAIL.size :]),
    )  # fmt: skip


def sip_heading_rad(sip: RawSip, params: RobotParams) -> float:
    """THPOS as a heading in [-pi, pi) (absolute, not accumulated; 4.3)."""
    return _wrap(sip.thpos * params.angle_conv_rad)


def sip_wheels_m_s(sip: RawSip, params: RobotParams) -> tuple[float, float]:
    """Left and right wheel speeds in m/s."""
    return sip.lvel * params.vel_conv_mm_s / 1000.0, sip.rvel * params.vel_conv_mm_s / 1000.0


def sip_velocity(sip: RawSip, params: RobotParams) -> tuple[float, float]:
    """(v in m/s, omega in rad/s) from the wheel speeds (4.4, ARIA's fallback formula)."""
    left, right = sip.lvel * params.vel_conv_mm_s, sip.rvel * params.vel_conv_mm_s
    return (left + right) / 2000.0, (right - left) * params.diff_conv / 2.0


def sip_sonar_m(sip: RawSip, params: RobotParams) -> tuple[tuple[int, float], ...]:
    return tuple((n, r * params.range_conv_mm / 1000.0) for n, r in sip.sonars)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------------------------------------
# Position counters (4.3)

POSITION_MASK = 0x7FFF  # the 15 significant bits of XPOS/YPOS


def unwrap_delta(new: int, old: int, modulus: int = 4096) -> int:
    """The change of a wrapping counter, taking the shorter way round a `modulus` circle.

    With modulus 4096 (Player's method) this is right for counters that wrap at 4096 *and*
    at 32768 (a multiple of 4096), as long as the robot moves < 2048 units per SIP.
    """
    half = modulus // 2
    return ((new - old + half) % modulus) - half


def unwrap_delta_15bit(new: int, old: int) -> int:
    """ARIA's unwrapping of 15-bit counters (right for a 32768 wrap only)."""
    d = (new & POSITION_MASK) - (old & POSITION_MASK)
    if d > 0x1000:
        d -= 0x8000
    elif d < -0x1000:
        d += 0x8000
    return d


UnwrapMethod = Literal["mod4096", "aria15"]


@dataclass(slots=True)
class Odometer:
    """Accumulates the wrapping XPOS/YPOS counters into an unbounded position in mm.

    The first SIP sets the position to its raw counters (so a fresh robot or one after SETO
    starts at 0). A per-SIP change longer than `max_step_mm` cannot be motion (P2 top speed
    2.2 m/s moves 220 mm per 100 ms cycle): it is counted in `jumps` and ignored, as Player
    ignores "tainted" odometry.
    """

    params: RobotParams
    method: UnwrapMethod = "mod4096"
    max_step_mm: float = 500.0
    x_mm: float = 0.0
    y_mm: float = 0.0
    jumps: int = 0
    _last: tuple[int, int] | None = field(default=None, repr=False)

    def update(self, sip: RawSip) -> tuple[float, float]:
        """Fold one SIP in; return (x_mm, y_mm)."""
        raw = (sip.xpos & POSITION_MASK, sip.ypos & POSITION_MASK)
        conv = self.params.dist_conv_mm
        if self._last is None:
            self.x_mm, self.y_mm = raw[0] * conv, raw[1] * conv
        else:
            if self.method == "aria15":
                dx, dy = (unwrap_delta_15bit(n, o) for n, o in zip(raw, self._last, strict=True))
            else:
                dx, dy = (unwrap_delta(n, o) for n, o in zip(raw, self._last, strict=True))
            if math.hypot(dx * conv, dy * conv) > self.max_step_mm:
                self.jumps += 1
            else:
                self.x_mm += dx * conv
                self.y_mm += dy * conv
        self._last = raw
        return self.x_mm, self.y_mm

    def reset(self) -> None:
        self._last = None
        self.x_mm = self.y_mm = 0.0


# ---------------------------------------------------------------------------------------------
# CONFIGpac (4.6) and ENCODERpac


_U16_TAIL = (
    "stall_val", "stall_count", "joy_vel", "joy_rot_vel", "rot_vel_max", "trans_vel_max",
    "rot_accel", "rot_decel", "rot_kp", "rot_kv", "rot_ki", "trans_accel", "trans_decel",
    "trans_kp", "trans_kv", "trans_ki",
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class ConfigPac:
    """The CONFIGpac (type 0x20) in the order ARIA reads it (ArRobotConfigPacketReader)."""

    robot_type: str
    subtype: str
    serial_number: str
    reserved: int  # one byte ARIA skips
    rot_vel_top: int
    trans_vel_top: int
    rot_accel_top: int
    trans_accel_top: int
    pwm_max: int
    name: str
    sip_cycle_ms: int
    host_baud: int  # HOSTBAUD code
    aux1_baud: int
    has_gripper: int
    front_sonar: int
    rear_sonar: int
    low_battery: int  # volts x 10
    rev_count: int
    watchdog_ms: int
    normal_mpacs: int
    stall_val: int
    stall_count: int
    joy_vel: int
    joy_rot_vel: int
    rot_vel_max: int
    trans_vel_max: int
    rot_accel: int
    rot_decel: int
    rot_kp: int
    rot_kv: int
    rot_ki: int
    trans_accel: int
    trans_decel: int
    trans_kp: int
    trans_kv: int
    trans_ki: int
    extra: bytes = b""  # fields of later firmware


def _cstr(s: str) -> bytes:
    b = s.encode("latin-1")
    if b"\x00" in b:
        raise ValueError("CONFIGpac strings cannot hold NUL")
    return b + b"\x00"


def encode_config(c: ConfigPac) -> bytes:
    try:
        out = bytearray([CONFIG_PAC])
        out += _cstr(c.robot_type) + _cstr(c.subtype) + _cstr(c.serial_number)
        out += struct.pack(
            "<BHHHHH", c.reserved, c.rot_vel_top, c.trans_vel_top, c.rot_accel_top,
            c.trans_accel_top, c.pwm_max,
        )  # fmt: skip
        out += _cstr(c.name)
        out += struct.pack(
            "<BBBHHBHHHB", c.sip_cycle_ms, c.host_baud, c.aux1_baud, c.has_gripper,
            c.front_sonar, c.rear_sonar, c.low_battery, c.rev_count, c.watchdog_ms,
            c.normal_mpacs,
        )  # fmt: skip
        out += struct.pack("<16H", *(getattr(c, n) for n in _U16_TAIL))
    except struct.error as e:
        raise ValueError(f"CONFIGpac field out of range: {e}") from e
    return bytes(out) + c.extra


class _Cursor:
    def __init__(self, body: bytes) -> None:
        self.body, self.pos = body, 0

    def cstr(self) -> str:
        end = self.body.find(b"\x00", self.pos)
        if end < 0:
            raise FrameError("CONFIGpac string without NUL")
        s = self.body[self.pos : end].decode("latin-1")
        self.pos = end + 1
        return s

    def unpack(self, fmt: str) -> tuple[int, ...]:
        s = struct.Struct(fmt)
        if self.pos + s.size > len(self.body):
            raise FrameError("CONFIGpac is too short")
        values = s.unpack_from(self.body, self.pos)
        self.pos += s.size
        return tuple(values)


def decode_config(body: bytes) -> ConfigPac:
    if not body or body[0] != CONFIG_PAC:
        raise FrameError("not a CONFIGpac")
    cur = _Cursor(body)
    cur.pos = 1
    rtype, sub, serial = cur.cstr(), cur.cstr(), cur.cstr()
    head = cur.unpack("<BHHHHH")
    name = cur.cstr()
    mid = cur.unpack("<BBBHHBHHHB")
    tail = cur.unpack("<16H")
    values: list[object] = [rtype, sub, serial, *head, name, *mid, *tail]
    names = [f.name for f in dataclasses.fields(ConfigPac) if f.name != "extra"]
    kwargs = dict(zip(names, values, strict=True))
    return ConfigPac(**kwargs, extra=bytes(body[cur.pos :]))  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class EncoderPac:
    """ENCODERpac (0x90): the raw wheel encoder counts."""

    left: int
    right: int


def encode_encoder(e: EncoderPac) -> bytes:
    return bytes([ENCODER_PAC]) + struct.pack("<ii", e.left, e.right)


def decode_encoder(body: bytes) -> EncoderPac:
    if len(body) < 9 or body[0] != ENCODER_PAC:
        raise FrameError("not an ENCODERpac")
    left, right = struct.unpack_from("<ii", body, 1)
    return EncoderPac(left, right)


def packet_type(body: bytes) -> int:
    return body[0]


def hexdump(data: Sequence[int]) -> str:
    return " ".join(f"{b:02X}" for b in data)
