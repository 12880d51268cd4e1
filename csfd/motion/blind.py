"""Never drive blind: the laser is the only sensor that sees the other players, so the speed
allowed forwards falls with the age of the newest scan, and is zero once the scan is stale.

With a scan every 27 ms, the allowed speed starts to fall after about three lost scans and
reaches zero at the scan's age limit (csfd.modeling.obstacles.SCAN_MAX_AGE_S, 0.2 s), where
the scan stops giving obstacles. At the Pioneer's 1 m/s that is at most ~0.2 m driven on an
old scan before the base brakes. Turning on the spot stays allowed: it goes nowhere.
"""

from __future__ import annotations

import math

from csfd.modeling.obstacles import SCAN_MAX_AGE_S

# Up to this age a scan counts as fresh: the full speed is allowed.
FULL_SPEED_SCAN_AGE_S = 0.08


def speed_factor(scan_age_s: float) -> float:
    """The share of the commanded forward speed allowed with a scan this old (1 fresh .. 0
    stale, linear between; 0 for a NaN or infinite age, i.e. no scan)."""
    if not math.isfinite(scan_age_s):
        return 0.0
    span = SCAN_MAX_AGE_S - FULL_SPEED_SCAN_AGE_S
    return min(max((SCAN_MAX_AGE_S - scan_age_s) / span, 0.0), 1.0)


def limit(v_m_s: float, omega_rad_s: float, factor: float) -> tuple[float, float]:
    """The command with its forward motion scaled by `factor`. A driving command keeps its
    curvature (both scale); a turn on the spot (v = 0) is left as it is."""
    if v_m_s == 0.0:
        return 0.0, omega_rad_s
    return v_m_s * factor, omega_rad_s * factor
