"""Finding the robot in a frame: the body by background subtraction, coloured markers by hue.

The body: pixels whose colour differs from the empty tank's (a background image, or the
per-pixel median of frames spread over the video) by more than a threshold set from the frame's
own noise; the largest such blob (after the first frame: the one nearest to where the robot
was), each pixel weighted by its share of the blob's contrast (sub-pixel edges). A marker: pixels
of the marker's hue (OpenCV's 0–180 scale), saturated and bright, nearest the body.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import ConfigError

__all__ = ["MARKER_HUES", "Blob", "median_background", "body_blob", "marker_centre", "check_marker"]

#: marker colours and their hue (OpenCV's 0-180 scale)
MARKER_HUES = {"red": 0, "orange": 15, "yellow": 30, "green": 60, "cyan": 90, "blue": 120, "magenta": 150}
HUE_TOL = 12
SAMPLES = 31  # frames in a median background


@dataclass(frozen=True)
class Blob:
    """Pixels (u, v) of a blob with weights in [0, 1], and its bounding box (u0, v0, u1, v1)."""

    uv: np.ndarray  # (n, 2) px
    weight: np.ndarray  # (n,)
    box: tuple[int, int, int, int]

    @property
    def centre(self) -> np.ndarray:
        return (self.uv * self.weight[:, None]).sum(axis=0) / self.weight.sum()


def check_marker(text: str) -> tuple[str, str | None]:
    """``--marker HEAD[,TAIL]`` → (head colour, tail colour or None)."""
    parts = [p.strip() for p in text.split(",")]
    if not 1 <= len(parts) <= 2 or any(p not in MARKER_HUES for p in parts):
        raise ConfigError(f"--marker: expected HEAD[,TAIL] colours from {', '.join(MARKER_HUES)}; got {text!r}")
    return parts[0], parts[1] if len(parts) == 2 else None


def median_background(images: list[np.ndarray]) -> np.ndarray:
    """The per-pixel median of frames: the tank without whatever moves."""
    return np.median(np.stack(images), axis=0).astype(np.uint8)


def _difference(frame: np.ndarray, bg: np.ndarray) -> np.ndarray:
    """Mean absolute colour difference (grey levels), lightly smoothed."""
    d = cv2.absdiff(frame, bg).astype(np.float32).mean(axis=2)
    return cv2.GaussianBlur(d, (3, 3), 0)


def body_blob(frame: np.ndarray, bg: np.ndarray, near: np.ndarray | None, roi: tuple[int, int, int, int] | None) -> Blob | None:
    """The robot's blob in ``frame`` (BGR) against ``bg``; None if nothing stands out. ``near``: the
    pixel it was at, ``roi``: the box (u0, v0, u1, v1) to look in."""
    u0, v0, u1, v1 = roi if roi is not None else (0, 0, frame.shape[1], frame.shape[0])
    d = _difference(frame[v0:v1, u0:u1], bg[v0:v1, u0:u1])
    noise = 1.4826 * float(np.median(np.abs(d - np.median(d)))) + 0.5
    thr = max(8.0 * noise, 12.0)
    mask = cv2.morphologyEx((d > thr).astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return None
    areas = stats[1:, cv2.CC_STAT_AREA]
    if near is None:
        k = int(np.argmax(areas)) + 1
    else:
        big = areas >= 0.25 * areas.max()
        dist = np.hypot(*(cents[1:] + [u0, v0] - near).T)
        k = int(np.argmin(np.where(big, dist, np.inf))) + 1
    x, y, w, h = stats[k, :4]
    sel = cv2.dilate((labels == k).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    vv, uu = np.nonzero(sel)
    dv = d[vv, uu]
    contrast = float(np.percentile(d[labels == k], 75))
    w_ = np.clip(dv / max(contrast, thr), 0.0, 1.0)
    w_[dv < 2.0 * noise] = 0.0
    keep = w_ > 0
    return Blob(np.column_stack([uu[keep] + u0, vv[keep] + v0]).astype(float), w_[keep],
                (int(x + u0), int(y + v0), int(x + w + u0), int(y + h + v0)))


def marker_centre(frame: np.ndarray, colour: str, box: tuple[int, int, int, int]) -> np.ndarray | None:
    """The centre (px) of the largest patch of ``colour`` inside ``box`` (u0, v0, u1, v1), weighted
    by saturation; None if there is none."""
    u0, v0, u1, v1 = box
    hsv = cv2.cvtColor(frame[v0:v1, u0:u1], cv2.COLOR_BGR2HSV)
    hue = hsv[..., 0].astype(np.int16)
    dh = np.abs(hue - MARKER_HUES[colour])
    dh = np.minimum(dh, 180 - dh)
    sat, val = hsv[..., 1].astype(np.float32), hsv[..., 2]
    mask = ((dh <= HUE_TOL) & (sat > 90) & (val > 50)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return None
    k = int(np.argmax(stats[1:, cv2.CC_STAT_AREA])) + 1
    if stats[k, cv2.CC_STAT_AREA] < 3:
        return None
    vv, uu = np.nonzero(labels == k)
    w = sat[vv, uu]
    return np.array([(uu * w).sum() / w.sum() + u0, (vv * w).sum() / w.sum() + v0])
