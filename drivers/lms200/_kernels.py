"""The value words of a scan turned into metres and back in one compiled pass each (numba).

Every simulated LMS200 scan is encoded (the device simulator) and decoded (the driver) about
40 times a second per robot; in numpy each is ten small-array passes over 361 values. The
numpy functions in codec.py (`decode_ranges_reference`, `encode_ranges_reference`) are the
readable versions the tests hold these to, value for value.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
WordArray = npt.NDArray[np.uint16]


@njit(cache=True, nogil=True)
def decode_words(
    words: WordArray, distance_bits: int, first_error_code: int, metres: float
) -> tuple[FloatArray, WordArray, WordArray]:  # pragma: no cover (compiled)
    """(range_m with NaN for error codes, the flag bits above the distance, the error code
    where there is no return, else 0)."""
    n = words.shape[0]
    range_m = np.empty(n)
    flags = np.zeros(n, dtype=np.uint16)
    error_code = np.zeros(n, dtype=np.uint16)
    mask = (1 << distance_bits) - 1
    for i in range(n):
        w = int(words[i])
        d = w & mask
        if distance_bits < 16:
            flags[i] = w >> distance_bits
        if d >= first_error_code:
            range_m[i] = math.nan
            error_code[i] = d
        else:
            range_m[i] = float(d) * metres
    return range_m, flags, error_code


@njit(cache=True, nogil=True)
def encode_words(
    range_m: FloatArray, metres: float, first_error_code: int, no_echo: int
) -> npt.NDArray[np.int64]:  # pragma: no cover (compiled)
    """Metres to distance counts, rounded half to even (numpy's rint); NaN or inf is
    `no_echo`, a count the distance bits cannot hold is `first_error_code` (above maximum)."""
    n = range_m.shape[0]
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        r = range_m[i]
        if not math.isfinite(r):
            out[i] = no_echo
            continue
        c = np.rint(max(r, 0.0) / metres)
        out[i] = first_error_code if c >= first_error_code else int(c)
    return out


def warm_up() -> None:
    """Load (or on a cold cache, compile) the kernels before the first scan: a driver or a
    simulator in real time must not stall its first scan for seconds. Both the read-only
    arrays (over received bytes) and writable ones."""
    words = np.zeros(2, dtype=np.uint16)
    decode_words(words, 13, 8183, 0.001)
    decode_words(np.frombuffer(words.tobytes(), dtype=np.uint16), 13, 8183, 0.001)
    encode_words(np.zeros(2), 0.001, 8183, 8191)
