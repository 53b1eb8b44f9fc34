"""Matsuoka central pattern generators (thesis ch. 2): networks, their parameter spaces and TOML
descriptions, integration alone or driving the robot, steady-state analysis."""

from .analysis import OscillationStats, SteadyState, analyze, gait_stats, steady_state
from .integration import (MODES, CPGRollout, NetworkTrajectory, Start, cpg_controller, cpg_rollout, integrate, precomputed_controller,
                          soft_start)
from .io import CPGSpec, cpg_controller_from_spec, cpg_from_dict, list_presets, load_cpg, read_cpg_table, write_cpg_toml
from .network import COUPLINGS, MatsuokaNetwork, ModularNetwork, OriginalNetwork, SymmetricStateWarning, compile_networks
from .params import ALL_PARAMETERS, DEFAULT_BOUNDS, LAYOUTS, PARAMETERS, ParameterSpace

__all__ = [
    "ALL_PARAMETERS", "COUPLINGS", "CPGRollout", "CPGSpec", "DEFAULT_BOUNDS", "LAYOUTS", "MODES", "MatsuokaNetwork", "ModularNetwork",
    "NetworkTrajectory", "OriginalNetwork", "OscillationStats", "SteadyState", "PARAMETERS", "ParameterSpace", "Start", "SymmetricStateWarning",
    "analyze", "cpg_controller", "gait_stats", "steady_state", "compile_networks", "cpg_controller_from_spec", "cpg_from_dict", "cpg_rollout", "integrate", "list_presets",
    "load_cpg", "precomputed_controller", "read_cpg_table", "soft_start", "write_cpg_toml",
]
