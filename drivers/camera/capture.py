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
    """`device` is an index (`0`) or a device path (`/dev/video0`); opened on first read."""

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
        self._target: int | str = int(device) if device.isdigit() else device
        self._backend = BACKENDS[backend]
        self._size = (width_px, height_px)
        self._rate_hz = rate_hz
        self._cap: cv2.VideoCapture | None = None
        self._index = 0

    def _open(self) -> cv2.VideoCapture:
        # Opened on first use and again after a failure: a camera that is absent at start or
        # unplugged later is retried by the camera task, never fatal to the daemon.
        cap = cv2.VideoCapture(self._target, self._backend)
        if not cap.isOpened():
            cap.release()
            raise CameraError(f"{self.name}: cannot open the camera")
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, self._size[0])
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self._size[1])
        cap.set(cv2.CAP_PROP_FPS, self._rate_hz)
        # One buffered frame at most: the newest frame, never a queue.
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        _LOGGER.info("opened %s", self.name)
        return cap

    def read(self) -> Frame:
        if self._cap is None:
            self._cap = self._open()
        ok, bgr = self._cap.read()
        if not ok or bgr is None:
            self.close()
            raise CameraError(f"{self.name}: the camera delivered no frame")
        frame = Frame(bgr_to_yuv(np.asarray(bgr, dtype=np.uint8)), self._index)
        self._index += 1
        return frame

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
