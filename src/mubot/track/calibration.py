"""Metric units from the video itself: a map from image pixels to metres on the tank's floor.

Three ways to get it, each a plane-to-plane homography H (3 × 3, pixel (u, v, 1) → metres
(x, y, 1) up to scale; Hartley & Zisserman, *Multiple View Geometry*, ch. 4):

  two points   a known distance apart: a scale only (the camera square above the tank), x to the
               image's right, y up;
  four corners of the tank (W × H m), in order around the tank from its origin corner, along x
               first: the exact homography of the four correspondences (a tilted camera);
  checkerboard a printed board of COLS × ROWS inner corners, SQUARE m apart, found by OpenCV
               (sub-pixel corners) and fitted by least squares; refused when it fits worse than
               MAX_RMS_PX (a bent board, lens distortion).

The tank frame is seen from above: x along the image's right (for a board, its axis nearest to
it), y to the left of x. A calibration is a small TOML file (``mubot track --calibrate``).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import tomli_w

from ..errors import ConfigError

__all__ = ["Calibration", "from_two_points", "from_corners", "from_checkerboard", "read_calibration", "MAX_RMS_PX"]

#: the worst RMS reprojection error (px) a fitted board may leave
MAX_RMS_PX = 1.0


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    """z of the cross product of two plane vectors (> 0: b is counter-clockwise of a)."""
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True)
class Calibration:
    """Pixel → tank-floor metres for images of ``image_size`` (width, height) px."""

    homography: np.ndarray  # (3, 3) pixel → metres
    image_size: tuple[int, int]
    method: str  # two-points | corners | checkerboard
    rms_px: float = 0.0  # reprojection RMS of the fit (0 for exact fits)
    target: dict = field(default_factory=dict)  # what was measured: points, corners, the board

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """Pixels (…, 2) → metres (…, 2)."""
        uv = np.asarray(uv, dtype=float)
        p = uv.reshape(-1, 2) @ self.homography[:, :2].T + self.homography[:, 2]
        return (p[:, :2] / p[:, 2:3]).reshape(uv.shape)

    def to_image(self, xy: np.ndarray) -> np.ndarray:
        """Metres (…, 2) → pixels (…, 2)."""
        inv = np.linalg.inv(self.homography)
        xy = np.asarray(xy, dtype=float)
        p = xy.reshape(-1, 2) @ inv[:, :2].T + inv[:, 2]
        return (p[:, :2] / p[:, 2:3]).reshape(xy.shape)

    def metres_per_pixel(self, uv: np.ndarray) -> float:
        """The local scale (m/px, geometric mean of the two axes) at pixel ``uv``."""
        uv = np.asarray(uv, dtype=float)
        a, b, c = self.to_world(np.array([uv, uv + [1.0, 0.0], uv + [0.0, 1.0]]))
        return float(math.sqrt(abs(_cross(b - a, c - a))))

    def check_frame(self, size: tuple[int, int], field_name: str = "--calibration") -> None:
        """Refuse a calibration made for images of another size."""
        if tuple(size) != tuple(self.image_size):
            raise ConfigError(f"{field_name}: made for {self.image_size[0]}x{self.image_size[1]} images, the video is "
                              f"{size[0]}x{size[1]}; calibrate from a frame of this camera")

    def to_toml(self) -> str:
        doc = {"calibration": {"method": self.method, "image_size": list(self.image_size), "rms_px": float(self.rms_px),
                               "homography": [[float(v) for v in row] for row in self.homography]},
               "target": self.target}
        return ("# mubot track calibration: pixel (u, v) -> tank-floor metres (x, y); written by mubot track --calibrate\n"
                + tomli_w.dumps(doc))

    def write(self, path: str | Path) -> Path:
        """Write the TOML whole (a temporary sibling renamed over ``path``)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f".{p.name}.partial")
        tmp.write_text(self.to_toml(), encoding="utf-8")
        os.replace(tmp, p)
        return p


def _checked(H: np.ndarray, size: tuple[int, int], method: str, rms: float, target: dict, where: str) -> Calibration:
    """A calibration whose map is finite, invertible and not mirrored (seen from above)."""
    if not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-300:
        raise ConfigError(f"{where}: the points are degenerate (collinear or repeated); no map fits them")
    cal = Calibration(H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H, (int(size[0]), int(size[1])), method, float(rms), target)
    w, h = size
    a, b, c = cal.to_world(np.array([[w / 2, h / 2], [w / 2 + 1, h / 2], [w / 2, h / 2 - 1]]))
    if _cross(b - a, c - a) <= 0:
        raise ConfigError(f"{where}: the order of the points mirrors the tank (it must run counter-clockwise seen "
                          "from above: along x, then y)")
    return cal


def from_two_points(p1, p2, distance: float, size: tuple[int, int]) -> Calibration:
    """A scale of ``distance`` m over the pixels p1–p2 (camera square above the tank); origin at
    p1, x to the image's right, y up."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    d = float(np.hypot(*(p2 - p1)))
    if d < 1.0:
        raise ConfigError(f"--points: the two points are {d:.3g} px apart; pick points far apart")
    if not distance > 0:
        raise ConfigError(f"--distance: must be > 0 m, got {distance:g}")
    s = distance / d
    H = np.array([[s, 0.0, -s * p1[0]], [0.0, -s, s * p1[1]], [0.0, 0.0, 1.0]])
    return _checked(H, size, "two-points", 0.0, {"points_px": [p1.tolist(), p2.tolist()], "distance_m": distance}, "--points")


def from_corners(corners, tank: tuple[float, float], size: tuple[int, int]) -> Calibration:
    """The homography of the tank's four corners (pixels, in order (0, 0), (W, 0), (W, H), (0, H)
    m) to its ``tank`` = (W, H) m."""
    uv = np.asarray(corners, float).reshape(4, 2)
    W, Ht = tank
    if not (W > 0 and Ht > 0):
        raise ConfigError(f"--tank: expected W,H > 0 m, got {W:g},{Ht:g}")
    hull = cv2.convexHull(uv.astype(np.float32), returnPoints=False)
    if len(hull) != 4 or abs(cv2.contourArea(uv.astype(np.float32))) < 1.0:
        raise ConfigError("--corners: the four corners must outline a convex quadrilateral, in order around the tank")
    xy = np.array([[0.0, 0.0], [W, 0.0], [W, Ht], [0.0, Ht]])
    H = cv2.getPerspectiveTransform(uv.astype(np.float32), xy.astype(np.float32))
    return _checked(H, size, "corners", 0.0, {"corners_px": uv.tolist(), "tank_m": [W, Ht]}, "--corners")


def _board_axes(uv: np.ndarray, cols: int, rows: int, square: float) -> np.ndarray:
    """World points of the board's corners (row-major as OpenCV found them), turned so that x
    runs along the image's right and the frame is not mirrored."""
    j, i = np.divmod(np.arange(cols * rows), cols)
    xy = np.column_stack([i * square, j * square]).astype(float)
    H, _ = cv2.findHomography(uv, xy, 0)
    c = uv.mean(axis=0)
    a, b, d = (np.array([[*p, 1.0]]) @ H.T for p in (c, c + [1.0, 0.0], c + [0.0, -1.0]))
    a, b, d = (v[0, :2] / v[0, 2] for v in (a, b, d))
    right, up = b - a, d - a
    if _cross(right, up) < 0:  # mirrored: flip y
        xy[:, 1] *= -1.0
        right[1], up[1] = -right[1], -up[1]
    turn = round(math.atan2(right[1], right[0]) / (math.pi / 2)) * (math.pi / 2)
    c_, s_ = math.cos(-turn), math.sin(-turn)
    xy = xy @ np.array([[c_, s_], [-s_, c_]])
    return xy - xy.min(axis=0)


def from_checkerboard(image: np.ndarray, cols: int, rows: int, square: float) -> Calibration:
    """Find a board of ``cols`` × ``rows`` inner corners, ``square`` m apart, in ``image`` (BGR
    or grey) and fit the homography of its corners by least squares."""
    if cols < 2 or rows < 2 or not square > 0:
        raise ConfigError(f"--checkerboard: expected COLS,ROWS >= 2 inner corners and SQUARE > 0 m, got {cols},{rows},{square:g}")
    grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    found, pts = cv2.findChessboardCorners(grey, (cols, rows), cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found:
        raise ConfigError(f"--checkerboard: no board of {cols}x{rows} inner corners found in the image")
    pts = cv2.cornerSubPix(grey, pts, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3))
    uv = pts.reshape(-1, 2).astype(float)
    xy = _board_axes(uv, cols, rows, square)
    H, _ = cv2.findHomography(uv, xy, 0)
    inv = np.linalg.inv(H)
    back = np.column_stack([xy, np.ones(len(xy))]) @ inv.T
    rms = float(np.sqrt(np.mean(np.sum((back[:, :2] / back[:, 2:3] - uv) ** 2, axis=1))))
    if rms > MAX_RMS_PX:
        raise ConfigError(f"--checkerboard: the corners fit a plane to {rms:.2g} px RMS (more than {MAX_RMS_PX:g}): "
                          "a bent board or lens distortion; calibration does not fit")
    size = (grey.shape[1], grey.shape[0])
    return _checked(H, size, "checkerboard", rms, {"checkerboard": [cols, rows], "square_m": square}, "--checkerboard")


def read_calibration(path: str | Path, field_name: str = "--calibration") -> Calibration:
    """A calibration TOML as :meth:`Calibration.to_toml` writes it, checked."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{field_name}: file {str(p)!r} not found")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{field_name}: {p}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{field_name}: {p}: invalid TOML ({exc})") from None
    c = doc.get("calibration")
    if not isinstance(c, dict) or not {"homography", "image_size", "method"} <= set(c):
        raise ConfigError(f"{field_name}: {p}: expected a [calibration] table with method, image_size and homography")
    try:
        H = np.array(c["homography"], dtype=float)
        size = tuple(int(v) for v in c["image_size"])
    except (TypeError, ValueError):
        raise ConfigError(f"{field_name}: {p}: homography must be 3 rows of 3 numbers, image_size [W, H]") from None
    if H.shape != (3, 3) or len(size) != 2 or min(size) <= 0:
        raise ConfigError(f"{field_name}: {p}: homography must be 3 rows of 3 numbers, image_size [W, H]")
    return _checked(H, size, str(c["method"]), float(c.get("rms_px", 0.0)), doc.get("target", {}), f"{field_name}: {p}")
