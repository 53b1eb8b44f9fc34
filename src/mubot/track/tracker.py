"""Follow the robot through a video: per frame, its body (:mod:`.segment`), pose (:mod:`.midline`)
and markers, in tank metres (:mod:`.calibration`).

Without markers the head is told from the tail by the way the body moves: the robot is taken to
swim head first (a gait that swims backwards needs a head marker); a robot that moves less than
MIN_TRAVEL body lengths over the video cannot be told apart and is refused.
Frames where the robot is not found, a marker that is missing, a body that touches the frame's
edge (it leaves the picture) and a background that holds the robot (the body's length varies by
more than MAX_LENGTH_CV) are one-line errors naming the frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import ConfigError
from .calibration import Calibration
from .midline import BodyPose, body_pose
from .segment import SAMPLES, body_blob, marker_centre, median_background
from .video import VideoInfo, frames

__all__ = ["Track", "track_video", "frame_ranges", "MIN_TRAVEL", "MAX_LENGTH_CV"]

MIN_TRAVEL = 0.05
MAX_LENGTH_CV = 0.15
EDGE_PX = 1


@dataclass(frozen=True)
class Track:
    """The robot per frame in tank metres: head and tail points, body heading (rad), midline
    (front first) and length along the axis (m); frame k at t = k / fps."""

    t: np.ndarray  # (T,) s
    head: np.ndarray  # (T, 2) m
    tail: np.ndarray  # (T, 2) m
    heading: np.ndarray  # (T,) rad
    midline: np.ndarray  # (T, BINS, 2) m
    centre: np.ndarray  # (T, 2) m, the body's centroid
    length: np.ndarray  # (T,) m
    fps: float
    mode: str  # "marker" or "background"


def frame_ranges(ks: list[int], most: int = 6) -> str:
    """[0, 1, 2, 7] → '0-2, 7' (the first ``most`` ranges)."""
    out, start = [], None
    for i, k in enumerate(ks):
        if start is None:
            start = k
        if i + 1 == len(ks) or ks[i + 1] != k + 1:
            out.append(f"{start}" if start == k else f"{start}-{k}")
            start = None
    return ", ".join(out[:most]) + (", …" if len(out) > most else "")


def _background(info: VideoInfo, background: np.ndarray | None) -> np.ndarray:
    if background is not None:
        if (background.shape[1], background.shape[0]) != info.size:
            raise ConfigError(f"--background: the image is {background.shape[1]}x{background.shape[0]}, the video "
                              f"{info.size[0]}x{info.size[1]}")
        return background
    every = max(1, info.frames // SAMPLES)
    return median_background([img for _, img in frames(info, every)])


def _grow(box, size, by: int) -> tuple[int, int, int, int]:
    u0, v0, u1, v1 = box
    return max(0, u0 - by), max(0, v0 - by), min(size[0], u1 + by), min(size[1], v1 + by)


@dataclass
class _Run:
    """What the frame loop gathers."""

    poses: list
    heads: list
    tails: list
    missing: list
    no_marker: list


def _frame(run: _Run, k: int, img, bg, cal: Calibration, info: VideoInfo, markers, state: dict) -> None:
    blob = body_blob(img, bg, state.get("near"), state.get("roi"))
    if blob is None:
        run.missing.append(k)
        state["roi"] = None
        return
    u0, v0, u1, v1 = blob.box
    if u0 < EDGE_PX or v0 < EDGE_PX or u1 > info.size[0] - EDGE_PX or v1 > info.size[1] - EDGE_PX:
        raise ConfigError(f"VIDEO: {info.path.name}: the robot leaves the frame at t = {k / info.fps:.3f} s (frame {k}); "
                          "film the whole run inside the picture")
    reach = max(u1 - u0, v1 - v0) + 10
    state["near"], state["roi"] = blob.centre, _grow(blob.box, info.size, reach)
    pose = body_pose(cal.to_world(blob.uv), blob.weight, state.get("axis"))
    head = tail = None
    look = _grow(blob.box, info.size, 4)
    if markers[0] is not None:
        c = marker_centre(img, markers[0], look)
        if c is None:
            run.no_marker.append(k)
        else:
            head = cal.to_world(c)
            if np.linalg.norm(head - pose.back) < np.linalg.norm(head - pose.front):
                pose = pose.flipped()
    if markers[1] is not None:
        c = marker_centre(img, markers[1], look)
        if c is None:
            run.no_marker.append(k)
        else:
            tail = cal.to_world(c)
    state["axis"] = pose.axis
    run.poses.append((k, pose))
    run.heads.append(head)
    run.tails.append(tail)


def _orient(poses: list[BodyPose]) -> list[BodyPose]:
    """Marker-less: the head is the end the body moves towards."""
    fronts = np.array([p.front for p in poses])
    backs = np.array([p.back for p in poses])
    centre = (fronts + backs) / 2
    length = float(np.median([p.length for p in poses]))
    axis = np.mean([p.axis for p in poses], axis=0)
    travel = float((centre[-1] - centre[0]) @ axis)
    if abs(travel) < MIN_TRAVEL * length and np.linalg.norm(centre[-1] - centre[0]) < MIN_TRAVEL * length:
        raise ConfigError(f"VIDEO: the robot moves {np.linalg.norm(centre[-1] - centre[0]) * 1000:.3g} mm, too little to tell "
                          "its head from its tail; give --marker COLOR")
    return poses if travel >= 0 else [p.flipped() for p in poses]


def track_video(info: VideoInfo, cal: Calibration, marker: tuple[str | None, str | None] = (None, None),
                background: np.ndarray | None = None, progress=None) -> Track:
    """The :class:`Track` of the robot in the video ``info``."""
    cal.check_frame(info.size)
    bg = _background(info, background)
    run, state = _Run([], [], [], [], []), {}
    for k, img in frames(info):
        _frame(run, k, img, bg, cal, info, marker, state)
        if progress is not None:
            progress(k + 1, info.frames)
    name = info.path.name
    if run.missing:
        raise ConfigError(f"VIDEO: {name}: the robot is not found in frames {frame_ranges(run.missing)} (of 0-{info.frames - 1})")
    if run.no_marker:
        which = ",".join(c for c in marker if c)
        raise ConfigError(f"--marker: {which} not found in frames {frame_ranges(sorted(set(run.no_marker)))} of {name} "
                          f"(of 0-{info.frames - 1})")
    poses = [p for _, p in run.poses]
    if marker[0] is None:
        poses = _orient(poses)
    lengths = np.array([p.length for p in poses])
    cv = float(lengths.std() / lengths.mean())
    if cv > MAX_LENGTH_CV:
        raise ConfigError(f"VIDEO: {name}: the body's length varies by {100 * cv:.0f} % between frames: the background holds "
                          "the robot (it stays in place); give --background EMPTY_TANK_IMAGE")
    head = np.array([h if h is not None else p.front for h, p in zip(run.heads, poses)])
    tail = np.array([t if t is not None else p.back for t, p in zip(run.tails, poses)])
    return Track(np.arange(len(poses)) / info.fps, head, tail, np.array([p.heading for p in poses]),
                 np.array([p.midline for p in poses]), np.array([p.centre for p in poses]), lengths, info.fps, "marker" if marker[0] else "background")


def read_background(path) -> np.ndarray:
    """An image of the empty tank."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise ConfigError(f"--background: {path}: not an image OpenCV can read")
    return img
