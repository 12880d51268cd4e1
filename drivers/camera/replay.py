"""Replay recorded frames: image files (PNG/JPEG as BGR, `.npy` as raw YUV) or a video file."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from drivers.camera.colour import bgr_to_yuv
from drivers.camera.source import CameraError, EndOfStream, Frame

_LOGGER = logging.getLogger(__name__)

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".pgm", ".tif", ".tiff"})
RAW_SUFFIX = ".npy"
VIDEO_SUFFIXES = frozenset({".avi", ".mp4", ".mkv", ".mov", ".webm"})


def load_image(path: Path) -> npt.NDArray[np.uint8]:
    """One file as a YUV frame: `.npy` holds (H, W, 3) uint8 YUV, others are BGR images."""
    if path.suffix.lower() == RAW_SUFFIX:
        try:
            a = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise CameraError(f"{path}: not a numpy YUV frame ({e})") from None
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
            raise CameraError(f"{path}: expected an (H, W, 3) uint8 YUV array, got {a.shape}")
        return np.asarray(a, dtype=np.uint8)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise CameraError(f"{path}: cannot read this image")
    return bgr_to_yuv(np.asarray(bgr, dtype=np.uint8))


class ReplaySource:
    """Frames from files in order (a directory's sorted images, or given paths), or from one
    video; `loop` starts over at the end instead of raising EndOfStream."""

    def __init__(self, paths: Sequence[Path] | Path, *, loop: bool = False) -> None:
        self.loop = loop
        self._index = 0
        self._video: cv2.VideoCapture | None = None
        self._files: list[Path] = []
        if isinstance(paths, Path):
            self.name = f"replay:{paths}"
            if paths.is_dir():
                self._files = sorted(
                    p
                    for p in paths.iterdir()
                    if p.suffix.lower() in IMAGE_SUFFIXES or p.suffix.lower() == RAW_SUFFIX
                )
                if not self._files:
                    raise CameraError(f"{paths}: no image files in this directory")
            elif paths.suffix.lower() in VIDEO_SUFFIXES:
                self._video_path = paths
                self._open_video()
            elif paths.is_file():
                self._files = [paths]
            else:
                raise CameraError(f"{paths}: no such file or directory")
        else:
            self._files = list(paths)
            self.name = f"replay:{len(self._files)} files"
            if not self._files:
                raise CameraError("replay needs at least one file")

    def _open_video(self) -> None:
        if not self._video_path.is_file():
            raise CameraError(f"{self._video_path}: no such video file")
        cap = cv2.VideoCapture(str(self._video_path))
        if not cap.isOpened():
            raise CameraError(f"{self._video_path}: OpenCV cannot open this video")
        self._video = cap

    def read(self) -> Frame:
        if self._video is not None:
            ok, bgr = self._video.read()
            if not ok:
                if not self.loop or self._index == 0:
                    raise EndOfStream(f"{self.name}: end of video")
                self._video.release()
                self._open_video()
                ok, bgr = self._video.read()
                if not ok:
                    raise EndOfStream(f"{self.name}: end of video")
            frame = Frame(bgr_to_yuv(np.asarray(bgr, dtype=np.uint8)), self._index)
        else:
            i = self._index
            if i >= len(self._files):
                if not self.loop:
                    raise EndOfStream(f"{self.name}: no more files")
                i %= len(self._files)
            frame = Frame(load_image(self._files[i]), self._index)
        self._index += 1
        return frame

    def close(self) -> None:
        if self._video is not None:
            self._video.release()
            self._video = None
