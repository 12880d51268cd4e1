"""The LMS200's settings as plain values: its baud rates, range units and angular variants.

Apart from the codec so that loading the configuration (csfd.config, drivers.lms200.config)
needs no numpy: `csfd run` with a bad value answers at once. The codec re-exports them.
Section numbers refer to docs/reference/protocols.md.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    FloatArray = npt.NDArray[np.float64]

BAUD_RATES: tuple[int, ...] = (9600, 19200, 38400, 500000)  # the LMS200's rates (5.1)
POWER_ON_BAUD = 9600  # the rate after power-on or reset (5.1, Table 4-1)
MIRROR_PERIOD_S = 1.0 / 75.0  # the mirror turns at 75 Hz; one 1-degree scan per turn (6.6)


class Units(enum.IntEnum):
    """Count-word bits 14-15 (6.4) and the 77h units byte (6.3; only CM and MM there)."""

    CM = 0
    MM = 1
    DECIMETRE = 2  # reserved in SICK-TL; ARIA reads it as 10 cm

    @property
    def metres(self) -> float:
        return {Units.CM: 0.01, Units.MM: 0.001, Units.DECIMETRE: 0.1}[self]


@dataclass(frozen=True, slots=True)
class Variant:
    """Angular range and resolution (3Bh); 0.25 degree only over 100 degrees (6.1)."""

    angle_deg: int  # 100 or 180
    resolution_cdeg: int  # 1/100 degree: 25, 50 or 100

    def validate(self) -> None:
        if self.angle_deg not in (100, 180) or self.resolution_cdeg not in (25, 50, 100):
            raise ValueError(f"no such variant {self.angle_deg} deg / {self.resolution_cdeg} cdeg")
        if self.resolution_cdeg == 25 and self.angle_deg != 100:
            raise ValueError("0.25 degree resolution exists only over 100 degrees")

    @property
    def valid(self) -> bool:
        try:
            self.validate()
        except ValueError:
            return False
        return True

    @property
    def value_count(self) -> int:
        """181, 361, 101, 201 or 401 values per scan (6.4)."""
        return self.angle_deg * 100 // self.resolution_cdeg + 1

    @property
    def revolutions(self) -> int:
        """Mirror turns per scan: the LMS measures 1-degree steps per turn and interlaces (6.6)."""
        return 100 // self.resolution_cdeg

    @property
    def scan_period_s(self) -> float:
        """13.3 ms at 1 degree, 26.7 ms at 0.5 degree (37.5 scans/s), 53.3 ms at 0.25 degree."""
        return self.revolutions * MIRROR_PERIOD_S

    @property
    def first_angle_deg(self) -> float:
        """Of the 180-degree frame (0 = the scanner's right): 0, or 40 for the 100-degree range."""
        return (180 - self.angle_deg) / 2.0

    def angles_rad(self) -> FloatArray:
        """Ray directions in the laser frame: 0 = straight ahead, counter-clockwise positive.

        The telegram's first value is at the scanner's right, so this runs from -angle/2 to
        +angle/2 (the SICK frame's 0-180 degrees minus 90).
        """
        import numpy as np  # here, not at the top: the config loads this module without numpy

        step = self.resolution_cdeg / 100.0
        deg = self.first_angle_deg + step * np.arange(self.value_count) - 90.0
        rad: FloatArray = np.deg2rad(deg)
        return rad
