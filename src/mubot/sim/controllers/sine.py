"""``sine``: a travelling sine wave of joint voltages, V_k = A sin(2π f t − k Δφ), joint k = 0 at
the head. Row: (A V, f Hz, Δφ rad). No state."""

from __future__ import annotations

import math

import numpy as np

from ...errors import ConfigError
from ...numerics import jit, sincos
from .base import ControllerBatch

__all__ = ["KIND", "sine", "pack", "command"]

KIND = 1


@jit()
def command(row, t, nj, V):  # pragma: no cover - compiled
    """The wave at time ``t`` (s) into V (V)."""
    for j in range(nj):
        V[j] = row[0] * sincos(2.0 * math.pi * row[1] * t - j * row[2])[0]


def sine(amplitude: float | np.ndarray, frequency: float | np.ndarray, phase_lag: float | np.ndarray) -> ControllerBatch:
    """V_k(t) = A sin(2π f t − (k − 1) Δφ) on joint k (1 at the head): a wave travelling head to
    tail for Δφ > 0. Arguments in V, Hz, rad; arrays give one rollout each."""
    a, f, d = np.broadcast_arrays(*(np.atleast_1d(np.asarray(x, dtype=float)) for x in (amplitude, frequency, phase_lag)))
    for name, x in (("amplitude", a), ("frequency", f), ("phase_lag", d)):
        if x.ndim != 1 or not np.all(np.isfinite(x)):
            raise ConfigError(f"sine {name}: expected finite numbers, got {x!r}")
    if np.any(f < 0):
        raise ConfigError(f"sine frequency: must be >= 0 Hz, got {f.min():g}")
    return ControllerBatch(KIND, pack(a, f, d), np.zeros((len(a), 0)))


def pack(amplitude: np.ndarray, frequency: np.ndarray, phase_lag: np.ndarray) -> np.ndarray:
    """Rows (B, 3) of B waves: (A V, f Hz, Δφ rad) each."""
    return np.ascontiguousarray(np.stack([amplitude, frequency, phase_lag], axis=1))
