"""When each beam of an LMS200 scan was measured.

The mirror turns at 75 Hz (13.32 ms a revolution) and measures in 1° steps on every
revolution; a 0.5° scan interlaces two revolutions (the second offset by 0.5°), a 0.25° scan
four (docs/reference/protocols.md 6.6). Within a revolution the 180° field of view is
swept in half a turn, from -90° (right) to +90° (left). The driver stamps a scan when it
was complete (drivers/lms200/scan.py), so a 0.5° scan's beams lie 0 to 20 ms before its
stamp: at 1.5 m/s that is 3 cm, turning at 3 rad/s 3.4°. The filter puts every beam where
the robot was at the scan's mean beam time (the motion from the odometry's rate) and applies
the scan at that time.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# docs/reference/protocols.md 6.6 (SICK-TL pp. 19, 24).
LMS200_REVOLUTION_S = 0.01332


@dataclass(frozen=True, slots=True)
class ScanTiming:
    """The laser's sweep; `revolution_s = 0` treats a scan as taken at its stamp."""

    revolution_s: float = LMS200_REVOLUTION_S
    # The share of a revolution the field of view takes (180° of 360°).
    field_of_view_share: float = 0.5

    def beam_offsets_s(self, angle_rad: FloatArray) -> FloatArray:
        """Each beam's measuring time relative to the scan's stamp (<= 0), read-only. Every
        scan of a laser has the same angles: computed once for them (the pose step asks for
        them twice a scan, which cost a tenth of its time)."""
        return self.beam_timing(angle_rad)[0]

    def beam_timing(self, angle_rad: FloatArray) -> tuple[FloatArray, float]:
        """`beam_offsets_s` and their mean (the scan's measuring time before its stamp)."""
        a = np.ascontiguousarray(angle_rad, dtype=np.float64)
        return _beam_timing(self.revolution_s, self.field_of_view_share, a.tobytes())


@lru_cache(maxsize=16)
def _beam_timing(
    revolution_s: float, field_of_view_share: float, angles: bytes
) -> tuple[FloatArray, float]:
    a_deg = np.degrees(np.frombuffer(angles, dtype=np.float64))
    if revolution_s <= 0.0 or len(a_deg) < 2:
        offsets = np.zeros(len(a_deg))
    else:
        steps = np.abs(np.diff(a_deg))
        step = float(np.min(steps[steps > 1e-6])) if np.any(steps > 1e-6) else 1.0
        revolutions = max(1, round(1.0 / step))
        # Which revolution measured the beam: 0 for x.00°, 1 for x.50° (at 0.5°), ...
        index = np.round((a_deg % 1.0) / step).astype(np.int64) % revolutions
        span = a_deg.max() - a_deg.min()
        # Within its revolution: the last angle is measured last.
        within = (a_deg.max() - a_deg) / max(span, 1e-9) * field_of_view_share
        offsets = -((revolutions - 1 - index) + within) * revolution_s
    out = np.array(offsets, dtype=np.float64)
    out.setflags(write=False)  # shared by every caller
    return out, float(out.mean()) if len(out) else 0.0
