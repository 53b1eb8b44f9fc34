"""Sweep files: a base training configuration and axes of settings, expanded into points.

    name = "bodies"              # optional; the default output is sweeps/NAME
    base = "thesis-trial1"       # a training preset or TOML file
    mode = "grid"                # every combination of the axes; "zip": the i-th value of each
    seeds = [0, 1, 2]            # a seeds axis (always crossed with the others)
    [set]                        # settings every point shares
    episodes = 20
    "sim.duration_s" = 5.0
    [axes]                       # any training setting (dotted key) and its list of values
    robot = ["mubot-5", "mubot-9"]
    "optimizer.name" = ["pgpe", "cmaes"]

Every point is validated (resolved) before the first run, so a bad value fails in one line, not
half-way through a sweep.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError, check_choice, check_int, check_keys
from ..presets import read_toml_file
from ..train.config import MAX_SEED, load_train_config, resolve, set_values

__all__ = ["Sweep", "Point", "load_sweep", "sweep_from_dict"]

MODES = ("grid", "zip")
MAX_POINTS = 100_000


@dataclass(frozen=True)
class Point:
    """One training run of a sweep: its index, axis values, seed and full configuration table."""

    index: int
    values: tuple[tuple[str, Any], ...]
    seed: int
    table: dict = field(compare=False, repr=False)

    @property
    def name(self) -> str:
        """The run directory's name: index, then key=value of each axis (long values numbered)."""
        parts = [f"{k}={_short(v)}" for k, v in self.values] + [f"seed={self.seed}"]
        return f"{self.index:03d}_" + "_".join(parts)


def _short(v: Any) -> str:
    text = str(v) if isinstance(v, (str, int, float, bool)) else "table"
    text = re.sub(r"[^A-Za-z0-9.+-]+", "-", Path(text).stem if "/" in text else text)
    return text[:40] or "x"


@dataclass(frozen=True)
class Sweep:
    name: str
    base: str
    mode: str
    seeds: tuple[int, ...]
    fixed: tuple[tuple[str, Any], ...]
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    source: dict = field(compare=False, repr=False)

    @property
    def axis_names(self) -> list[str]:
        return [k for k, _ in self.axes]

    @property
    def size(self) -> int:
        """The number of runs (points times seeds), without building them."""
        return len(self.seeds) * _count(self.axes, self.mode)

    def points(self, progress: Callable[[int, int], None] | None = None) -> list[Point]:
        """Every point, validated (``progress(done, total)`` as they are); seeds vary fastest."""
        base = load_train_config(self.base)
        keys = self.axis_names
        values = [v for _, v in self.axes]
        combos = list(itertools.product(*values)) if self.mode == "grid" else list(zip(*values))
        if not keys:
            combos = [()]
        out = []
        for combo in combos:
            for seed in self.seeds:
                pairs = list(zip(keys, combo))
                table = set_values(base, [*self.fixed, *pairs, ("seed", seed)], field="sweep")
                where = ", ".join(f"{k} = {v!r}" for k, v in pairs) or "the base"
                try:
                    resolve(table)
                except ConfigError as exc:
                    raise ConfigError(f"sweep: the point {where}, seed {seed}: {exc}") from None
                out.append(Point(len(out), tuple(pairs), seed, table))
                if progress:
                    progress(len(out), self.size)
        return out


def _flatten(table: dict, prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in table.items():
        key = f"{prefix}{k}"
        out += _flatten(v, key + ".") if isinstance(v, dict) else [(key, v)]
    return out


def sweep_from_dict(data: Any, source: str = "sweep") -> Sweep:
    """A :class:`Sweep` from a parsed sweep file (schema: the module docstring)."""
    if not isinstance(data, dict):
        raise ConfigError(f"sweep: expected a table, got {data!r}")
    check_keys(data, "sweep", ("name", "base", "mode", "seeds", "set", "axes"))
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise ConfigError("sweep.base: expected a training preset or TOML file (e.g. base = \"thesis-trial1\")")
    mode = check_choice(data.get("mode", "grid"), "sweep.mode", MODES)
    seeds = data.get("seeds", [load_train_config(base).get("seed", 0)])
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"sweep.seeds: expected a non-empty list of whole numbers, got {seeds!r}")
    seeds = tuple(check_int(s, "sweep.seeds", minimum=0, maximum=MAX_SEED) for s in seeds)
    _no_repeats(seeds, "sweep.seeds")
    for name in ("set", "axes"):
        if not isinstance(data.get(name, {}), dict):
            raise ConfigError(f"sweep.{name}: expected a table [{name}]")
    axes = []
    for key, values in _flatten(data.get("axes", {})):
        if key in ("seed", "seeds"):
            raise ConfigError("sweep.axes: give the seeds as seeds = [...] at the top")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep.axes.{key}: expected a non-empty list of values, got {values!r}")
        _no_repeats(values, f"sweep.axes.{key}")
        axes.append((key, tuple(values)))
    if mode == "zip" and len({len(v) for _, v in axes}) > 1:
        raise ConfigError("sweep.axes: mode = \"zip\" needs lists of one length; got "
                          + ", ".join(f"{k} ({len(v)})" for k, v in axes))
    n = len(seeds) * (max(1, _count(axes, mode)))
    if n > MAX_POINTS:
        raise ConfigError(f"sweep: {n} runs; at most {MAX_POINTS}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9._-]+", name):
        raise ConfigError(f"sweep.name: expected letters, digits, '.', '_' or '-', got {name!r}")
    return Sweep(name, base, mode, seeds, tuple(_flatten(data.get("set", {}))), tuple(axes), data)


def _no_repeats(values, field: str) -> None:
    """Refuse a value given twice (the same training run twice, under two names)."""
    seen = []
    for v in values:
        if v in seen:
            raise ConfigError(f"{field}: {v!r} is given twice; each value once")
        seen.append(v)


def _count(axes, mode: str) -> int:
    if not axes:
        return 1
    if mode == "zip":
        return len(axes[0][1])
    n = 1
    for _, v in axes:
        n *= len(v)
    return n


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep file."""
    data = read_toml_file(path, "SWEEP")
    return sweep_from_dict(data, source=str(Path(path)))
