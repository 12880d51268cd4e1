"""The one interface every camera source offers: blocking `read()` of the newest frame.

Reading blocks (a device waits for its next frame), so the camera task calls it from a
worker thread. A source never queues: it hands out the newest frame it has.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from drivers.errors import DriverError


class CameraError(DriverError):
    """A camera cannot be opened or stopped delivering frames."""


class EndOfStream(CameraError):
    """A replayed source has no more frames (and does not loop)."""


@dataclass(frozen=True, slots=True)
class Frame:
    """One image: (H, W, 3) uint8 Y, U, V; `index` counts frames from the source's start."""

    yuv: npt.NDArray[np.uint8]
    index: int

    @property
    def width_px(self) -> int:
        return int(self.yuv.shape[1])

    @property
    def height_px(self) -> int:
        return int(self.yuv.shape[0])


class FrameSource(Protocol):
    """A camera. `read()` blocks until a frame is there; `close()` releases the device."""

    name: str

    def read(self) -> Frame: ...

    def close(self) -> None: ...
