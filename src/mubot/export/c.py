"""Export a CPG as a dependency-free C99 module: ``mubot_cpg.h``, ``mubot_cpg.c`` and a test
driver ``mubot_cpg_trace.c``.

The module runs the compiled general form of the network (:meth:`ModularNetwork.general_form`,
thesis eq. 2.1 / 2.2) exactly as :mod:`mubot.sim.controllers.matsuoka` does:

    τ_r,i ẋ_i  = −x_i − Σ_j C_ij y_j + s_i + Σ_k F_ik φ_k − b_i x'_i
    τ_a,i ẋ'_i = −x'_i + y_i,         y_i = max(0, x_i)
    V_k = clip(Σ_j O_kj y_j, ±V_max,k)                    (V; φ_k joint angles, rad)

with classical RK4 at a fixed step (s) cut where some x_i changes sign (the same bisection on
RK4's continuous extension), the same operations in the same order, so that the float64 build
agrees with :func:`mubot.cpg.integrate` to rounding. The parameters are baked in as ``static
const`` arrays (the matrices as compressed rows of their non-zero entries); there is one state
struct and no allocation. API: ``mubot_cpg_init(&cpg)``, then once per control period
``mubot_cpg_step(&cpg, dt, joint_angles, voltages_out)`` (see the generated header).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cpg import CPGSpec, MatsuokaNetwork, ModularNetwork, OriginalNetwork, compile_networks
from ..errors import ConfigError, check_number
from ..robot import Robot, load_robot
from ..sim.config import DEFAULT_DT
from ..sim.controllers import matsuoka
from ..sim.kernel import parts_for_rate
from ..version import __version__
from .sources import ExportSource, from_cpg, network_lines
from .templates import HEADER, SOURCE, TRACE

__all__ = ["FILES", "CExport", "prepare", "render", "write_c", "c_literal", "csr"]

#: the files :func:`write_c` writes
FILES = ("mubot_cpg.h", "mubot_cpg.c", "mubot_cpg_trace.c")


@dataclass(frozen=True)
class CExport:
    """A network ready to be written as C: its compiled form, the actuator limits (V, per joint),
    the integrator's step (s), the control rate (Hz), per-neuron labels and provenance lines."""

    network: MatsuokaNetwork
    voltage_limit: np.ndarray
    step_s: float
    control_rate_hz: float
    name: str
    labels: tuple[str, ...]
    provenance: tuple[str, ...]

    @property
    def n(self) -> int:
        return self.network.n

    @property
    def n_joints(self) -> int:
        return self.network.n_outputs


def _labels(net, n: int) -> tuple[str, ...]:
    """Per-neuron labels of the compiled network (neuron order of eq. 2.5)."""
    if isinstance(net, ModularNetwork):
        m = net.modules
        osc = [f"module {k + 1}, neuron {j + 1}" for k in range(m) for j in range(2)]
        inter = [f"module {k + 1}, interneuron q{j + 1}" for k in range(m) for j in range(2)]
        return tuple((osc + inter)[:n])
    return tuple(f"neuron {i + 1}" for i in range(n))


def prepare(source: ExportSource | CPGSpec | ModularNetwork | OriginalNetwork | MatsuokaNetwork, robot: Robot | str = "mubot-5",
            step_s: float | None = None) -> CExport:
    """The compiled network and its context. An :class:`ExportSource` brings its robot and step;
    a CPG spec is resized to ``robot``'s joints; a network must have one output per joint.
    ``step_s``: the RK4 step (s), default the source's (2 ms, the simulator's) over the parts the
    simulator splits it into for a stiff network (:func:`split_parts`)."""
    src = source if isinstance(source, ExportSource) else None
    if isinstance(source, CPGSpec):
        src = from_cpg(source, robot)
    if src is None:
        if isinstance(source, OriginalNetwork):
            raise ConfigError("cpg: the original model (eq. 2.1) has no joint outputs; export a modular network")
        if not isinstance(source, (ModularNetwork, MatsuokaNetwork)):
            raise ConfigError(f"export: expected a CPG spec, a network or an ExportSource, got {type(source).__name__}")
        rob = load_robot(robot)
        src = ExportSource(source, rob, DEFAULT_DT, 20.0, "cpg", (f"robot: {rob.name}, {rob.n_joints} joints",))
    gen = compile_networks([src.network])[0]
    if step_s is None:
        step_s = src.step_s / split_parts(gen, src.step_s)
    step = check_number(step_s, "step_s", minimum=1e-6, maximum=0.05)
    nj = src.robot.n_joints
    if gen.n_outputs != nj:
        raise ConfigError(f"cpg: the network has {gen.n_outputs} outputs; the robot {src.robot.name!r} has {nj} joints")
    vmax = np.array([j.actuator.voltage_limit for j in src.robot.joints], dtype=float)
    arrays = [gen.tau1, gen.tau2, gen.b, gen.s, gen.C, gen.O, gen.z0(), vmax] + ([] if gen.F is None else [gen.F])
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ConfigError("cpg: the compiled network has a non-finite value")
    if np.any(gen.tau1 <= 0) or np.any(gen.tau2 <= 0):
        raise ConfigError("cpg: every time constant of the compiled network must be > 0")
    lines = list(src.provenance) + network_lines(src.network) + _derived_lines(src.network, gen)
    lines.append(f"voltage limit (V) per joint: {', '.join(f'{v:g}' for v in vmax)}")
    lines.append(f"integrator: RK4, step {step!r} s, cut at the kinks of max(0, x); control rate {src.control_rate_hz:g} Hz")
    return CExport(gen, vmax, float(step), float(src.control_rate_hz), src.name, _labels(src.network, gen.n), tuple(lines))


def split_parts(gen: MatsuokaNetwork, dt: float) -> int:
    """Parts the simulator's time loop splits a step of ``dt`` s into for this network
    (``sim.kernel.controller_substeps``: h λ ≤ 0.5 on its fastest mode); the
    exported step is the run's step over these, so that the C code integrates what mubot did."""
    return int(parts_for_rate(dt, matsuoka.fastest_rate(gen.controller_row())))


def _derived_lines(net, gen: MatsuokaNetwork) -> list[str]:
    """What compiling a modular network measured: the phase-bias interneurons' time constant and
    the amplitude mode's output gains."""
    if not isinstance(net, ModularNetwork):
        return []
    m = net.modules
    out = []
    if net.coupling == "phase-bias":
        tq = float(gen.tau1[2 * m])
        out.append(f"phase-bias interneurons: tau_q = kappa / omega = {tq!r} s (omega = {net.kappa / tq!r} rad/s, "
                   f"the head module's frequency measured alone)")
    if net.amplitude is not None:
        gains = [float(gen.O[k, 2 * k]) for k in range(m)]
        out.append("amplitude mode: output gains (V per unit y_out) " + ", ".join(repr(g) for g in gains))
    return out


def c_literal(value: float) -> str:
    """A float as a C constant in the module's precision: ``MUBOT_R(0.02)`` (→ ``0.02f`` in the
    float32 build); shortest round-trip decimal, so the float64 build has the exact value."""
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"export: non-finite value {v!r}")
    text = repr(abs(v))
    return ("-" if math.copysign(1.0, v) < 0 else "") + f"MUBOT_R({text})"


def csr(a: np.ndarray) -> tuple[list[int], list[int], list[float]]:
    """(row starts (rows + 1), columns, values) of the non-zero entries of ``a``, row by row,
    columns ascending: the order in which the compiled controller sums them."""
    a = np.asarray(a, dtype=float)
    rows, cols, vals = [0], [], []
    for i in range(a.shape[0]):
        nz = np.nonzero(a[i])[0]
        cols += [int(j) for j in nz]
        vals += [float(a[i, j]) for j in nz]
        rows.append(len(cols))
    return rows, cols, vals


def _array(ctype: str, name: str, size: str, items: list[str], notes: list[str] | None = None) -> str:
    if not items:  # C99 has no zero-length arrays: one placeholder the loops never read
        items, notes, size = ["0" if ctype == "mubot_cpg_index" else "MUBOT_R(0.0)"], ["(no entries: a placeholder)"], "1"
    if notes is None:  # plain numbers: wrapped lines
        lines, line = [], "   "
        for it in items:
            if len(line) + len(it) + 2 > 100:
                lines.append(line)
                line = "   "
            line += f" {it},"
        body = lines + [line]
    else:
        body = [f"    {it},{'  /* ' + nt + ' */' if nt else ''}" for it, nt in zip(items, notes)]
    return f"static const {ctype} {name}[{size}] = {{\n" + "\n".join(body) + "\n};"


def _matrix(name: str, a: np.ndarray, row_label, col_label, what: str) -> str:
    rows, cols, vals = csr(a)
    notes = [f"{name}[{i + 1}][{j + 1}]: {row_label(i)} <- {col_label(j)}" for i in range(a.shape[0])
             for j in np.nonzero(a[i])[0]]
    return "\n".join([f"/* {what}: {len(vals)} non-zero entries; row i's are [{name}_ROW[i], {name}_ROW[i + 1]) */",
                      _array("mubot_cpg_index", f"{name}_ROW", str(a.shape[0] + 1), [str(r) for r in rows]),
                      _array("mubot_cpg_index", f"{name}_COL", str(len(cols)), [str(c) for c in cols]),
                      _array("mubot_real", f"{name}_VAL", str(len(vals)), [c_literal(v) for v in vals], notes)])


def _tables(exp: CExport) -> str:
    g, lab = exp.network, exp.labels
    nj = exp.n_joints
    F = np.zeros((g.n, nj)) if g.F is None else np.asarray(g.F, dtype=float)
    joint = lambda k: f"joint {k + 1}"  # noqa: E731
    per = lambda name, vals, what: (f"/* {what} */\n"  # noqa: E731
                                    + _array("mubot_real", name, "N_", [c_literal(v) for v in vals], list(lab)))
    z0 = g.z0()
    parts = [per("TAU_R", g.tau1, "tau_r (s): membrane time constants"),
             per("TAU_A", g.tau2, "tau_a (s): adaptation time constants"),
             per("B", g.b, "b: adaptation gains"),
             per("S_IN", g.s, "s: tonic inputs"),
             _matrix("C", g.C, lambda i: lab[i], lambda j: lab[j], "C: connections (inhibition > 0, excitation < 0)"),
             _matrix("F", F, lambda i: lab[i], joint, "F: joint-angle feedback (per rad)"),
             _matrix("O", g.O, joint, lambda j: lab[j], "O: output gains (V per unit y)"),
             "/* V_max (V): the actuator's voltage limit per joint */\n"
             + _array("mubot_real", "V_MAX", "NJ_", [c_literal(v) for v in exp.voltage_limit], [joint(k) for k in range(nj)]),
             "/* z0: the initial state (x, then x') */\n"
             + _array("mubot_real", "Z0", "M_", [c_literal(v) for v in z0], [f"x_{i + 1}" for i in range(g.n)]
                      + [f"x'_{i + 1}" for i in range(g.n)])]
    return "\n\n".join(parts)


def _comment_safe(text: str) -> str:
    """ASCII text that cannot end a C comment or form a trigraph."""
    return text.encode("ascii", "backslashreplace").decode("ascii").replace("*/", "* /").replace("??", "? ?")


def _banner(exp: CExport, what: str) -> str:
    lines = [f"{what}: the Matsuoka CPG {exp.name!r}, exported as C99 by mubot {__version__} (mubot export).",
             "Generated file: do not edit; export again instead.", ""] + list(exp.provenance)
    return "\n".join(f" * {_comment_safe(s)}".rstrip() for s in lines)


def _index_type(exp: CExport) -> str:
    g = exp.network
    top = max(g.n + 1, int(np.count_nonzero(g.C)), int(np.count_nonzero(g.O)),
              0 if g.F is None else int(np.count_nonzero(g.F)))
    return "unsigned char" if top < 255 else "unsigned short" if top < 65535 else "unsigned long"


def render(exp: CExport, float32: bool = False) -> dict[str, str]:
    """The three files' texts (``float32``: float32 is the default precision of the build)."""
    default = ("#if !defined(MUBOT_CPG_FLOAT32) && !defined(MUBOT_CPG_FLOAT64)\n"
               "#define MUBOT_CPG_FLOAT32 /* exported with --float32; -DMUBOT_CPG_FLOAT64 builds double */\n#endif"
               if float32 else "/* exported for float64; -DMUBOT_CPG_FLOAT32 builds float */")
    common = dict(n=exp.n, nj=exp.n_joints, m=2 * exp.n)
    return {
        "mubot_cpg.h": HEADER.substitute(common, banner=_banner(exp, "mubot_cpg.h"), default_precision=default,
                                         step=repr(exp.step_s), rate=repr(exp.control_rate_hz), version=__version__),
        "mubot_cpg.c": SOURCE.substitute(common, banner=_banner(exp, "mubot_cpg.c"), index_type=_index_type(exp),
                                         tables=_tables(exp)),
        "mubot_cpg_trace.c": TRACE.substitute(common, banner=_banner(exp, "mubot_cpg_trace.c")),
    }


def write_c(source: ExportSource | CPGSpec | ModularNetwork | OriginalNetwork | MatsuokaNetwork, out_dir: str | Path,
            robot: Robot | str = "mubot-5", step_s: float | None = None, float32: bool = False) -> list[Path]:
    """Write ``mubot_cpg.h``, ``mubot_cpg.c`` and ``mubot_cpg_trace.c`` for ``source`` into
    ``out_dir`` (created if missing; files of those names replaced) and return their paths.
    ``robot``: the joints and voltage limit of a spec or a network (an ExportSource brings its
    own); ``step_s``: the RK4 step (s); ``float32``: make float32 the build's default."""
    exp = prepare(source, robot=robot, step_s=step_s)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in render(exp, float32=float32).items():
        p = out / name
        p.write_text(text, encoding="ascii")
        paths.append(p)
    return paths
