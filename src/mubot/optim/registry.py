"""``[optimizer] name`` → the optimiser: its config parser and its class (see :mod:`.base`)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ..errors import ConfigError, check_choice
from .base import Optimizer

__all__ = ["OPTIMIZERS", "DEFAULT_OPTIMIZER", "optimizer_config", "build_optimizer", "display_name"]


class Entry(NamedTuple):
    """Where an optimiser lives: its module and the names of its config parser and its class.
    Modules load on first use (scikit-learn's import alone costs about a second, and a PGPE run
    never needs it): a plugin table by name, the pattern of entry points."""

    module: str
    config_from_table: str  # (table) -> config
    build: str  # (config, mean0, sigma0, lower, upper) -> Optimizer
    display: str  # the name figures and reports print

    def load(self) -> tuple[Callable[[dict[str, Any]], Any], Callable[..., Optimizer]]:
        mod = importlib.import_module(self.module, __package__)
        return getattr(mod, self.config_from_table), getattr(mod, self.build)


OPTIMIZERS: dict[str, Entry] = {
    "pgpe": Entry(".pgpe", "pgpe_config_from_dict", "PGPE", "PGPE"),
    "cmaes": Entry(".cmaes", "cmaes_config_from_dict", "CMAES", "CMA-ES"),
    "random": Entry(".random_search", "random_config_from_dict", "RandomSearch", "random search"),
    "bo": Entry(".bo", "bo_config_from_dict", "BayesOpt", "Bayesian optimisation"),
}
#: the optimiser of an ``[optimizer]`` table without ``name`` (the thesis's)
DEFAULT_OPTIMIZER = "pgpe"


def display_name(name: str) -> str:
    """The name a report prints for the optimiser ``name`` (``name`` itself if unknown)."""
    return OPTIMIZERS[name].display if name in OPTIMIZERS else name


def optimizer_config(table: dict[str, Any]) -> tuple[str, Any]:
    """(name, config) of an ``[optimizer]`` table."""
    if not isinstance(table, dict):
        raise ConfigError(f"optimizer: expected a table [optimizer], got {table!r}")
    name = check_choice(table.get("name", DEFAULT_OPTIMIZER), "optimizer.name", tuple(OPTIMIZERS))
    rest = {k: v for k, v in table.items() if k != "name"}
    return name, OPTIMIZERS[name].load()[0](rest)


def build_optimizer(name: str, config: Any, mean0: np.ndarray, sigma0: np.ndarray, lower: np.ndarray,
                    upper: np.ndarray) -> Optimizer:
    """The optimiser ``name`` with ``config``, starting from the distribution (mean0, sigma0)."""
    return OPTIMIZERS[name].load()[1](config, mean0, sigma0, lower, upper)
