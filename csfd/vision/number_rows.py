"""Reading a text table of numbers: the calibration points and the mapping samples.

One row per line, whitespace or commas between the numbers, `#` starts a comment, and a
first line that is not numbers is taken for a CSV header. Anything else is an error that
names the file and line, raised as the caller's own exception type.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

_NUMBER_WORDS = {4: "four", 5: "five"}


def read_number_rows(
    path: Path, n_columns: int, error: type[Exception], empty: str
) -> npt.NDArray[np.float64]:
    """The rows of `path` as an (n, n_columns) array; `error` for an unreadable file, a row
    that is not `n_columns` numbers, or no row at all (then the message is `<path>: <empty>`)."""
    count = _NUMBER_WORDS.get(n_columns, str(n_columns))
    rows: list[list[float]] = []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise error(f"{path}: cannot read ({e.strerror})") from None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            if not rows and lineno == 1:
                continue  # a CSV header
            raise error(f"{path}:{lineno}: expected {count} numbers") from None
        if len(values) != n_columns:
            raise error(f"{path}:{lineno}: expected {count} numbers, got {len(values)}")
        rows.append(values)
    if not rows:
        raise error(f"{path}: {empty}")
    return np.array(rows, dtype=np.float64)
