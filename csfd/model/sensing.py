"""What the devices measured, as the control cycle's steps take it in (no driver types).

Each reading carries the stamp of its measurement on the daemon's clock; a step decides from
the stamp whether the reading is still current.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Point, Pose2D

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class OdometryReading:
    """The base's own pose, in its odometry frame (its pose at power-up or reset); `stalled`:
    the SIP said a wheel stalled (its motor could not turn it as commanded, so the wheels'
    counts since the last reading may be motion that did not happen, or none that did)."""

    pose: Pose2D
    stamp_s: float
    stalled: bool = False


# Arrays have no useful equality; a scan is compared by identity.
@dataclass(frozen=True, slots=True, eq=False)
class LaserScan:
    """One laser scan in the laser's frame: a range per beam (NaN = no return)."""

    range_m: FloatArray
    angle_rad: FloatArray
    stamp_s: float


@dataclass(frozen=True, slots=True)
class BallSighting:
    """The ball as one camera frame shows it, in the robot frame of that moment."""

    position: Point
    distance_m: float
    stamp_s: float
