"""The P2OS client command table, as data, in the manuals' own words.

Source: docs/reference/protocols.md section 3 (P2OS 1.x; P2-MAN, P2PB-MAN, ARIA ArCommands.h,
PLAYER-P2OS p2os.h, P3-MAN). Numbers 0-2 mean SYNC0/SYNC1/SYNC2 before the connection exists
and PULSE/OPEN/CLOSE afterwards: the bytes are the same, the server's state tells them apart.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class ArgType(enum.Enum):
    """What follows the command byte (protocols.md 1.3)."""

    NONE = "none"
    # 0x3B + LE16 value, or 0x1B + LE16 magnitude for negatives (not two's complement).
    INT = "int"
    # Two raw bytes packed into 16 bits (DIGOUT mask/value, VEL2 left/right, PTUPOS); sent as
    # 0x3B + raw LE16, the unambiguous Player form.
    TWO_BYTES = "2 bytes"
    # 0x2B + one length byte + the characters.
    STRING = "string"


class ArgTag(enum.IntEnum):
    """Argument type bytes (protocols.md 1.3; ARIA ArRobotPacketSender.h)."""

    ARGINT = 0x3B
    ARGNINT = 0x1B
    ARGSTR = 0x2B


class Command(enum.IntEnum):
    """Client command numbers (protocols.md section 3)."""

    SYNC0 = 0
    PULSE = 0
    SYNC1 = 1
    OPEN = 1
    SYNC2 = 2
    CLOSE = 2
    POLLING = 3
    ENABLE = 4
    SETA = 5
    SETV = 6
    SETO = 7
    MOVE = 8
    ROTATE = 9
    SETRV = 10
    VEL = 11
    HEAD = 12
    DHEAD = 13
    SAY = 15
    CONFIG = 18
    ENCODER = 19
    RVEL = 21
    DCHEAD = 22
    SETRA = 23
    SONAR = 28
    STOP = 29
    DIGOUT = 30
    VEL2 = 32
    GRIPPER = 33
    ADSEL = 35
    GRIPPERVAL = 36
    IOREQUEST = 40
    PTUPOS = 41
    TTY2 = 42
    GETAUX = 43
    BUMP_STALL = 44
    JOYDRIVE = 47
    HOSTBAUD = 50
    E_STOP = 55
    GYRO = 58
    ROTKP = 82
    ROTKV = 83
    ROTKI = 84
    TRANSKP = 85
    TRANSKV = 86
    TRANSKI = 87


@dataclass(frozen=True, slots=True)
class CommandDef:
    number: int
    name: str  # as the manuals print it
    arg: ArgType
    meaning: str  # meaning and units, as P2OS defines them
    source: str


def _d(number: int, name: str, arg: ArgType, meaning: str, source: str) -> CommandDef:
    return CommandDef(number, name, arg, meaning, source)


N, INT, TWO, STR = ArgType.NONE, ArgType.INT, ArgType.TWO_BYTES, ArgType.STRING

COMMAND_TABLE: tuple[CommandDef, ...] = (
    _d(
        0,
        "SYNC0 / PULSE",
        N,
        "SYNC0 before the connection exists; PULSE (watchdog keepalive) afterwards",
        "P2-MAN p.36",
    ),
    _d(
        1,
        "SYNC1 / OPEN",
        N,
        "SYNC1 before the connection exists; OPEN starts the servers afterwards (ARIA sends int 1)",
        "P2-MAN p.36; ARIA",
    ),
    _d(
        2,
        "SYNC2 / CLOSE",
        N,
        "SYNC2 before the connection exists; CLOSE ends it afterwards (ARIA sends int 1)",
        "P2-MAN p.36",
    ),
    _d(
        3,
        "POLLING",
        STR,
        "sonar firing order, up to 15 sonar numbers (1-based); an empty "
        "string turns every sonar off",
        "P2-MAN p.36",
    ),
    _d(4, "ENABLE", INT, "1 turns motor power on, 0 turns it off", "P2PB-MAN p.39"),
    _d(
        5,
        "SETA",
        INT,
        "translational acceleration in mm/s^2 if positive, deceleration if negative",
        "P2PB-MAN p.39; ARIA ArCommands.h",
    ),
    _d(6, "SETV", INT, "maximum translational velocity, mm/s", "P2PB-MAN p.39"),
    _d(7, "SETO", N, "reset the odometry origin to (0,0,0)", "P2PB-MAN p.39"),
    _d(
        8,
        "MOVE",
        INT,
        "move forward (+) or back (-) by this many mm, at SETV speed",
        "P2PB-MAN p.39",
    ),
    _d(
        9,
        "ROTATE",
        INT,
        "rotational speed in deg/s (a duplicate of RVEL)",
        "ARIA ArCommands.h; P2PB-MAN p.42",
    ),
    _d(10, "SETRV", INT, "maximum rotational velocity, deg/s", "P2PB-MAN p.39"),
    _d(11, "VEL", INT, "translational velocity, mm/s (+ forward)", "P2PB-MAN p.39"),
    _d(
        12,
        "HEAD",
        INT,
        "turn to an absolute heading in degrees (0..359; + is counter-clockwise)",
        "P2-MAN p.36; P2PB-MAN p.39",
    ),
    _d(
        13,
        "DHEAD",
        INT,
        "turn by this many degrees relative to the current heading (+ is counter-clockwise)",
        "P2PB-MAN p.39",
    ),
    _d(
        15,
        "SAY",
        STR,
        "up to 20 pairs of (duration in 20 ms units, tone as half-cycle)",
        "P2-MAN p.36",
    ),
    _d(18, "CONFIG", INT, "1 requests a CONFIGpac (type 0x20)", "P2PB-MAN p.39"),
    _d(
        19,
        "ENCODER",
        INT,
        "1 = one ENCODERpac (type 0x90), >1 = a continuous stream, 0 = stop",
        "P2PB-MAN p.39 and p.48",
    ),
    _d(21, "RVEL", INT, "rotational velocity, deg/s (+ counter-clockwise)", "P2PB-MAN p.39"),
    _d(
        22,
        "DCHEAD",
        INT,
        "heading setpoint relative to the last setpoint, degrees",
        "P2PB-MAN p.39",
    ),
    _d(
        23,
        "SETRA",
        INT,
        "rotational acceleration (+) or deceleration (-), deg/s^2 (the manual prints mm/sec/sec)",
        "P2PB-MAN p.39; ARIA",
    ),
    _d(28, "SONAR", INT, "1 enables all sonars, 0 disables them", "P2PB-MAN p.39"),
    _d(29, "STOP", N, "stop the robot; the motors stay enabled", "P2PB-MAN p.39"),
    _d(
        30,
        "DIGOUT",
        TWO,
        "high byte = mask selecting which output bits to change; low byte = "
        "new values for those bits",
        "P2PB-MAN p.39 and p.50",
    ),
    _d(
        32,
        "VEL2",
        TWO,
        "independent wheel speeds: low byte = right wheel, high byte = left "
        "wheel, each a signed byte x Vel2Divisor mm/s",
        "P3-MAN; PLAYER-P2OS p2os.cc; ARIA",
    ),
    _d(
        33,
        "GRIPPER",
        INT,
        "gripper server command: 1 open, 2 close, 3 stop, 4 lift up, "
        "5 lift down, 6 lift stop, 7 store, 8 deploy, 15 halt, 16 press, 17 lift carry",
        "PLAYER-P2OS p2os.h",
    ),
    _d(35, "ADSEL", INT, "choose the analog port (1..5) reported in the SIP", "P2-MAN p.36"),
    _d(
        36, "GRIPPERVAL", INT, "gripper value, for example the press or carry timing", "P2-MAN p.36"
    ),
    _d(40, "IOREQUEST", INT, "1 = one IOpac, >1 = a stream, 0 = stop (P2OS 1.E+)", "P2PB-MAN p.40"),
    _d(
        41,
        "PTUPOS",
        TWO,
        "high byte = PWM port (1-4), low byte = pulse width in 10 us units "
        "(P2OS) or 100 us units (PSOS); 0 disables PWM",
        "P2PB-MAN p.40 and p.50",
    ),
    _d(42, "TTY2", STR, "send bytes out of the AUX serial port", "P2PB-MAN p.40"),
    _d(
        43,
        "GETAUX",
        INT,
        "ask for 1-200 bytes from AUX (0 flushes); they come back in a SERAUX packet (0xB0)",
        "P2PB-MAN p.40",
    ),
    _d(
        44,
        "BUMP_STALL",
        INT,
        "0 off, 1 front, 2 rear, 3 either bumper ring stalls the robot",
        "P2PB-MAN p.40",
    ),
    _d(47, "JOYDRIVE", INT, "1 allows joystick driving", "P2PB-MAN p.40"),
    _d(50, "HOSTBAUD", INT, "0/1/2/3/4 = 9600/19200/38400/57600/115200", "ARIA ArCommands.h"),
    _d(
        55,
        "E_STOP",
        N,
        "emergency stop; overrides the deceleration setting (P2OS 1.8+)",
        "P2PB-MAN p.40",
    ),
    _d(
        58,
        "GYRO",
        INT,
        "1 enables gyro packets (type 0x98), 0 disables them (AROS)",
        "PLAYER-P2OS p2os.h",
    ),
    _d(82, "ROTKP", INT, "temporary PID gain (P2OS 1.J/1.M)", "P2PB-MAN p.40"),
    _d(83, "ROTKV", INT, "temporary PID gain (P2OS 1.J/1.M)", "P2PB-MAN p.40"),
    _d(84, "ROTKI", INT, "temporary PID gain (P2OS 1.J/1.M)", "P2PB-MAN p.40"),
    _d(85, "TRANSKP", INT, "temporary PID gain (P2OS 1.J/1.M)", "P2PB-MAN p.40"),
    _d(86, "TRANSKV", INT, "temporary PID gain (P2OS 1.J/1.M)", "P2PB-MAN p.40"),
    _d(87, "TRANSKI", INT, "temporary PID gain (P2OS 1.J/1.M)", "P2PB-MAN p.40"),
)

COMMANDS: dict[int, CommandDef] = {d.number: d for d in COMMAND_TABLE}

# HOSTBAUD codes (protocols.md 2.7).
HOSTBAUD_CODES: dict[int, int] = {0: 9600, 1: 19200, 2: 38400, 3: 57600, 4: 115200}
