"""Files of a track: ``track.csv`` (one row a frame, SI units, the robot's start frame) and rows
appended to a measurements file that ``mubot calibrate`` reads (:mod:`mubot.calibrate.measurements`)."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from ..calibrate.measurements import read_measurements
from ..errors import ConfigError
from .metrics import start_frame
from .tracker import Track

__all__ = ["write_track_csv", "append_measurement", "gait_command"]

GAITS = ("sine", "voltages", "cpg")


def write_track_csv(path: str | Path, track: Track, midline: bool = False) -> Path:
    """t_s, head, tail and centre x/y (m), heading_rad, with ``midline`` the midline's points
    front first; x along the initial heading, origin at the head at t = 0. Written whole."""
    head, tail, psi = start_frame(track)
    o, p0 = track.head[0], track.heading[0]
    rot = np.array([[np.cos(p0), -np.sin(p0)], [np.sin(p0), np.cos(p0)]])
    cols = {"t_s": track.t, "head_x_m": head[:, 0], "head_y_m": head[:, 1], "heading_rad": psi,
            "tail_x_m": tail[:, 0], "tail_y_m": tail[:, 1]}
    centre = (track.centre - o) @ rot
    cols.update(centre_x_m=centre[:, 0], centre_y_m=centre[:, 1])
    if midline:
        mid = (track.midline - o) @ rot
        for k in range(mid.shape[1]):
            cols[f"midline_{k + 1}_x_m"], cols[f"midline_{k + 1}_y_m"] = mid[:, k, 0], mid[:, k, 1]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.partial")
    np.savetxt(tmp, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="", fmt="%.9g")
    os.replace(tmp, p)
    return p


def gait_command(text: str, out: Path) -> str:
    """``--gait``: what drove the robot, as a measurements file's command (``sine A F LAG``,
    ``voltages FILE.csv``, ``cpg PRESET_OR_TOML``), file paths made relative to ``out``'s folder."""
    parts = text.split()
    if not parts or parts[0] not in GAITS:
        raise ConfigError(f"--gait: expected 'sine AMPLITUDE_V FREQUENCY_HZ PHASE_LAG_RAD', 'voltages FILE.csv' or "
                          f"'cpg PRESET_OR_TOML'; got {text!r}")
    if len(parts) == 2 and Path(parts[1]).is_file():
        parts[1] = os.path.relpath(Path(parts[1]).resolve(), out.resolve().parent)
    return " ".join(parts)


def append_measurement(path: str | Path, command: str, summary: dict) -> Path:
    """Add the track's row (command, duration_s, window_s, speed_m_s, lateral_speed_m_s) to the
    measurements file ``path`` (made if missing), checked as ``mubot calibrate`` reads it;
    the file is replaced whole, or left as it was."""
    p = Path(path)
    rows, header = [], ["command", "duration_s", "window_s", "speed_m_s", "lateral_speed_m_s"]
    if p.exists():
        read_measurements(p)
        with p.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            header = list(reader.fieldnames or []) + [h for h in header if h not in (reader.fieldnames or [])]
    w = summary["window_s"]
    rows.append({"command": command, "duration_s": f"{summary['duration_s']:.6g}", "window_s": f"{w[0]:.6g} {w[1]:.6g}",
                 "speed_m_s": f"{summary['mean_forward_speed_m_s']:.6g}",
                 "lateral_speed_m_s": f"{summary['mean_lateral_speed_m_s']:.6g}"})
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.partial.csv")
    try:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=header)
            writer.writeheader()
            writer.writerows(rows)
        try:
            read_measurements(tmp)
        except ConfigError as exc:
            raise ConfigError(f"--measurements: {exc}".replace(str(tmp), str(p))) from None
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)
    return p
