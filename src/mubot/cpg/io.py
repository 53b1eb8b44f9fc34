"""CPG descriptions in TOML: presets (thesis Tables 2-1, 2-2, 4-1) and user files.

Modular network (eq. 2.2)::

    model = "modular"
    modules = 4                 # one per joint; resized to the robot's joint count when it drives one
    coupling = "thesis"         # or "antisymmetric", or "phase-bias" (a head -> tail chain, no feedback link)
    chain = true                # module k-1 -> module k
    feedback_from = 4           # module feeding the head module (0: none); "tail" = the last
    gain_v = 1.0                # volts per unit of y_out (not with parameters.amplitude)
    feedback_gain = 0.0         # closed loop: joint angle (rad) into the module's inputs
    [parameters]                # one value for all modules, or a list per module
    b = 2.5  tau1 = 0.02  tau2 = 0.06  a = 2.7  w = 0.1  u = 25.0
    beta = 1.0                  # phase-bias: the phase bias of each link (rad)
    amplitude = 12.0            # the amplitude mode: steady peak |V| of each module (V), gains set to it
    [initial]                   # neuron order of eq. 2.5; a shorter list is tiled over the neurons
    x = [1, 0, 0.5, 0]
    x_adapt = [0.25, 0, 0.1, 0]
    [search]                    # learning: layout and initial standard deviations (Table 4-1)
    layout = "shared"
    sigma = {b = 0.625, ...}
    [bounds]                    # truncation of the sampling distribution
    b = [0.5, 10.0] ...

Original network (eq. 2.1): ``model = "original"``, ``neurons``, ``topology = "ring"`` (neuron i
inhibited by neuron i − 1, neuron 1 by neuron n) or a full ``inhibition`` matrix, ``a``, ``b``,
``tau``, ``tau_x``, ``s`` and ``[initial]``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from ..errors import ConfigError, check_bool, check_choice, check_int, check_keys, check_number
from ..plain import plain
from ..presets import PresetDir
from ..sim.controllers import ControllerBatch
from .integration import MODES, cpg_controller, precomputed_controller
from .network import COUPLINGS, ModularNetwork, OriginalNetwork
from .params import ALL_PARAMETERS, DEFAULT_BOUNDS, LAYOUTS, OPTIONAL_PARAMETERS, PARAMETERS, ParameterSpace

__all__ = ["CPGSpec", "PRESETS", "list_presets", "load_cpg", "read_cpg_table", "cpg_from_dict", "write_cpg_toml", "cpg_controller_from_spec"]

PRESETS = PresetDir("mubot.cpg", "cpg")
_MOD_KEYS = ("name", "description", "model", "modules", "coupling", "chain", "feedback_from", "gain_v",
             "feedback_gain", "parameters", "initial", "search", "bounds")
_ORIG_KEYS = ("name", "description", "model", "neurons", "topology", "inhibition", "a", "b", "tau", "tau_x", "s", "initial")
#: a modular network's parameters where a description gives none: Table 2-2
TABLE_2_2 = {"b": 2.5, "tau1": 0.02, "tau2": 0.06, "a": 2.7, "w": 0.1, "u": 25.0}
#: its initial state (eq. 2.5 order, tiled over the modules)
TABLE_2_2_INITIAL = {"x": [1.0, 0.0, 0.5, 0.0], "x_adapt": [0.25, 0.0, 0.1, 0.0]}


@dataclass(frozen=True)
class CPGSpec:
    """A parsed CPG description, immutable: the network, for modular ones the search space, and
    the resolved table it was parsed from (:meth:`to_table`, what a file of it holds). A variant
    (more modules) is derived from that table by :meth:`resized`, parsed once."""

    name: str
    model: str
    network: ModularNetwork | OriginalNetwork
    table: dict[str, Any] = field(repr=False)  # the resolved table; read it through to_table()
    space: ParameterSpace | None = None
    sigma: np.ndarray | None = None  # initial standard deviations in the space's layout
    description: str = ""

    def to_table(self) -> dict[str, Any]:
        """The resolved ``[cpg]`` table of this CPG (a copy: what :func:`write_cpg_toml` writes and
        :func:`cpg_from_dict` parses back to the same CPG)."""
        return copy.deepcopy(self.table)

    def resized(self, modules: int) -> "CPGSpec":
        """The same modular CPG with ``modules`` modules (one per joint of a longer robot):
        shared values kept, the initial pattern re-tiled, a tail feedback kept on the tail."""
        if self.model != "modular":
            raise ConfigError(f"cpg {self.name!r}: the original model has no joint outputs; drive the robot with a modular network")
        if modules == self.network.modules:
            return self
        return cpg_from_dict(self.table, source=self.name, modules=modules)


def _resized_table(data: dict[str, Any], modules: int) -> dict[str, Any]:
    """A modular table for ``modules`` modules (see :meth:`CPGSpec.resized`)."""
    m0 = check_int(data.get("modules", 4), "cpg.modules", minimum=1, maximum=64)
    if modules == m0:
        return data
    params = data.get("parameters", {})
    for p, v in (params.items() if isinstance(params, dict) else ()):
        if isinstance(v, list):
            raise ConfigError(f"cpg.parameters.{p}: per-module values for {m0} modules, the robot has {modules} joints")
    out = dict(data)
    out["modules"] = modules
    fb = data.get("feedback_from", 0 if data.get("coupling", "thesis") == "phase-bias" else "tail")
    if fb == "tail" or (not isinstance(fb, bool) and fb == m0):
        out["feedback_from"] = "tail"
    return out


def list_presets() -> list[str]:
    return PRESETS.names()


def read_cpg_table(spec: str | Path) -> tuple[dict[str, Any], str]:
    """(table, name) of a CPG preset or TOML file, not yet parsed."""
    data, source = PRESETS.read(spec)
    return data, Path(source).stem if source.endswith(".toml") else source


def load_cpg(spec: str | Path | CPGSpec, modules: int | None = None) -> CPGSpec:
    """A CPG from a preset name or a TOML file (parsed once; with ``modules``, resized to them)."""
    if isinstance(spec, CPGSpec):
        return spec if modules is None else spec.resized(modules)
    return cpg_from_dict(*read_cpg_table(spec), modules=modules)


def _numbers(value: Any, field: str) -> float | list[float]:
    if isinstance(value, list):
        return [check_number(v, field) for v in value]
    return check_number(value, field)


def _tile(pattern: Any, n: int, field: str) -> np.ndarray:
    if not isinstance(pattern, list) or not pattern:
        raise ConfigError(f"{field}: expected a non-empty list of numbers")
    a = np.array([check_number(v, field) for v in pattern], dtype=float)
    if n % a.size:
        raise ConfigError(f"{field}: {a.size} values do not tile {n} neurons")
    return np.tile(a, n // a.size)


def _table(data: dict[str, Any], key: str) -> dict[str, Any]:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise ConfigError(f"cpg.{key}: expected a table, got {t!r}")
    return t


def _original(data: dict[str, Any]) -> OriginalNetwork:
    """The network of a ``model = "original"`` table (eq. 2.1)."""
    check_keys(data, "cpg", _ORIG_KEYS)
    n = check_int(data.get("neurons", 2), "cpg.neurons", minimum=2, maximum=256)
    if "inhibition" in data:
        A = np.asarray(data["inhibition"], dtype=float)
    else:
        topo = check_choice(data.get("topology", "ring"), "cpg.topology", ("ring", "mutual"))
        a = check_number(data.get("a", 2.7), "cpg.a", minimum=0.0)
        A = np.zeros((n, n))
        if topo == "ring":
            for i in range(n):
                A[i, i - 1] = a  # neuron i-1 inhibits neuron i (Figure 2-1: x1 inhibits x2)
        else:
            A = a * (1 - np.eye(n))
    init = _table(data, "initial")
    check_keys(init, "cpg.initial", ("x", "x_adapt"))
    return OriginalNetwork(
        a=A,
        b=check_number(data.get("b", 2.5), "cpg.b", minimum=0.0),
        tau=check_number(data.get("tau", 12.0), "cpg.tau", minimum=0.0, strict_min=True),
        tau_x=check_number(data.get("tau_x", 1.0), "cpg.tau_x", minimum=0.0, strict_min=True),
        s=_tile(data.get("s", [1.0]), n, "cpg.s"),
        x0=_tile(init.get("x", [1.0] + [0.0] * (n - 1)), n, "cpg.initial.x"),
        xa0=_tile(init.get("x_adapt", [0.0]), n, "cpg.initial.x_adapt"),
    )


def _modular(data: dict[str, Any]) -> ModularNetwork:
    """The network of a ``model = "modular"`` table (eq. 2.2)."""
    check_keys(data, "cpg", _MOD_KEYS)
    m = check_int(data.get("modules", 4), "cpg.modules", minimum=1, maximum=64)
    params = _table(data, "parameters")
    check_keys(params, "cpg.parameters", ALL_PARAMETERS)
    vals = {p: np.asarray(_numbers(params.get(p, TABLE_2_2[p]), f"cpg.parameters.{p}")) for p in PARAMETERS}
    for p in ("beta", "steer"):
        if p in params:
            vals[p] = np.asarray(_numbers(params[p], f"cpg.parameters.{p}"))
    if "amplitude" in params:
        if "gain_v" in data:
            raise ConfigError("cpg.gain_v: not with parameters.amplitude (the amplitude mode sets the gains)")
        vals["amplitude"] = np.asarray(_numbers(params["amplitude"], "cpg.parameters.amplitude"))
    init = _table(data, "initial")
    check_keys(init, "cpg.initial", ("x", "x_adapt"))
    coupling = check_choice(data.get("coupling", "thesis"), "cpg.coupling", COUPLINGS)
    fb = data.get("feedback_from", 0 if coupling == "phase-bias" else "tail")
    return ModularNetwork(
        modules=m,
        **vals,
        x0=_tile(init.get("x", TABLE_2_2_INITIAL["x"]), 2 * m, "cpg.initial.x"),
        xa0=_tile(init.get("x_adapt", TABLE_2_2_INITIAL["x_adapt"]), 2 * m, "cpg.initial.x_adapt"),
        coupling=coupling,
        chain=check_bool(data.get("chain", True), "cpg.chain"),
        feedback_from=m if fb == "tail" else check_int(fb, "cpg.feedback_from", minimum=0, maximum=m),
        gain=np.asarray(_numbers(data.get("gain_v", 1.0), "cpg.gain_v")),
        feedback_gain=np.asarray(_numbers(data.get("feedback_gain", 0.0), "cpg.feedback_gain")),
    )


def _search(data: dict[str, Any], net: ModularNetwork) -> tuple[ParameterSpace, np.ndarray | None]:
    """The [search] and [bounds] tables: the parameter space and the initial σ in its layout."""
    m = net.modules
    search = _table(data, "search")
    check_keys(search, "cpg.search", ("layout", "sigma", "learn"))
    layout = check_choice(search.get("layout", "shared"), "cpg.search.layout", LAYOUTS)
    learn = search.get("learn", [])
    if not isinstance(learn, list) or not all(isinstance(x, str) for x in learn):
        raise ConfigError(f"cpg.search.learn: expected a list of parameter names, got {learn!r}")
    bnd = _table(data, "bounds")
    check_keys(bnd, "cpg.bounds", ALL_PARAMETERS)
    bounds = dict(DEFAULT_BOUNDS)
    for p, v in bnd.items():
        if not isinstance(v, list) or len(v) != 2:
            raise ConfigError(f"cpg.bounds.{p}: expected [lower, upper]")
        bounds[p] = (check_number(v[0], f"cpg.bounds.{p}"), check_number(v[1], f"cpg.bounds.{p}"))
    space = ParameterSpace(net, layout, bounds, tuple(p for p in ALL_PARAMETERS if p in learn))
    if len(set(learn)) != len(space.extra):
        raise ConfigError(f"cpg.search.learn: expected some of {', '.join(OPTIONAL_PARAMETERS)}; got {learn!r}")
    kinds = space.kinds
    sig = search.get("sigma")
    sigma = None
    if sig is not None:
        check_keys(sig, "cpg.search.sigma", kinds)
        missing = [p for p in kinds if p not in sig]
        if missing:
            raise ConfigError(f"cpg.search.sigma: missing {', '.join(missing)}")
        per = {p: np.broadcast_to(np.asarray(_numbers(sig[p], f"cpg.search.sigma.{p}"), dtype=float), (m,)) for p in kinds}
        for p, v in per.items():
            if np.any(v <= 0):
                raise ConfigError(f"cpg.search.sigma.{p}: must be > 0")
        sigma = np.array([per[p][0] for p in kinds]) if layout == "shared" else np.concatenate([per[p] for p in kinds])
    lo, hi = space.lower(), space.upper()
    bad = [n for n, v, a, b in zip(space.names, space.defaults(), lo, hi) if not a <= v <= b]
    if bad:
        raise ConfigError(f"cpg.parameters: {', '.join(bad)} outside cpg.bounds")
    return space, sigma


def cpg_from_dict(data: dict[str, Any], source: str = "cpg", modules: int | None = None) -> CPGSpec:
    """Parse a CPG table (schema: module docstring); with ``modules``, a modular network is parsed
    resized to them (:meth:`CPGSpec.resized`)."""
    if not isinstance(data, dict):
        raise ConfigError("cpg: expected a table")
    model = check_choice(data.get("model", "modular"), "cpg.model", ("modular", "original"))
    name = data.get("name", source)
    desc = data.get("description", "")
    if model == "original":
        if modules is not None:
            raise ConfigError(f"cpg {name!r}: the original model has no joint outputs; drive the robot with a modular network")
        return CPGSpec(name, model, _original(data), dict(data), description=desc)
    if modules is not None:
        data = _resized_table(data, modules)
    net = _modular(data)
    space, sigma = _search(data, net)
    out = dict(data)
    out["modules"] = net.modules
    return CPGSpec(name, model, net, out, space=space, sigma=sigma, description=desc)


def write_cpg_toml(path: str | Path, spec: CPGSpec, **overrides: Any) -> Path:
    """Write ``spec`` (with top-level ``overrides``, e.g. learned parameters) as TOML."""
    data = spec.to_table()
    data.update(overrides)
    Path(path).write_text(tomli_w.dumps(plain(data)), encoding="utf-8")
    return Path(path)


def cpg_controller_from_spec(spec: str | Path | CPGSpec, n_joints: int, vectors: np.ndarray | None = None,
                             mode: str = "in-loop", duration: float | None = None, control_rate: float = 20.0,
                             dt: float = 2e-3, ramp_s: float = 0.0) -> tuple[ControllerBatch, CPGSpec]:
    """(controller, spec) for a robot with ``n_joints`` joints; ``vectors`` (B, d) override the
    spec's parameters (default: one rollout at the spec's values). ``mode`` (MODES): ``in-loop``,
    the network advancing with the body; ``precomputed``, the thesis's way (ch. 2): solved alone
    for ``duration`` s at min(``dt``, 1 ms) and held at ``control_rate`` Hz (as
    :func:`~mubot.cpg.integration.cpg_rollout`). ``ramp_s`` (s): the soft start
    (:func:`mubot.cpg.cpg_controller`)."""
    check_choice(mode, "mode", MODES)
    s = load_cpg(spec).resized(n_joints)
    assert s.space is not None
    v = s.space.defaults()[None] if vectors is None else s.space.check(vectors)
    nets = [s.space.network(x) for x in v]
    if mode == "in-loop":
        return cpg_controller(nets, n_joints, ramp_s), s
    if duration is None:
        raise ConfigError("duration: the precomputed mode needs the rollout's duration")
    return precomputed_controller(nets, n_joints, duration, control_rate=control_rate, dt=min(dt, 1e-3), ramp_s=ramp_s), s
