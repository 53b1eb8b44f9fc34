"""Synthetic top-view tank videos of a simulated rollout, with known truth, for checking
:mod:`mubot.track`: water under uneven light, the tank's rim and dark corner marks, a printed
checkerboard on the floor (the video's own calibration), the body to scale with a red head
marker and a green tail marker, seen by a pinhole camera tilted from the vertical, then lens blur
(Gaussian, px), sensor noise (Gaussian, grey levels) and MP4 compression (OpenCV's MPEG-4 codec).

The calibration that :func:`mubot.track.calibration.from_checkerboard` finds in the first frame
is written beside the video as ``STEM.calibration.toml``, and a photo of the empty tank through
the same camera as ``STEM.background.png``: ``mubot track`` reads both when given no others, so a
synthetic video is measured from what it shows.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import ConfigError
from ..report.figures import body_polygons
from .calibration import Calibration, from_checkerboard

__all__ = ["TankScene", "tank_scene", "write_tank_video", "sidecar", "background_sidecar", "BOARD", "COLOURS"]

#: the printed board: inner corners (columns, rows)
BOARD = (9, 3)
#: BGR colours of the scene
COLOURS = {"water": (200, 175, 135), "floor": (70, 70, 70), "rim": (35, 35, 35), "paper": (240, 240, 240),
           "ink": (25, 25, 25), "body": (95, 85, 80), "head": (40, 40, 215), "tail": (60, 170, 60)}
SHIFT = 4  # sub-pixel bits of cv2's polygon filling
SUPERSAMPLE = 4  # the background is drawn this many times larger, then averaged down


def sidecar(video: str | Path) -> Path:
    """The calibration file that travels with a video: ``STEM.calibration.toml`` beside it."""
    v = Path(video)
    return v.with_name(f"{v.stem}.calibration.toml")


def background_sidecar(video: str | Path) -> Path:
    """The photo of the empty tank that travels with a video: ``STEM.background.png`` beside it."""
    v = Path(video)
    return v.with_name(f"{v.stem}.background.png")


@dataclass(frozen=True)
class TankScene:
    """Where things are: the tank's floor (x0, y0, x1, y1) m, the board's origin corner (m) and
    square (m), and the camera's map world metres → pixels for frames of ``size`` px."""

    size: tuple[int, int]
    tank: tuple[float, float, float, float]
    board_origin: tuple[float, float]
    square: float
    tilt_deg: float
    world_to_image: np.ndarray  # (3, 3)

    def px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        p = xy @ self.world_to_image[:, :2].T + self.world_to_image[:, 2]
        return p[:, :2] / p[:, 2:3]


def _nice(x: float) -> float:
    """The largest round length (1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 × 10^k m) not above ``x``."""
    k = 10 ** math.floor(math.log10(x))
    return max(m * k for m in (1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10) if m * k <= x * (1 + 1e-12))


def _camera(tank: tuple[float, float, float, float], size: tuple[int, int], tilt_deg: float) -> np.ndarray:
    """World → pixel homography of a pinhole camera 2.5 tank widths away whose optical axis, tilted
    by ``tilt_deg`` from the vertical about the image's horizontal axis, hits the tank's centre;
    focal length and principal point fit the tank into the frame with a 4 % margin."""
    x0, y0, x1, y1 = tank
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    a = math.radians(tilt_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    R = rx @ np.diag([1.0, -1.0, -1.0])  # looking down, image v along −y
    look = R.T @ np.array([0.0, 0.0, 1.0])
    C = centre - 2.5 * (x1 - x0) * look
    H0 = np.column_stack([R[:, 0], R[:, 1], -R @ C])
    corners = np.array([[x0, y0, 1], [x1, y0, 1], [x1, y1, 1], [x0, y1, 1]]) @ H0.T
    uv = corners[:, :2] / corners[:, 2:3]
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    w, h = size
    s = 0.92 * min(w / (hi[0] - lo[0]), h / (hi[1] - lo[1]))
    off = np.array([w, h]) / 2 - s * (lo + hi) / 2
    return np.array([[s, 0, off[0]], [0, s, off[1]], [0, 0, 1.0]]) @ H0


def _fit(lo: np.ndarray, hi: np.ndarray, square: float, aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """The tank around the box (lo, hi) with the board's strip below it, stretched to ``aspect``."""
    lo, hi = lo.copy(), hi.copy()
    lo[1] -= (BOARD[1] + 1) * square + square
    w, h = hi - lo
    if w / h < aspect:
        grow = (aspect * h - w) / 2
        lo[0], hi[0] = lo[0] - grow, hi[0] + grow
    else:
        grow = (w / aspect - h) / 2
        lo[1], hi[1] = lo[1] - grow, hi[1] + grow
    return lo, hi


def tank_scene(points: np.ndarray, size: tuple[int, int] = (1280, 720), tilt_deg: float = 0.0) -> TankScene:
    """A tank around a rollout's segment points (T, N + 1, 2) m: the path's box with half a body
    length to spare, a strip below it for the board (its squares 4 % of the tank's width, so that
    the board spans 40 % of it), stretched to the frame's aspect."""
    length = float(np.linalg.norm(np.diff(points[0], axis=0), axis=1).sum())
    lo, hi = points.reshape(-1, 2).min(axis=0) - 0.5 * length, points.reshape(-1, 2).max(axis=0) + 0.5 * length
    aspect = size[0] / size[1]
    square = 0.04 * (hi[0] - lo[0])
    for _ in range(20):  # the board's size and the tank's width settle together
        t_lo, t_hi = _fit(lo, hi, square, aspect)
        square = 0.04 * (t_hi[0] - t_lo[0])
    square = _nice(square)
    t_lo, t_hi = _fit(lo, hi, square, aspect)
    tank = (float(t_lo[0]), float(t_lo[1]), float(t_hi[0]), float(t_hi[1]))
    origin = (float(t_lo[0] + 0.5 * square), float(t_lo[1] + 0.5 * square))
    return TankScene(tuple(size), tank, origin, square, float(tilt_deg), _camera(tank, size, tilt_deg))


def _fill(img: np.ndarray, scene: TankScene, polys: list[np.ndarray], colour, scale: int = 1) -> None:
    """Fill world polygons (m) into ``img``, drawn ``scale`` times the frame's size."""
    pts = [np.round((scene.px(p) * scale + 0.5 * (scale - 1)) * (1 << SHIFT)).astype(np.int32) for p in polys]
    cv2.fillPoly(img, pts, colour, lineType=cv2.LINE_AA, shift=SHIFT)


def _background(scene: TankScene, k: int = SUPERSAMPLE) -> np.ndarray:
    """The empty tank: floor, water, rim and the board, drawn ``k`` times larger and averaged down."""
    w, h = scene.size
    img = np.empty((h * k, w * k, 3), np.uint8)
    img[:] = COLOURS["floor"]
    x0, y0, x1, y1 = scene.tank
    rim = 0.015 * (x1 - x0)
    _fill(img, scene, [np.array([[x0 - rim, y0 - rim], [x1 + rim, y0 - rim], [x1 + rim, y1 + rim], [x0 - rim, y1 + rim]])],
          COLOURS["rim"], k)
    _fill(img, scene, [np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])], COLOURS["water"], k)
    bx, by = scene.board_origin
    cols, rows = BOARD[0] + 1, BOARD[1] + 1
    s = scene.square
    pad = 0.4 * s
    _fill(img, scene, [np.array([[bx - pad, by - pad], [bx + cols * s + pad, by - pad], [bx + cols * s + pad, by + rows * s + pad],
                                 [bx - pad, by + rows * s + pad]])], COLOURS["paper"], k)
    squares = [np.array([[bx + i * s, by + j * s], [bx + (i + 1) * s, by + j * s], [bx + (i + 1) * s, by + (j + 1) * s],
                         [bx + i * s, by + (j + 1) * s]]) for i in range(cols) for j in range(rows) if (i + j) % 2 == 0]
    _fill(img, scene, squares, COLOURS["ink"], k)
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


def _light(scene: TankScene) -> np.ndarray:
    """Uneven light: a gain falling from 1.05 near one corner to about 0.8 at the far one."""
    w, h = scene.size
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((u - 0.3 * w) ** 2 + (v - 0.35 * h) ** 2) / float(w * w)
    return (1.05 - 0.35 * r2)[..., None].astype(np.float32)


def _disc(centre: np.ndarray, radius: float, n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return centre + radius * np.column_stack([np.cos(a), np.sin(a)])


def _robot(img: np.ndarray, scene: TankScene, pts: np.ndarray, robot) -> None:
    """The body, with discs on its head and tail segments (a third of a segment from each tip)."""
    _fill(img, scene, body_polygons(pts, robot), COLOURS["body"])
    for a, b, key, seg in ((pts[0], pts[1], "head", robot.segments[0]), (pts[-1], pts[-2], "tail", robot.segments[-1])):
        r = 0.3 * min(seg.width)
        _fill(img, scene, [_disc(a + (b - a) / 3.0, r)], COLOURS[key])


class _Camera:
    """The lit, blurred empty tank once; per frame the robot drawn, lit and blurred in its own box
    only, then sensor noise over the whole frame (what a camera adds to every pixel)."""

    def __init__(self, scene: TankScene, blur: float, noise: float):
        self.scene, self.blur, self.noise = scene, blur, noise
        self.bg, self.gain = _background(scene), _light(scene)
        self.clean = self._lit(self.bg, self.gain)
        self.pad = int(math.ceil(4.0 * blur)) + 2
        self.buf = np.zeros_like(self.clean, dtype=np.int16)

    def _lit(self, img: np.ndarray, gain: np.ndarray) -> np.ndarray:
        out = img.astype(np.float32) * gain
        if self.blur > 0:
            out = cv2.GaussianBlur(out, (0, 0), self.blur)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def _noisy(self, img: np.ndarray) -> np.ndarray:
        if self.noise <= 0:
            return img
        cv2.randn(self.buf, 0.0, self.noise)
        return cv2.add(img, self.buf, dtype=cv2.CV_8U)

    def empty(self) -> np.ndarray:
        """A photo of the empty tank."""
        return self._noisy(self.clean.copy())

    def frame(self, pts: np.ndarray, robot) -> np.ndarray:
        h, w = self.clean.shape[:2]
        uv = self.scene.px(pts)
        px_per_m = np.linalg.norm(uv[0] - uv[-1]) / max(np.linalg.norm(pts[0] - pts[-1]), 1e-9)
        r = int(math.ceil(0.5 * robot.max_width() * px_per_m)) + 2  # the body's half width, px
        m = 2 * self.pad + r
        u0, v0 = (np.floor(uv.min(axis=0)) - m).astype(int)
        u1, v1 = (np.ceil(uv.max(axis=0)) + m).astype(int)
        u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)
        box = self.bg[v0:v1, u0:u1].copy()
        shifted = TankScene(self.scene.size, self.scene.tank, self.scene.board_origin, self.scene.square, self.scene.tilt_deg,
                            np.array([[1.0, 0, -u0], [0, 1.0, -v0], [0, 0, 1.0]]) @ self.scene.world_to_image)
        _robot(box, shifted, pts, robot)
        lit = self._lit(box, self.gain[v0:v1, u0:u1])
        img = self.clean.copy()
        p = self.pad  # the box's rim, blurred without its outside, keeps the empty tank's pixels
        img[v0 + p:v1 - p, u0 + p:u1 - p] = lit[p:lit.shape[0] - p, p:lit.shape[1] - p]
        return self._noisy(img)


def write_tank_video(rec, path: str | Path, fps: float = 30.0, size: tuple[int, int] = (1280, 720), tilt_deg: float = 5.0,
                     noise: float = 0.0, blur: float = 0.0, index: int = 0, seed: int = 0, progress=None) -> dict:
    """Write rollout ``index`` of ``rec`` as a tank video at ``path`` (.mp4 or .avi) and its
    calibration beside it (:func:`sidecar`); both whole or not at all. Frame k shows t = k / fps
    (the nearest record)."""
    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".avi"):
        raise ConfigError(f"--out: a tank video is .mp4 or .avi, got {path.name!r}")
    pts = rec.segment_points()[index]
    n = int(np.floor(rec.t[-1] * fps + 1e-9)) + 1
    idx = np.clip(np.searchsorted(rec.t, np.arange(n) / fps - 1e-9), 0, len(rec.t) - 1)
    scene = tank_scene(pts[idx], size, tilt_deg)
    cv2.setRNGSeed(seed)
    cam = _Camera(scene, blur, noise)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    cal_path, bg_path = sidecar(path), background_sidecar(path)
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*("mp4v" if path.suffix.lower() == ".mp4" else "MJPG")), fps, size)
    if not writer.isOpened():
        raise OSError(0, "OpenCV cannot write this video", str(path))
    cal = None
    try:
        for f, i in enumerate(idx):
            frame = cam.frame(pts[i], rec.robot)
            if cal is None:
                cal = _calibrate(frame, scene)
            writer.write(frame)
            if progress is not None:
                progress(f + 1, n)
        writer.release()
        cal.write(cal_path)
        if not cv2.imwrite(str(bg_path), cam.empty()):
            raise OSError(0, "OpenCV cannot write the background image", str(bg_path))
        os.replace(tmp, path)
    finally:
        writer.release()
        tmp.unlink(missing_ok=True)
    return {"out": str(path), "calibration": str(cal_path), "background": str(bg_path), "frames": n, "fps": fps, "size": list(size), "tilt_deg": tilt_deg,
            "noise": noise, "blur_px": blur, "tank_m": [scene.tank[2] - scene.tank[0], scene.tank[3] - scene.tank[1]],
            "square_m": scene.square, "calibration_rms_px": cal.rms_px}


def _calibrate(frame: np.ndarray, scene: TankScene) -> Calibration:
    """The board found in the first frame, its axes moved onto the simulation's (the board lies
    square in the tank, its origin at a known point): what a lab measures once for its tank."""
    cal = from_checkerboard(frame, BOARD[0], BOARD[1], scene.square)
    shift = np.array([[1.0, 0, scene.board_origin[0] + scene.square], [0, 1.0, scene.board_origin[1] + scene.square], [0, 0, 1.0]])
    return Calibration(shift @ cal.homography, cal.image_size, cal.method, cal.rms_px,
                       {**cal.target, "board_origin_m": [scene.board_origin[0] + scene.square, scene.board_origin[1] + scene.square]})
