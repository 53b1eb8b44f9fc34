"""Measurement files for ``mubot calibrate``: one row per gait run on the real robot.

CSV with a header; columns (SI units):

  command              what drove the robot: ``sine A F LAG`` (V, Hz, rad), ``voltages FILE.csv``
                       (a voltage table, as ``mubot simulate --voltages``) or ``cpg PRESET_OR_TOML``;
                       or ``prior PARAMETER``: not a gait but what is known of a parameter before
                       the fit (its ``value`` and ``value_sd`` columns), see below
  mode                 optional, ``cpg`` rows: ``in-loop`` (default) or ``precomputed`` (the CPG
                       solved first and held at ``control_rate_hz``, as the thesis did, ch. 2)
  control_rate_hz      optional, ``cpg`` rows in the precomputed mode: the hold rate (default 20)
  duration_s           the run's length (default 11)
  window_s             the averaging window ``T0 T1`` (default: the final 3 s)
  speed_m_s            the measured mean forward speed (required)
  joint_amplitude_rad  optional: the joints' mean half peak-to-peak angle over the window
  lateral_speed_m_s    optional: the mean lateral speed
  power_w              optional: the mean Joule power per actuator

Each measured column may have a ``…_sd`` column, its standard deviation (default: 2 % of the value,
at least 1e-3 of the column's largest value). Paths in ``command`` are relative to the file.

A ``prior PARAMETER`` row (a name of ``mubot.calibrate.fit.FITTABLE``, SI units) gives ``value``
and ``value_sd`` (both required): a Gaussian prior, one more residual (p − value)/value_sd in the
fit, which is then a maximum a posteriori estimate and its intervals the posterior's. It lets a
few measured gaits fit parameters that physics bounds (a section that must hold its actuator)
without the data alone identifying them; priors of parameters not fitted are not used.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import ConfigError

__all__ = ["Measurement", "QUANTITIES", "read_measurements"]

#: the measured quantities a row can give, their column names
QUANTITIES = ("speed_m_s", "joint_amplitude_rad", "lateral_speed_m_s", "power_w")
COMMANDS = ("sine", "voltages", "cpg", "prior")
#: the CPG modes a ``cpg`` row can run in (mubot.cpg.MODES)
MODES = ("in-loop", "precomputed")
#: relative standard deviation of a measurement without its ``_sd`` column
DEFAULT_REL_SD = 0.02


@dataclass(frozen=True)
class Measurement:
    """One measured gait: the command, its timing, the measured values and their σ (a prior
    row: kind ``prior``, args (parameter,), values and sd ``{"value": …}``)."""

    line: int
    kind: str  # sine | voltages | cpg | prior
    args: tuple  # (A, F, LAG) | (path,) | (spec,) | (parameter,)
    duration: float
    window: tuple[float, float]
    values: dict[str, float]
    sd: dict[str, float]
    mode: str = "in-loop"  # cpg rows: in-loop | precomputed
    control_rate: float = 20.0  # Hz, the precomputed CPG's hold rate


def _number(text: str, where: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ConfigError(f"{where}: not a number: {text!r}") from None
    if not math.isfinite(x):
        raise ConfigError(f"{where}: non-finite value {text!r}")
    return x


def _command(text: str, where: str, base: Path) -> tuple[str, tuple]:
    parts = text.split()
    if not parts or parts[0] not in COMMANDS:
        raise ConfigError(f"{where}: command must start with one of {', '.join(COMMANDS)}; got {text!r}")
    kind = parts[0]
    if kind == "prior":
        if len(parts) != 2:
            raise ConfigError(f"{where}: expected 'prior PARAMETER', got {text!r}")
        return kind, (parts[1],)
    if kind == "sine":
        if len(parts) != 4:
            raise ConfigError(f"{where}: expected 'sine AMPLITUDE_V FREQUENCY_HZ PHASE_LAG_RAD', got {text!r}")
        return kind, tuple(_number(p, where) for p in parts[1:])
    if len(parts) != 2:
        raise ConfigError(f"{where}: expected '{kind} FILE', got {text!r}")
    target = parts[1]
    path = base / target
    if kind == "voltages" or target.endswith(".toml"):
        if not path.is_file():
            raise ConfigError(f"{where}: file {str(path)!r} not found")
        return kind, (str(path),)
    return kind, (target,)


def _prior(row: dict[str, str], line: int, where: str, args: tuple) -> tuple[Measurement, dict[str, float]]:
    """A ``prior PARAMETER`` row: its value and σ; no gait columns."""
    gait = [c for c in ("mode", "control_rate_hz", "duration_s", "window_s", *QUANTITIES) if (row.get(c) or "").strip()]
    if gait:
        raise ConfigError(f"{where}: {gait[0]}: a prior row gives only value and value_sd")
    for c in ("value", "value_sd"):
        if not (row.get(c) or "").strip():
            raise ConfigError(f"{where}: {c}: missing (a prior row needs value and value_sd)")
    value, sd = _number(row["value"], f"{where}: value"), _number(row["value_sd"], f"{where}: value_sd")
    if sd <= 0:
        raise ConfigError(f"{where}: value_sd: must be > 0, got {sd:g}")
    return Measurement(line, "prior", args, 0.0, (0.0, 0.0), {"value": value}, {"value": sd}), {}


def _mode(row: dict[str, str], where: str, kind: str) -> tuple[str, float]:
    """The ``mode`` and ``control_rate_hz`` columns of a gait row (cpg rows only)."""
    mode = (row.get("mode") or "").strip() or "in-loop"
    given = (row.get("mode") or "").strip() or (row.get("control_rate_hz") or "").strip()
    if given and kind != "cpg":
        raise ConfigError(f"{where}: mode: only for cpg rows (a CPG in-loop or precomputed)")
    if mode not in MODES:
        raise ConfigError(f"{where}: mode: expected one of {', '.join(MODES)}; got {mode!r}")
    rate = _number(row["control_rate_hz"], f"{where}: control_rate_hz") if (row.get("control_rate_hz") or "").strip() else 20.0
    if rate <= 0:
        raise ConfigError(f"{where}: control_rate_hz: must be > 0, got {rate:g}")
    return mode, rate


def _row(row: dict[str, str], line: int, path: Path) -> tuple[Measurement, dict[str, float]]:
    where = f"{path}, line {line}"
    if not (row.get("command") or "").strip():
        raise ConfigError(f"{where}: command: missing")
    kind, args = _command(row["command"], f"{where}: command", path.parent)
    if kind == "prior":
        return _prior(row, line, where, args)
    if (row.get("value") or "").strip() or (row.get("value_sd") or "").strip():
        raise ConfigError(f"{where}: value: only for prior rows")
    mode, rate = _mode(row, where, kind)
    duration = _number(row["duration_s"], f"{where}: duration_s") if (row.get("duration_s") or "").strip() else 11.0
    if duration <= 0:
        raise ConfigError(f"{where}: duration_s: must be > 0, got {duration:g}")
    if (row.get("window_s") or "").strip():
        w = row["window_s"].split()
        if len(w) != 2:
            raise ConfigError(f"{where}: window_s: expected 'T0 T1' in s, got {row['window_s']!r}")
        window = (_number(w[0], f"{where}: window_s"), _number(w[1], f"{where}: window_s"))
    else:
        window = (max(0.0, duration - 3.0), duration)
    if not 0.0 <= window[0] < window[1] <= duration:
        raise ConfigError(f"{where}: window_s: expected 0 <= T0 < T1 <= duration_s ({duration:g}), got {window}")
    values = {q: _number(row[q], f"{where}: {q}") for q in QUANTITIES if (row.get(q) or "").strip()}
    if "speed_m_s" not in values:
        raise ConfigError(f"{where}: speed_m_s: missing (the measured mean forward speed)")
    sd = {}
    for q in values:
        if (row.get(f"{q}_sd") or "").strip():
            sd[q] = _number(row[f"{q}_sd"], f"{where}: {q}_sd")
            if sd[q] <= 0:
                raise ConfigError(f"{where}: {q}_sd: must be > 0, got {sd[q]:g}")
    return Measurement(line, kind, args, duration, window, values, sd, mode, rate), values


def read_measurements(path: str | Path) -> list[Measurement]:
    """The rows of a measurements CSV (schema: module docstring), checked; σ filled in."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"measurements: file {str(p)!r} not found")
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames or []
            rows = list(reader)
    except UnicodeDecodeError as exc:
        raise ConfigError(f"measurements: {p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except csv.Error as exc:
        raise ConfigError(f"measurements: {p}: not a CSV file ({exc})") from None
    allowed = {"command", "mode", "control_rate_hz", "duration_s", "window_s", "value", "value_sd", *QUANTITIES,
               *(f"{q}_sd" for q in QUANTITIES)}
    unknown = [h for h in header if h not in allowed]
    if unknown:
        raise ConfigError(f"measurements: {p}: unknown column {unknown[0]!r}; columns: {', '.join(sorted(allowed))}")
    if "command" not in header or "speed_m_s" not in header:
        raise ConfigError(f"measurements: {p}: needs the columns command and speed_m_s")
    parsed = [_row(r, i, p) for i, r in enumerate(rows, start=2) if any((v or "").strip() for v in r.values())]
    if not any(m.kind != "prior" for m, _ in parsed):
        raise ConfigError(f"measurements: {p}: no measurement rows")
    scale = {q: max(abs(v[q]) for _, v in parsed if q in v) for q in QUANTITIES if any(q in v for _, v in parsed)}
    out = []
    for m, values in parsed:
        if m.kind == "prior":
            out.append(m)
            continue
        sd = {q: m.sd.get(q, max(DEFAULT_REL_SD * abs(v), 1e-3 * scale[q])) for q, v in values.items()}
        out.append(replace(m, sd=sd))
    return out
