"""The `[pioneer]` configuration section (defaults in etc/defaults.toml; the port per robot in
etc/robots/<name>.toml). Declared here, without importing csfd: csfd.config builds it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from drivers.p2os.models import MODEL_NAMES


@dataclass(frozen=True, slots=True)
class PioneerSimConfig:
    """The simulated Pioneer (csfd run --sim, csfd sim-device pioneer)."""

    sip_cycle_s: float = field(metadata={"min": 0.01, "max": 1.0})
    watchdog_s: float = field(metadata={"min": 0.1, "max": 60.0})
    # XPOS/YPOS wrap: 32768 as documented, 4096 to test clients against the other reading.
    counter_modulus: Literal[4096, 32768]
    battery_v: float = field(metadata={"min": 0.0, "max": 25.5})
    # Start already OPEN, as if a previous client had died (exercises CLOSE + resync).
    start_open: bool


@dataclass(frozen=True, slots=True)
class PioneerConfig:
    # Port URL: a device path (/dev/serial/by-id/...), serial://PATH?baud=N or socket://H:P.
    port: str
    # Robot model (SYNC2 subclass) whose conversion factors decode the SIPs; the subclass the
    # robot reports is logged, and a mismatch is warned about (a P1 body may carry a P2 board).
    model: str = field(metadata={"choices": MODEL_NAMES})
    baudrate: int = field(metadata={"min": 1200, "max": 115200})
    # Velocity limits: commands are clamped to these (and to the model's MaxVel/MaxRVel).
    max_v_m_s: float = field(metadata={"min": 0.0, "max": 2.2})
    max_omega_rad_s: float = field(metadata={"min": 0.0, "max": 9.0})
    accel_m_s2: float = field(metadata={"min": 0.01, "max": 5.0})
    decel_m_s2: float = field(metadata={"min": 0.01, "max": 5.0})
    rot_accel_rad_s2: float = field(metadata={"min": 0.01, "max": 30.0})
    rot_decel_rad_s2: float = field(metadata={"min": 0.01, "max": 30.0})
    # The kicker solenoid hangs on this user digital output (DIGOUT bit 0..7).
    kicker_bit: int = field(metadata={"min": 0, "max": 7})
    kick_pulse_s: float = field(metadata={"min": 0.005, "max": 1.0})
    # The flippers' actuator on its own DIGOUT bit: set = closed (holding the ball).
    flipper_bit: int = field(metadata={"min": 0, "max": 7})
    # The ball sensor between the flippers (a light barrier) on this DIGIN bit; active low:
    # the bit reads 0 while the ball breaks the beam (P2OS's inputs idle high).
    ball_sensor_bit: int = field(metadata={"min": 0, "max": 7})
    ball_sensor_active_low: bool
    # A velocity command older than this is replaced by zero (the caller died or stalled).
    command_timeout_s: float = field(metadata={"min": 0.05, "max": 5.0})
    # Setpoints (or a PULSE) go out this often; well inside the robot's 2 s watchdog.
    keepalive_s: float = field(metadata={"min": 0.02, "max": 1.0})
    # No SIP for this long: the link is dead; reconnect.
    sip_timeout_s: float = field(metadata={"min": 0.3, "max": 10.0})
    # Reconnect backoff: starts here, doubles, capped.
    reconnect_initial_s: float = field(metadata={"min": 0.01, "max": 5.0})
    reconnect_max_s: float = field(metadata={"min": 0.05, "max": 60.0})
    # How the wrapping XPOS/YPOS counters are unwrapped (protocols.md 4.3).
    counter_unwrap: Literal["mod4096", "aria15"]
    sim: PioneerSimConfig

    def __post_init__(self) -> None:
        if self.flipper_bit == self.kicker_bit:
            raise ValueError(
                f"flipper_bit and kicker_bit are both DIGOUT bit {self.kicker_bit}: "
                "the flippers need an output of their own"
            )
