"""What a track measures, in the simulator's terms: the path in the robot's start frame (origin at
the head at t = 0, x along the initial body heading, y to its left, as a simulation's), the
metrics of :func:`mubot.sim.recording.window_metrics` over a window (the one metrics function
of mubot, fed the track as a pose whose segments all lie along the measured body heading: the
power terms are not measured, NaN), and the tail beat.

The tail beat is the tail point's lateral offset (m) from the line through the body's centroid
along the direction of swimming (the body heading averaged over SMOOTH_S): its frequency is the peak of the periodogram of that offset, detrended, over the
window (searched on a grid of 0.005 Hz up to the Nyquist frequency), its peak-to-peak amplitude
twice the amplitude of the sinusoid fitted at that frequency (the fundamental's, which a frame
rate of a few samples a beat still resolves).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import uniform_filter1d

from ..rewards import absolute_window
from ..sim.recording import window_indices, window_metrics
from .tracker import Track

__all__ = ["start_frame", "tail_offset", "tail_beat", "track_metrics", "summary", "SUMMARY_KEYS"]

#: the summary's keys and units (those of ``mubot simulate --json`` where they mean the same)
SUMMARY_KEYS = (
    ("mean_forward_speed_m_s", "m/s"),
    ("path_speed_m_s", "m/s"),
    ("mean_lateral_speed_m_s", "m/s"),
    ("mean_yaw_rate_rad_s", "rad/s"),
    ("final_heading_deg", "deg"),
    ("final_x_m", "m"),
    ("final_y_m", "m"),
    ("tail_beat_frequency_hz", "Hz"),
    ("tail_peak_to_peak_m", "m"),
    ("body_length_m", "m"),
)
F_STEP = 0.005  # Hz
F_MIN = 0.2  # Hz
SMOOTH_S = 1.0  # s


def start_frame(track: Track) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(head, tail (T, 2) m, heading (T,) rad) in the start frame."""
    o, psi0 = track.head[0], track.heading[0]
    c, s = math.cos(psi0), math.sin(psi0)
    rot = np.array([[c, -s], [s, c]])  # row vectors @ rot = rotation by −psi0
    head, tail = (track.head - o) @ rot, (track.tail - o) @ rot
    return head, tail, np.angle(np.exp(1j * (track.heading - psi0)))


def tail_offset(t: np.ndarray, centre: np.ndarray, tail: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Signed lateral offset (m) of ``tail`` (T, 2) from the line through ``centre`` along the
    heading (T,) rad averaged over SMOOTH_S (a moving mean of the unwrapped heading)."""
    k = max(1, int(round(SMOOTH_S * (len(t) - 1) / (t[-1] - t[0]))))
    psi = uniform_filter1d(np.unwrap(heading), k, mode="nearest")
    d = tail - centre
    return -np.sin(psi) * d[..., 0] + np.cos(psi) * d[..., 1]


def tail_beat(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(frequency Hz, peak-to-peak m) of the offset ``y`` sampled at times ``t`` (s)."""
    t = t - t[0]
    A = np.column_stack([np.ones_like(t), t])
    r = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]
    rate = (len(t) - 1) / t[-1]
    f = np.arange(F_MIN, 0.5 * rate, F_STEP)
    if len(f) == 0 or not np.any(r):
        return math.nan, 0.0
    ph = 2 * math.pi * np.outer(f, t)
    power = (np.cos(ph) @ r) ** 2 + (np.sin(ph) @ r) ** 2
    fb = float(f[int(np.argmax(power))])
    X = np.column_stack([np.cos(2 * math.pi * fb * t), np.sin(2 * math.pi * fb * t), np.ones_like(t), t])
    a, b = np.linalg.lstsq(X, y, rcond=None)[0][:2]
    return fb, 2.0 * math.hypot(a, b)


def track_metrics(track: Track, window: tuple[float, float] | None) -> dict[str, np.ndarray]:
    """The metrics of the track over ``window`` (s from the start; None: all), one rollout's
    arrays of shape (1,), as :meth:`mubot.sim.Recording.metrics` gives them; those of power
    (mean power, cost of transport) NaN."""
    head, _, psi = start_frame(track)
    q = np.concatenate([head, psi[:, None], psi[:, None]], axis=1)[None]  # a pose: x, y, segment yaws
    T = len(track.t)
    i0, i1 = window_indices(track.t, window)
    return window_metrics(track.t, q, np.full((1, T, 1), np.nan), np.full((1, 1), np.nan), np.zeros(1, dtype=bool),
                          np.nan, float(np.median(track.length)), track.fps, i0, i1)


def summary(track: Track, window: tuple[float, float]) -> dict:
    """The ``mubot track --json`` summary over ``window`` (s, from the start or, both <= 0, from
    the end)."""
    w = absolute_window(window, float(track.t[-1]))
    m = {k: float(v[0]) for k, v in track_metrics(track, w).items()}
    i0, i1 = window_indices(track.t, w)
    y = tail_offset(track.t, track.centre, track.tail, track.heading)
    f, p2p = tail_beat(track.t[i0:i1 + 1], y[i0:i1 + 1])
    return {**m, "final_heading_deg": math.degrees(m["final_heading_rad"]), "tail_beat_frequency_hz": f,
            "tail_peak_to_peak_m": p2p, "body_length_m": float(np.median(track.length)), "window_s": list(w),
            "duration_s": float(track.t[-1]), "frames": len(track.t), "fps": track.fps, "mode": track.mode}
