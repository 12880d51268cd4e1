"""A live camera through OpenCV (V4L2 or IEEE 1394 / DC1394 devices).

Thin on purpose: it cannot be tested without the hardware. OpenCV delivers BGR; the frame is
converted to studio-range YUV 4:2:2 like the 2001 frame grabber's output.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from drivers.camera.colour import bgr_to_yuv
from drivers.camera.source import CameraError, Frame

_LOGGER = logging.getLogger(__name__)

BACKENDS = {"any": cv2.CAP_ANY, "v4l2": cv2.CAP_V4L2, "firewire": cv2.CAP_FIREWIRE}


class CaptureSource:
    """`device` is an index (`0`) or a device path (`/dev/video0`)."""

    def __init__(
        self,
        device: str,
        *,
        width_px: int,
        height_px: int,
        rate_hz: float,
        backend: str = "any",
    ) -> None:
        if backend not in BACKENDS:
            raise CameraError(f"unknown capture backend {backend!r}; one of {sorted(BACKENDS)}")
        self.name = f"opencv:{device}"
        target: int | str = int(device) if device.isdigit() else device
        self._cap = cv2.VideoCapture(target, BACKENDS[backend])
        if not self._cap.isOpened():
            raise CameraError(f"{self.name}: cannot open the camera")
        self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width_px)
        self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height_px)
        self._cap.set(cv2.CAP_PROP_FPS, rate_hz)
        # One buffered frame at most: the newest frame, never a queue.
        self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self._index = 0
        _LOGGER.info("opened %s", self.name)

    def read(self) -> Frame:
        ok, bgr = self._cap.read()
        if not ok or bgr is None:
            raise CameraError(f"{self.name}: the camera delivered no frame")
        frame = Frame(bgr_to_yuv(np.asarray(bgr, dtype=np.uint8)), self._index)
        self._index += 1
        return frame

    def close(self) -> None:
        self._cap.release()
