"""The driver's reading: one stamped LMS200 scan in SI units, decoded from a B0h telegram.

Pure: no I/O. Ranges are metres with NaN for no return (the 0x1FF7-0x1FFF codes are never a
distance); angles are radians in the laser frame (0 ahead, counter-clockwise, -pi/2 = the
scanner's right); flags are the value words' top bits, whose meaning depends on the measuring
mode (codec.MeasuringMode).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from drivers.errors import FrameError
from drivers.lms200.codec import (
    MeasuredValues,
    MeasuringMode,
    Telegram,
    Units,
    Variant,
    decode_ranges,
    parse_values_reply,
)

FloatArray = npt.NDArray[np.float64]

# Value count -> variant (6.4); the count alone identifies every variant of the LMS200.
_VARIANT_BY_COUNT = {
    v.value_count: v
    for v in (Variant(180, 100), Variant(180, 50), Variant(100, 100), Variant(100, 50))
} | {401: Variant(100, 25)}


@dataclass(frozen=True, slots=True, eq=False)
class Scan:
    """One complete scan. Arrays are read-only."""

    stamp_s: float  # when the scan was complete: arrival of its last byte minus its line time
    scan_counter: int  # scans this client has decoded since it started (1, 2, ...)
    range_m: FloatArray  # NaN = no return
    angle_rad: FloatArray
    flags: npt.NDArray[np.uint16]
    error_code: npt.NDArray[np.uint16]  # the device's code where range_m is NaN, else 0
    variant: Variant
    units: Units
    measuring_mode: MeasuringMode
    status: int  # the telegram's status byte (10h when healthy)
    device_scan_index: int | None  # the LMS's own index, if real-time indices are enabled

    @property
    def valid_count(self) -> int:
        return int(np.count_nonzero(~np.isnan(self.range_m)))


@functools.cache
def scan_angles(variant: Variant) -> FloatArray:
    """The variant's ray directions (Variant.angles_rad), computed once, read-only."""
    a = variant.angles_rad()
    a.setflags(write=False)
    return a


def decode_scan(telegram: Telegram, mode: MeasuringMode, stamp_s: float, scan_counter: int) -> Scan:
    """A B0h telegram as a Scan; FrameError if it is not a complete scan of a known variant."""
    values: MeasuredValues = parse_values_reply(telegram)
    if values.partial:
        raise FrameError("partial (interlaced) scans are not supported")
    variant = _VARIANT_BY_COUNT.get(len(values.values))
    if variant is None:
        raise FrameError(f"B0h with {len(values.values)} values matches no variant")
    # The words straight from the telegram (the same as values.values, without the tuple).
    words = np.frombuffer(telegram.data, dtype="<u2", count=len(values.values), offset=2)
    decoded = decode_ranges(words, values.units, mode)
    for arr in (decoded.range_m, decoded.flags, decoded.error_code):
        arr.setflags(write=False)
    return Scan(
        stamp_s=stamp_s,
        scan_counter=scan_counter,
        range_m=decoded.range_m,
        angle_rad=scan_angles(variant),
        flags=decoded.flags,
        error_code=decoded.error_code,
        variant=variant,
        units=values.units,
        measuring_mode=mode,
        status=telegram.status if telegram.status is not None else 0,
        device_scan_index=values.scan_index,
    )
