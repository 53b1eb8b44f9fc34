"""Training configuration: presets, TOML files, command-line overrides, the resolved form.

A configuration names the robot, the CPG (its structure, initial distribution and bounds), the
time settings, the fluid, the optimizer and the reward::

    name = "thesis-trial1"
    base = "thesis-trial1"      # optional: start from a preset and override below
    seed = 0
    episodes = 67
    robot = "mubot-5"           # preset, TOML file, or an inline [robot] table
    cpg = "thesis-table-4-1"    # preset, TOML file, or an inline [cpg] table
    layout = "shared"           # or "per-module" (overrides the CPG's)
    [cpg_bounds] amplitude = [1.0, 30.0]   # optional: search bounds that override the CPG's own
    mode = "in-loop"            # CPG integrated with the body (default); or "precomputed": solved
                                # first and sampled at control_rate_hz, as the thesis had to
    control_rate_hz = 20.0
    [sim]        duration_s, dt_s, record_rate_hz, threads
    [fluid]      density_kg_m3, c_d, c_f, c_m, end_terms, ...
    [optimizer]  name = "pgpe", rollouts, alpha_mu, alpha_sigma, sampling, symmetric, baseline, ...
    [reward]     preset = "thesis-trial1"  (or terms = [...], divergence_penalty)
    [backend]    kind = "local" | "ray", actors, address  (where rollouts run; never their numbers)
    [evaluation] starts, aggregate = "mean" | "min", ramp_s, state_perturbation, pose_perturbation_rad,
                 seed  (the robust objective: each reward over K perturbed starts, a soft start),
                 noise, noise_reference  (a noisy robot: σ = noise × noise_reference on the rewards
                 the optimiser sees; the answer is reported noise-free)
    [verification] starts, state_perturbation, pose_perturbation_rad, seed, tolerance  (how the
                 answer is checked at the end: dt/2, dt/4, perturbed starts; mubot.train.evaluation)
    [search]     body = { "tail.depth_m" = [lo, hi], "head.shape" = ["blunt", "pointed"], ... },
                 actuator_section = true, mass = "neutral" | "fixed" | "free",
                 size = "free" | "length" | "volume"  (co-design: the body
                 searched beside the CPG, mubot.robot.design; mubot.train.design)

``config.toml`` in a run directory is the fully resolved form (robot and CPG inline), so a run
reruns from its directory alone.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass
from typing import Any

import tomli_w

from ..cpg import MODES, CPGSpec, ParameterSpace, cpg_from_dict, read_cpg_table
from ..errors import ConfigError, check_choice, check_int, check_keys, check_number
from ..optim import DEFAULT_OPTIMIZER, Optimizer, build_optimizer, optimizer_config
from ..physics.fluid import Fluid, fluid_from_dict
from ..physics.model import check_hydrodynamics
from ..presets import PresetDir
from ..rewards import Reward, reward_from_spec
from ..robot import PRESETS as ROBOT_PRESETS
from ..robot import Robot, robot_from_dict
from ..robot.design import body_space_from_dict
from ..sim import SimConfig, sim_config_from_dict
from .design import Design
from .evaluation import EvaluationSettings, VerificationSettings, evaluation_from_dict, verification_from_dict

__all__ = ["TrainConfig", "Backend", "load_train_config", "list_presets", "apply_overrides", "set_values", "resolve"]

_TOP = ("name", "description", "base", "seed", "episodes", "robot", "cpg", "layout", "cpg_bounds", "mode", "control_rate_hz",
        "sim", "fluid", "optimizer", "reward", "backend", "evaluation", "verification", "search")
#: where an episode's rollouts run: this process (its threads), or Ray actors (mubot.cluster)
BACKENDS = ("local", "ray")


PRESETS = PresetDir("mubot.train", "config")
#: the largest seed: NumPy and pycma take seeds below 2**32
MAX_SEED = 2**32 - 1
#: the most rollouts an episode may ask for (each is a simulation held in memory at once)
MAX_ROLLOUTS = 10_000


def list_presets() -> list[str]:
    return PRESETS.names()


def _switched_optimizer(table: dict, name: object) -> dict:
    """An [optimizer] table switched to optimiser ``name``: the budget (``rollouts``) is kept, the
    previous optimiser's own settings are dropped (they mean nothing to another one)."""
    return {"name": name, **({"rollouts": table["rollouts"]} if "rollouts" in table else {})}


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if k == "optimizer" and isinstance(v, dict) and isinstance(out.get(k), dict) \
                and v.get("name", out[k].get("name")) != out[k].get("name"):
            out[k] = _merge(_switched_optimizer(out[k], v["name"]), v)
        elif isinstance(v, dict) and isinstance(out.get(k), dict) and k not in ("robot", "cpg"):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_train_config(spec: str) -> dict:
    """The raw table of a preset or file, with its ``base`` chain merged in."""
    data = PRESETS.read(spec)[0]
    seen = {spec}
    while "base" in data:
        b = data.pop("base")
        if not isinstance(b, str) or b in seen:
            raise ConfigError(f"base: expected a preset name or file, not a loop ({b!r})")
        seen.add(b)
        data = _merge(PRESETS.read(b)[0], data)
    return data


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare string


def apply_overrides(data: dict, sets: list[str], field: str = "override") -> dict:
    """``key.sub=value`` assignments (TOML values; bare words are strings) onto ``data``; errors
    start with ``field``. Setting ``optimizer.name`` to another optimiser keeps the rollouts per
    episode and drops the previous optimiser's settings."""
    pairs = []
    for s in sets:
        if "=" not in s:
            raise ConfigError(f"{field}: expected KEY=VALUE, got {s!r}")
        key, _, text = s.partition("=")
        pairs.append((key, _parse_value(text.strip())))
    return set_values(data, pairs, field)


def set_values(data: dict, pairs: list[tuple[str, Any]], field: str = "override") -> dict:
    """A copy of ``data`` with each dotted ``key`` set to its (already typed) value, as
    :func:`apply_overrides` does (the sweep and tune axes use this)."""
    out = copy.deepcopy(data)
    for key, value in pairs:
        parts = [p for p in str(key).strip().split(".") if p]
        if not parts:
            raise ConfigError(f"{field}: empty key in {key!r}")
        node = out
        for depth, p in enumerate(parts[:-1]):
            if depth == 0 and p in ("robot", "cpg") and isinstance(node.get(p), str):
                # a preset reference: expand it into its table so a key inside can be set
                node[p] = copy.deepcopy(_robot_table(node[p]) if p == "robot" else _cpg_table(node[p]))
            if not isinstance(node.get(p, {}), dict):
                raise ConfigError(f"{field}: {'.'.join(parts[:-1])} is not a table")
            node = node.setdefault(p, {})
        if parts == ["optimizer", "name"] and value != node.get("name", DEFAULT_OPTIMIZER):
            node = out["optimizer"] = _switched_optimizer(node, value)
        node[parts[-1]] = copy.deepcopy(value)
    return out


@dataclass(frozen=True)
class Backend:
    """``[backend]``: ``kind`` local or ray; with ray, ``actors`` (each a warm simulator) and the
    cluster's ``address`` ("" starts a local Ray instance). It changes where rollouts run, never
    their numbers."""

    kind: str = "local"
    actors: int = 2
    address: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "actors": self.actors, "address": self.address}


def backend_from_dict(table: Any) -> Backend:
    if table is None:
        return Backend()
    if not isinstance(table, dict):
        raise ConfigError(f"backend: expected a table [backend], got {table!r}")
    check_keys(table, "backend", ("kind", "actors", "address"))
    kind = check_choice(table.get("kind", "local"), "backend.kind", BACKENDS)
    actors = check_int(table.get("actors", 2), "backend.actors", minimum=1, maximum=10_000)
    address = table.get("address", "")
    if not isinstance(address, str):
        raise ConfigError(f"backend.address: expected a string (host:port or \"auto\"), got {address!r}")
    if kind == "local":
        for key in ("actors", "address"):
            if key in table:
                raise ConfigError(f"backend.{key}: only with backend.kind = \"ray\" (the local backend runs rollouts "
                                  f"in this process's threads: sim.threads)")
    return Backend(kind, actors, address)


@dataclass
class TrainConfig:
    """A resolved training configuration."""

    name: str
    description: str
    seed: int
    episodes: int
    robot: Robot
    cpg: CPGSpec
    space: ParameterSpace
    mode: str
    control_rate: float
    sim: SimConfig
    fluid: Fluid
    optimizer_name: str
    optimizer: Any  # the optimiser's config (e.g. PGPEConfig); .popsize rollouts per episode
    reward: Reward
    table: dict  # the resolved TOML table (written as config.toml)
    backend: Backend = Backend()
    evaluation: EvaluationSettings = EvaluationSettings()
    verification: VerificationSettings = VerificationSettings()
    design: Design | None = None  # the optimiser's space: the CPG's, and the body's with [search] body

    def __post_init__(self) -> None:
        if self.design is None:
            self.design = Design(self.space)

    def to_toml(self) -> str:
        return tomli_w.dumps(self.table)

    def make_optimizer(self) -> Optimizer:
        """The configured optimiser, starting from the CPG's initial distribution (Table 4-1) and,
        with a body search, from the base robot's body."""
        sp = self.design
        return build_optimizer(self.optimizer_name, self.optimizer, sp.defaults(), sp.sigma(self.cpg.sigma), sp.lower(),
                               sp.upper())


def _robot_table(spec: Any) -> dict:
    if isinstance(spec, dict):
        return spec
    if not isinstance(spec, str):
        raise ConfigError("robot: expected a preset name, a TOML file or a [robot] table")
    return tomllib.loads(ROBOT_PRESETS.source_text(spec)) if spec else {}


def _cpg_table(spec: Any) -> dict:
    """The table of the ``cpg`` setting, read but not parsed (the CPG is parsed once, at the
    robot's size, by :func:`resolve`)."""
    if isinstance(spec, dict):
        return spec
    if not isinstance(spec, str):
        raise ConfigError("cpg: expected a preset name, a TOML file or a [cpg] table")
    return read_cpg_table(spec)[0]


def resolve(data: dict) -> TrainConfig:
    """Validate a raw table and resolve every reference (robot, CPG, presets) in it."""
    check_keys(data, "", _TOP)
    name = data.get("name", "train")
    if not isinstance(name, str) or not name:
        raise ConfigError("name: expected a non-empty string")
    seed = check_int(data.get("seed", 0), "seed", minimum=0, maximum=MAX_SEED)
    episodes = check_int(data.get("episodes", 67), "episodes", minimum=1, maximum=1_000_000)
    rtab = _robot_table(data.get("robot", "mubot-5"))
    robot = robot_from_dict(rtab, source=rtab.get("name", "robot"))
    check_hydrodynamics(robot)  # before any run directory exists
    ctab = dict(_cpg_table(data.get("cpg", "thesis-table-4-1")))
    if "layout" in data and isinstance(ctab.get("search", {}), dict):  # (a search that is no table: refused by the parse)
        ctab["search"] = {**ctab.get("search", {}), "layout": data["layout"]}
    if "cpg_bounds" in data:  # a training's own box over the CPG's (the bounds parse checks each entry)
        if not isinstance(data["cpg_bounds"], dict) or not isinstance(ctab.get("bounds", {}), dict):
            raise ConfigError(f"cpg_bounds: expected a table of [lower, upper] pairs, got {data['cpg_bounds']!r}")
        ctab["bounds"] = {**ctab.get("bounds", {}), **data["cpg_bounds"]}
    if check_choice(ctab.get("model", "modular"), "cpg.model", ("modular", "original")) != "modular":
        raise ConfigError("cpg: training needs a modular network (model = \"modular\")")
    spec = cpg_from_dict(ctab, source=ctab.get("name", "cpg"), modules=robot.n_joints)
    if spec.sigma is None:
        raise ConfigError("cpg.search.sigma: the initial standard deviations are missing (see thesis-table-4-1)")
    mode = check_choice(data.get("mode", "in-loop"), "mode", MODES)
    rate = check_number(data.get("control_rate_hz", 20.0), "control_rate_hz", minimum=0.0, strict_min=True)
    simtab = data.get("sim", {})
    if not isinstance(simtab, dict):
        raise ConfigError(f"sim: expected a table [sim], got {simtab!r}")
    simtab = dict(simtab)
    simtab.setdefault("record_rate_hz", 10.0)
    sim = sim_config_from_dict(simtab)
    fluid = fluid_from_dict(data.get("fluid"))
    opt_name, opt = optimizer_config(data.get("optimizer", {}))
    check_int(opt.popsize, "optimizer.rollouts", maximum=MAX_ROLLOUTS)  # a batch that fits in memory
    reward = reward_from_spec(data.get("reward", "thesis-trial1"))
    reward.check_duration(sim.duration)
    backend = backend_from_dict(data.get("backend"))
    evaluation = evaluation_from_dict(data.get("evaluation"))
    verification = verification_from_dict(data.get("verification"))
    body_space = body_space_from_dict(data.get("search"), rtab, robot, fluid.density)
    # everything the run will build, checked now rather than after the training: the voltage
    # table at the control rate (and, precomputed, the CPG's own grid)
    for dt in (sim.dt, min(sim.dt, 1e-3)) if mode == "precomputed" else (sim.dt,):
        try:
            SimConfig(duration=sim.duration, dt=dt, record_rate=rate)
        except ConfigError:
            raise ConfigError(f"control_rate_hz: {rate:g} Hz: its period must be a whole number of physics steps "
                              f"(dt = {dt:g} s) and divide the {sim.duration:g} s rollout") from None
    table = {
        "name": name,
        "description": data.get("description", ""),
        "seed": seed,
        "episodes": episodes,
        "mode": mode,
        "control_rate_hz": rate,
        "sim": sim.to_dict(),
        "fluid": fluid.to_dict(),
        "optimizer": {"name": opt_name, **opt.to_dict()},
        "reward": reward.to_dict(),
        "robot": rtab,
        "cpg": spec.to_table(),
    }
    if backend != Backend():
        table["backend"] = backend.to_dict()
    # written only where set: the configurations (and checkpoints) of runs without them keep their bytes
    if evaluation != EvaluationSettings():
        table["evaluation"] = evaluation.to_dict()
    if verification != VerificationSettings():
        table["verification"] = verification.to_dict()
    if body_space is not None:
        table["search"] = {"body": body_space.to_dict(), **body_space.constraint_table()}
    return TrainConfig(name, table["description"], seed, episodes, robot, spec, spec.space, mode, rate, sim,
                       fluid, opt_name, opt, reward, table, backend, evaluation, verification, Design(spec.space, body_space))
