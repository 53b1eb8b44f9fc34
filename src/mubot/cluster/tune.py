"""Hyper-parameter search of training settings with Optuna (the thesis tuned its learning rates
by hand and names automating it as future work).

    name = "trial1-rates"
    base = "thesis-trial1"          # the training preset or TOML tuned
    trials = 30
    seeds = [0]                     # each trial trains once per seed; its value is the mean
    objective = "final_reward"      # or final_speed_m_s, best_reward
    sampler_seed = 0
    [set]                           # settings every trial shares
    episodes = 67
    [space]                         # a dotted training key and its range
    "optimizer.alpha_mu" = {low = 0.02, high = 2.0, log = true}
    "optimizer.rollouts" = {choices = [5, 10, 15, 20]}
    [pruning]                       # Optuna's median pruner on the learning curve
    enabled = true
    warmup_episodes = 10
    startup_trials = 5

Trials run in this process (``workers`` at once, each a training on its own thread: the time loop
releases the GIL) with pruning, or as Ray tasks in batches of ``workers`` (no pruning: a task's
learning curve arrives when it has finished). The study lives in ``DIR/study.log`` (Optuna's
journal), so an interrupted search resumes: a trial killed or stopped by Ctrl-C is rerun once,
first, and TPE is seeded by ``sampler_seed`` and each trial's place in the search, so the study
asks the same trials as one never interrupted. With several workers each batch is asked before
it runs, so the search does not depend on the order trials finish in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError, check_bool, check_choice, check_int, check_keys, check_number
from ..presets import read_toml_file
from ..train.config import MAX_SEED, load_train_config, resolve, set_values
from .sweep import _flatten

__all__ = ["Tune", "Dimension", "load_tune", "tune_from_dict", "OBJECTIVES", "EXTRA"]

OBJECTIVES = ("final_reward", "final_speed_m_s", "best_reward")
EXTRA = 'pip install "mubot[cluster]" (or ".[cluster]" in a checkout)'


@dataclass(frozen=True)
class Dimension:
    key: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple | None = None

    def suggest(self, trial) -> Any:
        if self.choices is not None:
            return trial.suggest_categorical(self.key, list(self.choices))
        if isinstance(self.low, int) and isinstance(self.high, int) and (self.step is None or isinstance(self.step, int)):
            return trial.suggest_int(self.key, self.low, self.high, step=self.step or 1, log=self.log)
        return trial.suggest_float(self.key, self.low, self.high, log=self.log, step=self.step)


@dataclass(frozen=True)
class Tune:
    name: str
    base: str
    trials: int
    seeds: tuple[int, ...]
    objective: str
    sampler_seed: int
    fixed: tuple[tuple[str, Any], ...]
    space: tuple[Dimension, ...]
    pruning: bool
    warmup_episodes: int
    startup_trials: int
    source: dict = field(compare=False, repr=False)

    def table(self, params: dict[str, Any], seed: int) -> dict:
        """The training table of one trial's settings and seed."""
        return set_values(load_train_config(self.base), [*self.fixed, *params.items(), ("seed", seed)], field="tune")


def _dimension(key: str, spec: Any) -> Dimension:
    where = f"tune.space.{key}"
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: expected {{low = ..., high = ...[, log = true]}} or {{choices = [...]}}, got {spec!r}")
    check_keys(spec, where, ("low", "high", "log", "step", "choices"))
    if "choices" in spec:
        if not isinstance(spec["choices"], list) or not spec["choices"]:
            raise ConfigError(f"{where}.choices: expected a non-empty list")
        return Dimension(key, choices=tuple(spec["choices"]))
    if "low" not in spec or "high" not in spec:
        raise ConfigError(f"{where}: needs low and high (or choices)")
    lo, hi = check_number(spec["low"], f"{where}.low"), check_number(spec["high"], f"{where}.high")
    log = check_bool(spec.get("log", False), f"{where}.log")
    if not lo < hi or (log and lo <= 0):
        raise ConfigError(f"{where}: expected low < high{' and low > 0 (log)' if log else ''}, got {lo:g}, {hi:g}")
    step = spec.get("step")
    if step is not None:
        check_number(step, f"{where}.step", minimum=0.0, strict_min=True)
    return Dimension(key, spec["low"], spec["high"], log, step)


_DIM_KEYS = {"low", "high", "log", "step", "choices"}


def _space_items(table: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """(dotted key, range) of [space]: tables are followed down to the ones that are ranges."""
    out = []
    for k, v in table.items():
        if isinstance(v, dict) and not (_DIM_KEYS & set(v)):
            out += _space_items(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def tune_from_dict(data: Any, source: str = "tune") -> Tune:
    """A :class:`Tune` from a parsed tune file (schema: the module docstring); every point of its
    space's corners is resolved now, so a bad key fails before the first trial."""
    if not isinstance(data, dict):
        raise ConfigError(f"tune: expected a table, got {data!r}")
    check_keys(data, "tune", ("name", "base", "trials", "seeds", "objective", "sampler_seed", "set", "space", "pruning"))
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise ConfigError("tune.base: expected a training preset or TOML file (e.g. base = \"thesis-trial1\")")
    seeds = data.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"tune.seeds: expected a non-empty list of whole numbers, got {seeds!r}")
    space = data.get("space")
    if not isinstance(space, dict) or not space:
        raise ConfigError("tune.space: expected a table of settings and their ranges")
    pr = data.get("pruning", {})
    if not isinstance(pr, dict):
        raise ConfigError("tune.pruning: expected a table [pruning]")
    check_keys(pr, "tune.pruning", ("enabled", "warmup_episodes", "startup_trials"))
    t = Tune(str(data.get("name", Path(source).stem)), base, check_int(data.get("trials", 30), "tune.trials", minimum=1, maximum=100_000),
             tuple(check_int(s, "tune.seeds", minimum=0, maximum=MAX_SEED) for s in seeds),
             check_choice(data.get("objective", "final_reward"), "tune.objective", OBJECTIVES),
             check_int(data.get("sampler_seed", 0), "tune.sampler_seed", minimum=0, maximum=MAX_SEED), tuple(_flatten(data.get("set", {}))),
             tuple(_dimension(k, v) for k, v in _space_items(space)), check_bool(pr.get("enabled", True), "tune.pruning.enabled"),
             check_int(pr.get("warmup_episodes", 10), "tune.pruning.warmup_episodes", minimum=0),
             check_int(pr.get("startup_trials", 5), "tune.pruning.startup_trials", minimum=0), data)
    base = {d.key: (d.choices[0] if d.choices else d.low) for d in t.space}
    probes = [("the low corner", base), ("the high corner", {d.key: (d.choices[0] if d.choices else d.high) for d in t.space})]
    probes += [(f"{d.key} = {c!r}", {**base, d.key: c}) for d in t.space if d.choices for c in d.choices[1:]]
    for where, params in probes:
        try:
            resolve(t.table(params, t.seeds[0]))
        except ConfigError as exc:
            raise ConfigError(f"tune.space: at {where} {params}: {exc}") from None
    return t


def load_tune(path: str | Path) -> Tune:
    data = read_toml_file(path, "TUNE")
    return tune_from_dict(data, str(Path(path)))
