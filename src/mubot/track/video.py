"""Frames of a video file or an image, read with OpenCV; unreadable or empty inputs are one-line
errors naming the file."""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import ConfigError

__all__ = ["VideoInfo", "open_video", "frames", "read_image"]

# FFmpeg's own complaints about a broken file ("moov atom not found") would be a second line on
# stderr beside mubot's one; OpenCV reads this when it first opens a video
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    fps: float  # frames per second
    frames: int  # as counted by decoding
    size: tuple[int, int]  # width, height px

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last (frame k is at t = k / fps)."""
        return (self.frames - 1) / self.fps


def _capture(path: Path, field: str) -> cv2.VideoCapture:
    if not path.is_file():
        raise ConfigError(f"{field}: file {str(path)!r} not found")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise ConfigError(f"{field}: {path}: not a video OpenCV can read")
    return cap


def open_video(path: str | Path, field: str = "VIDEO") -> VideoInfo:
    """Decode the whole file once: its frame rate, frame count and size (container counts lie)."""
    p = Path(path)
    cap = _capture(p, field)
    fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    n, size = 0, None
    while cap.grab():
        if size is None:
            ok, img = cap.retrieve()
            if not ok or img is None:
                break
            size = (img.shape[1], img.shape[0])
        n += 1
    cap.release()
    if n == 0 or size is None:
        raise ConfigError(f"{field}: {p}: no frames (an empty or unreadable video)")
    if n < 2:
        raise ConfigError(f"{field}: {p}: one frame only; tracking needs a video")
    if not 0 < fps <= 10000:
        raise ConfigError(f"{field}: {p}: the file gives no frame rate")
    return VideoInfo(p, fps, n, size)


def frames(info: VideoInfo, every: int = 1) -> Iterator[tuple[int, np.ndarray]]:
    """(index, BGR frame) of every ``every``-th frame."""
    cap = _capture(info.path, "VIDEO")
    try:
        for k in range(info.frames):
            if k % every:
                if not cap.grab():
                    return
                continue
            ok, img = cap.read()
            if not ok:
                return
            yield k, img
    finally:
        cap.release()


def read_image(path: str | Path, field: str = "--calibrate") -> np.ndarray:
    """A BGR image from an image file, or the first frame of a video."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{field}: file {str(p)!r} not found")
    img = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if img is None:
        cap = cv2.VideoCapture(str(p))
        ok, img = cap.read() if cap.isOpened() else (False, None)
        cap.release()
        if not ok or img is None:
            raise ConfigError(f"{field}: {p}: not an image or video OpenCV can read")
    return img
