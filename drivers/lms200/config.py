"""The `[laser]` configuration section (defaults in etc/defaults.toml, the port per robot in
etc/robots/<name>.toml). Declared here, without importing csfd: csfd.config reads the bounds
from the field metadata."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from drivers.lms200.settings import BAUD_RATES, Units, Variant

Baud = Literal[9600, 19200, 38400, 500000]


@dataclass(frozen=True, slots=True)
class LaserMount:
    """Where the laser sits on the robot, in the robot frame (x forward, y left)."""

    x_m: float = field(metadata={"min": -1.0, "max": 1.0})
    y_m: float = field(metadata={"min": -1.0, "max": 1.0})
    theta_rad: float = field(metadata={"min": -3.15, "max": 3.15})


@dataclass(frozen=True, slots=True)
class LaserSimConfig:
    """The simulated LMS200 (`csfd run --sim`, `csfd sim-device lms200`)."""

    # Standard deviation of the range noise; SICK gives +-15 mm systematic, ~5 mm statistical.
    range_noise_m: float = field(metadata={"min": 0.0, "max": 0.5})
    # Probability that a ray returns nothing (no echo) although something is in range.
    dropout_prob: float = field(metadata={"min": 0.0, "max": 1.0})
    # The ray-casting range: farther surfaces give no echo.
    max_range_m: float = field(metadata={"min": 1.0, "max": 80.0})
    # Silence after power-on before the 90h telegram (the real LMS200: up to 60 s).
    power_on_delay_s: float = field(metadata={"min": 0.0, "max": 60.0})
    # Units at power-on, as if set in the EEPROM (the factory state is disputed, 6.3).
    units: Literal["mm", "cm"]
    seed: int = field(metadata={"min": 0, "max": 2**31})


@dataclass(frozen=True, slots=True)
class LaserConfig:
    """The SICK LMS200 and how the driver talks to it."""

    # Port URL: a device path, serial:///dev/...?baud=N, or socket://HOST:PORT.
    port: str
    address: int = field(metadata={"min": 0, "max": 127})
    # The rate to run at once found; the robots use 500000 (RS-422).
    baud: Baud
    angle_deg: Literal[100, 180]
    resolution_cdeg: Literal[25, 50, 100]
    units: Literal["mm", "cm"]
    # The installation-mode password (8 ASCII characters).
    password: str
    # Answer wait for one probe telegram at one candidate rate.
    probe_timeout_s: float = field(metadata={"min": 0.01, "max": 10.0})
    # Answer wait for ordinary requests (type, status, config, variant).
    reply_timeout_s: float = field(metadata={"min": 0.01, "max": 10.0})
    # Answer wait for 20h mode changes, which may take up to 3 s (SICK-TL pp.24, 45).
    mode_timeout_s: float = field(metadata={"min": 0.01, "max": 30.0})
    # Pause after switching the host's line speed (STB: 250 ms) before the next request.
    baud_settle_s: float = field(metadata={"min": 0.0, "max": 2.0})
    # Sends of one request before giving up (Player and STB retry 3 times, 6.6).
    retries: int = field(metadata={"min": 1, "max": 10})
    # No scan for this many expected scan intervals means the stream stalled.
    stall_periods: int = field(metadata={"min": 2, "max": 1000})
    # ... but never less than this (scheduling jitter on a loaded machine).
    stall_min_s: float = field(metadata={"min": 0.01, "max": 10.0})
    # Reconnect backoff: first wait, doubling up to the cap.
    reconnect_initial_s: float = field(metadata={"min": 0.001, "max": 10.0})
    reconnect_max_s: float = field(metadata={"min": 0.01, "max": 60.0})
    # Bound on each shutdown telegram (stop streaming, back to 9600).
    shutdown_timeout_s: float = field(metadata={"min": 0.01, "max": 10.0})
    mount: LaserMount
    sim: LaserSimConfig

    def __post_init__(self) -> None:
        self.variant.validate()
        if len(self.password.encode("ascii", errors="replace")) != 8:
            raise ValueError("laser.password must be 8 ASCII characters")
        if self.baud not in BAUD_RATES:
            raise ValueError(f"laser.baud must be one of {BAUD_RATES}")
        if self.reconnect_max_s < self.reconnect_initial_s:
            raise ValueError("laser.reconnect_max_s must be >= laser.reconnect_initial_s")

    @property
    def variant(self) -> Variant:
        return Variant(self.angle_deg, self.resolution_cdeg)

    @property
    def unit(self) -> Units:
        return Units.MM if self.units == "mm" else Units.CM
