"""``schedule``: joint voltages given at a control rate, held between commands (zero-order hold).

Row: the n_cmd × (N − 1) commands (V), row-major by command; command k acts over the steps
[k, k + 1) · steps_per_cmd, the last one to the end of the rollout. No state.
"""

from __future__ import annotations

import numpy as np

from ...errors import ConfigError
from ...numerics import jit
from .base import ControllerBatch

__all__ = ["KIND", "schedule", "pack", "command"]

KIND = 0


@jit()
def command(row, step, steps_per_cmd, nj, V):  # pragma: no cover - compiled
    """The command held at physics step ``step`` into V (V)."""
    n_cmd = row.shape[0] // nj
    k = step // steps_per_cmd
    if k > n_cmd - 1:
        k = n_cmd - 1
    for j in range(nj):
        V[j] = row[k * nj + j]


def schedule(voltages: np.ndarray, control_rate_hz: float = 20.0) -> ControllerBatch:
    """Joint voltages (V) at ``control_rate_hz``, held between commands (zero-order hold).

    ``voltages``: (n_commands, n_joints) for one rollout or (B, n_commands, n_joints)."""
    v = np.asarray(voltages, dtype=float)
    if v.ndim == 2:
        v = v[None]
    if v.ndim != 3 or v.shape[1] < 1 or v.shape[2] < 1:
        raise ConfigError(
            f"voltages: expected shape (n_commands, n_joints) or (batch, n_commands, n_joints), got {np.shape(voltages)}"
        )
    if not np.all(np.isfinite(v)):
        bad = np.argwhere(~np.isfinite(v))[0]
        raise ConfigError(f"voltages: non-finite value at index {tuple(int(i) for i in bad)}")
    if not np.isfinite(control_rate_hz) or control_rate_hz <= 0:
        raise ConfigError(f"control_rate_hz: must be > 0, got {control_rate_hz!r}")
    return ControllerBatch(KIND, pack(v), np.zeros((v.shape[0], 0)), float(control_rate_hz), v.shape[2])


def pack(voltages: np.ndarray) -> np.ndarray:
    """Rows (B, n_commands × n_joints) of voltages (B, n_commands, n_joints), V, row-major by command."""
    b, n_cmd, nj = voltages.shape
    return np.ascontiguousarray(voltages.reshape(b, n_cmd * nj))
