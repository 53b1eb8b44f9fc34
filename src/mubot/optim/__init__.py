"""Optimisers of CPG parameters behind one seam (:mod:`.base`): PGPE (thesis ch. 3) with its
truncated Gaussian, CMA-ES (NumPy, its state in arrays) with restarts, Bayesian optimisation,
uniform random search, and the step rules any gradient-following optimiser can use."""

from .base import Optimizer, key_from_dict, key_to_dict, new_key
from .pgpe import PGPE, PGPEConfig, PGPEState, pgpe_config_from_dict
from .random_search import RandomConfig, RandomSearch
from .registry import DEFAULT_OPTIMIZER, OPTIMIZERS, build_optimizer, display_name, optimizer_config
from .steps import STEPS, StepRule, ascent_step

# CMA-ES and BO live in their modules, loaded only when a run uses them (registry.py)
__all__ = ["DEFAULT_OPTIMIZER", "OPTIMIZERS", "display_name", "key_from_dict", "key_to_dict", "new_key", "Optimizer", "PGPE", "RandomConfig", "RandomSearch", "PGPEConfig", "PGPEState", "STEPS", "StepRule", "ascent_step",
           "build_optimizer", "optimizer_config", "pgpe_config_from_dict"]
