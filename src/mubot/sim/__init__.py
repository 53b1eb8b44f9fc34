"""Batched rollouts of a robot under a controller: the time loop, state, recordings, metrics."""

from .config import DEFAULT_DT, SimConfig, sim_config_from_dict
from .controllers import ControllerBatch, schedule, sine
from .recording import Recording, window_metrics
from .rollout import advance, simulate
from .state import Records, State

__all__ = ["ControllerBatch", "DEFAULT_DT", "Recording", "Records", "SimConfig", "State", "advance",
           "schedule", "sim_config_from_dict", "simulate", "sine"]
