"""The fit: chosen physical parameters of a robot's model adjusted so that the simulated gaits
reproduce the measured ones (``mubot calibrate``).

Weighted least squares on the residuals (simulated − measured)/σ of every measured quantity of
every row, over the logarithms of the parameters (all positive; relative steps suit
coefficients spanning decades). The gaits' speeds are rough functions of the parameters (joints
hitting their stops or not), which stalls a trust-region method far from the optimum, so the fit
runs in two stages: CMA-ES (pycma) on χ² over a box of ±3 in the logarithms around the start,
each generation's parameter sets simulated as one batch (``simulate(..., variants=...)``), then
SciPy's ``least_squares`` from its best point. Priors (``prior PARAMETER`` rows) add the residuals
(p − value)/σ: the fit is then a maximum a posteriori estimate, searched within value ± 4 σ. The
95 % intervals come from the Jacobian at the solution, cov = s² (JᵀJ)⁻¹ with s² = max(1, χ²/dof)
(the residuals are in units of the measurements' σ) and Student's t quantile (with priors: s² = 1
and the normal quantile, the posterior's Laplace approximation), J taken as central secants over ±10 % of each parameter (the simulated
values are rough at smaller scales); the intervals are symmetric in the logarithm. A fit whose parameters the
measurements cannot tell apart (a near-singular JᵀJ, or two parameters correlated beyond
±0.995) is refused: its intervals would mean nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import cma
import numpy as np
from scipy import optimize, stats

from ..cpg import analyze, cpg_controller_from_spec
from ..errors import ConfigError
from ..physics.fluid import Fluid
from ..robot import Robot
from ..sim import DEFAULT_DT, SimConfig, schedule, simulate, sine
from ..sim.io import read_voltages_csv
from .measurements import Measurement

__all__ = ["FITTABLE", "CalibrationResult", "calibrate", "apply_parameters"]

#: parameter → (what it is, unit, where it lives, start when the robot has none)
FITTABLE = {
    "c_d": ("lateral drag coefficient", "", "hydrodynamics", None),
    "c_f": ("skin-friction coefficient", "", "hydrodynamics", None),
    "c_m": ("added-mass coefficient", "", "hydrodynamics", None),
    "form_drag": ("factor on the ends' form-drag coefficients", "", "hydrodynamics", 1.0),
    "joint_damping": ("passive joint damping", "N m s/rad", "joints", 1e-5),
    "joint_stiffness": ("passive joint stiffness", "N m/rad", "joints", 1e-3),
    "stop_stiffness": ("compliant stops' stiffness", "N m/rad", "joints", None),
    "stop_damping": ("compliant stops' damping", "N m s/rad", "joints", None),
    "width": ("section width of every segment (a uniform body)", "m", "body", None),
    "depth": ("section depth of every segment (a uniform body)", "m", "body", None),
    "segment_mass": ("mass of every segment", "kg", "body", None),
}
_JOINT_FIELD = {"joint_damping": "damping", "joint_stiffness": "stiffness", "stop_stiffness": "stop_stiffness",
                "stop_damping": "stop_damping"}
_BOUNDS = (1e-9, 1e3)


def _uniform(robot: Robot, name: str) -> None:
    """Refuse a section fit of a body whose segments' sections differ (a profile)."""
    first = robot.segments[0]
    if any(s.width != (first.width[0],) * 2 or s.depth != (first.depth[0],) * 2 or s.width != first.width
           or s.depth != first.depth for s in robot.segments):
        raise ConfigError(f"fit: {name} needs a body of one uniform section (this one has a profile)")


def _current(robot: Robot, fluid: Fluid, name: str) -> float:
    kind, start = FITTABLE[name][2], FITTABLE[name][3]
    if kind == "body":
        seg = robot.segments[0]
        if name == "segment_mass":
            return seg.mass_properties(robot.body_density(fluid.density))[0]
        _uniform(robot, name)
        return seg.width[0] if name == "width" else seg.depth[0]
    if kind == "hydrodynamics":
        default = {"c_d": fluid.c_d, "c_f": fluid.c_f, "c_m": fluid.c_m}.get(name, start)
        return robot.hydro(name, default)
    value = getattr(robot.joints[0], _JOINT_FIELD[name])
    return value if value > 0 else start


def apply_parameters(robot: Robot, values: dict[str, float]) -> Robot:
    """``robot`` with the fitted ``values`` (names of FITTABLE) in its description."""
    hydro = dict(robot.hydrodynamics)
    joints, body = {}, {}
    for name, v in values.items():
        if FITTABLE[name][2] == "hydrodynamics":
            hydro[name] = float(v)
        elif FITTABLE[name][2] == "body":
            body[{"width": "width", "depth": "depth", "segment_mass": "mass"}[name]] = \
                float(v) if name == "segment_mass" else (float(v), float(v))
        else:
            joints[_JOINT_FIELD[name]] = float(v)
    segments = tuple(replace(s, **body) for s in robot.segments) if body else robot.segments
    out = replace(robot, hydrodynamics=tuple(sorted(hydro.items())), segments=segments)
    return out.with_joints(**joints) if joints else out


def _controller(m: Measurement, n_joints: int, dt: float):
    if m.kind == "sine":
        return sine(*m.args)
    if m.kind == "voltages":
        v, rate = read_voltages_csv(m.args[0], n_joints, field=f"measurements line {m.line}: voltages")
        return schedule(v, rate or 20.0)
    return cpg_controller_from_spec(m.args[0], n_joints, mode=m.mode, duration=m.duration, control_rate=m.control_rate,
                                    dt=dt)[0]


def _groups(rows: list[Measurement], n_joints: int, dt: float) -> list[tuple[list[int], Any, float]]:
    """(row indices, one controller batch, duration) for rows that can share a simulation."""
    groups: dict[tuple, list[int]] = {}
    ctrls = [_controller(m, n_joints, dt) for m in rows]
    for i, (m, c) in enumerate(zip(rows, ctrls)):
        groups.setdefault((c.kind, c.rows.shape[1], c.z0.shape[1], c.control_rate_hz, m.duration), []).append(i)
    out = []
    for key, idx in groups.items():
        first = ctrls[idx[0]]
        batch = replace(first, rows=np.vstack([ctrls[i].rows for i in idx]), z0=np.vstack([ctrls[i].z0 for i in idx]))
        out.append((idx, batch, key[-1]))
    return out


def _predict(robots: list[Robot], fluid: Fluid, rows: list[Measurement], groups, dt: float) -> list[list[dict[str, float]]]:
    """Every measured quantity of every row, simulated on each of ``robots`` (one batch per
    group of rows, all robots at once)."""
    k = len(robots)
    out: list[list[dict[str, float]]] = [[{} for _ in rows] for _ in robots]
    for idx, ctrl, duration in groups:
        g = len(idx)
        batch = replace(ctrl, rows=np.tile(ctrl.rows, (k, 1)), z0=np.tile(ctrl.z0, (k, 1)))
        variants = [(r, fluid) for r in robots for _ in range(g)]
        rec = simulate(robots[0], batch, SimConfig(duration=duration, dt=dt, record_rate=1.0 / dt), fluid=fluid,
                       record="minimal", variants=variants)
        for j in range(k):
            for b, i in enumerate(idx):
                m, c = rows[i], j * g + b
                met = rec.metrics(m.window)
                i0, i1 = rec.window_indices(m.window)
                phi = rec.joint_angles[c, i0 : i1 + 1]
                out[j][i] = {"speed_m_s": float(met["mean_forward_speed_m_s"][c]),
                             "lateral_speed_m_s": float(met["mean_lateral_speed_m_s"][c]),
                             "power_w": float(met["mean_power_per_actuator_w"][c]),
                             "joint_amplitude_rad": float(np.mean((phi.max(axis=0) - phi.min(axis=0)) / 2)),
                             "aperiodicity_rad": _aperiodicity(rec.t[i0 : i1 + 1], phi),
                             "diverged": bool(rec.diverged[c])}
    return out


def _aperiodicity(t: np.ndarray, phi: np.ndarray) -> float:
    """max |φ(t) − φ(t + T)| over the window (rad), T the joints' period: ≫ 0 for a gait that hits
    its stops irregularly, whose window means are rough functions of the parameters."""
    f = analyze(t, phi, transient=t[0]).frequency_hz
    if f <= 0 or (t[-1] - t[0]) * f < 2:
        return float("nan")
    ok = t <= t[-1] - 1.0 / f
    shifted = np.stack([np.interp(t[ok] + 1.0 / f, t, phi[:, k]) for k in range(phi.shape[1])], axis=1)
    return float(np.abs(shifted - phi[ok]).max())


@dataclass
class CalibrationResult:
    names: list[str]
    start: dict[str, float]
    values: dict[str, float]
    lower95: dict[str, float]
    upper95: dict[str, float]
    correlation: np.ndarray
    rows: list[dict[str, Any]]  # per measurement: line, command, quantity → (measured, simulated, z)
    chi2: float
    dof: int
    evaluations: int
    wall_s: float
    robot: Robot

    def to_dict(self) -> dict[str, Any]:
        return {"parameters": {n: {"value": self.values[n], "lower95": self.lower95[n], "upper95": self.upper95[n],
                                   "start": self.start[n], "unit": FITTABLE[n][1]} for n in self.names},
                "correlation": self.correlation.tolist(), "rows": self.rows, "chi2": self.chi2, "dof": self.dof,
                "evaluations": self.evaluations, "wall_time_s": self.wall_s}


def _checked(fit: list[str], robot: Robot, rows: list[Measurement]) -> tuple[list[Measurement], dict[str, tuple[float, float]]]:
    """The gait rows and the priors (value, σ) of the fitted parameters; bad requests refused."""
    if not fit:
        raise ConfigError(f"fit: name at least one parameter of {', '.join(FITTABLE)}")
    for name in fit:
        if name not in FITTABLE:
            raise ConfigError(f"fit: unknown parameter {name!r}; parameters: {', '.join(FITTABLE)}")
    if len(set(fit)) != len(fit):
        raise ConfigError("fit: a parameter is named twice")
    for name in ("stop_stiffness", "stop_damping"):
        if name in fit and robot.joints[0].stops != "compliant":
            raise ConfigError(f"fit: {name} needs a robot with compliant stops ([joints] stops = \"compliant\")")
    priors: dict[str, tuple[float, float]] = {}
    for m in rows:
        if m.kind != "prior":
            continue
        name = m.args[0]
        if name not in FITTABLE:
            raise ConfigError(f"measurements line {m.line}: prior {name!r}: unknown parameter; parameters: {', '.join(FITTABLE)}")
        if name in priors:
            raise ConfigError(f"measurements line {m.line}: prior {name!r}: given twice")
        if name in fit:
            priors[name] = (m.values["value"], m.sd["value"])
    gaits = [m for m in rows if m.kind != "prior"]
    n_obs = sum(len(m.values) for m in gaits) + len(priors)
    if n_obs <= len(fit):
        raise ConfigError(f"measurements: {n_obs} measured values cannot fit {len(fit)} parameters with any confidence; "
                          f"measure more gaits or quantities")
    return gaits, priors


def _box(fit: list[str], start: dict[str, float], priors: dict[str, tuple[float, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start, lower, upper) in the logarithms: ±3 around the start, or a prior's value ± PRIOR_BOX σ."""
    x0, lo, hi = np.log([start[n] for n in fit]), [], []
    for i, n in enumerate(fit):
        if n in priors:
            v, s = priors[n]
            lo.append(np.log(max(v - PRIOR_BOX * s, 0.05 * v, _BOUNDS[0])))
            hi.append(np.log(v + PRIOR_BOX * s))
        else:
            lo.append(max(x0[i] - 3.0, np.log(_BOUNDS[0])))
            hi.append(min(x0[i] + 3.0, np.log(_BOUNDS[1])))
    lo_a, hi_a = np.array(lo), np.array(hi)
    return np.clip(x0, lo_a, hi_a), lo_a, hi_a


def calibrate(rows: list[Measurement], fit: list[str], robot: Robot, fluid: Fluid | None = None,
              dt: float = DEFAULT_DT, progress: Callable[[int, int], None] | None = None) -> CalibrationResult:
    """Fit the parameters ``fit`` (names of FITTABLE) of ``robot`` in ``fluid`` to ``rows`` (gaits,
    and priors on the fitted parameters); ``progress(done, total)`` after each batch of
    simulations (total: the most the fit can take)."""
    fluid = Fluid() if fluid is None else fluid
    gaits, priors = _checked(fit, robot, rows)
    t0 = time.perf_counter()
    groups = _groups(gaits, robot.n_joints, dt)
    start = {n: _current(robot, fluid, n) for n in fit}
    calls = [0, 0]
    budget = GLOBAL_GENERATIONS + 1 + 40 * len(fit) + 2  # batches: global stage, least squares, intervals
    pidx = [(fit.index(n), v, s) for n, (v, s) in priors.items()]

    def residuals_many(logxs: np.ndarray) -> np.ndarray:
        calls[0] += len(logxs)
        calls[1] += 1
        if progress:
            progress(min(calls[1], budget - 1), budget)
        robots = [apply_parameters(robot, dict(zip(fit, np.exp(x)))) for x in logxs]
        preds = _predict(robots, fluid, gaits, groups, dt)
        return np.array([[(p[q] - v) / m.sd[q] for p, m in zip(pred, gaits) for q, v in m.values.items()]
                         + [(np.exp(x[i]) - v) / s for i, v, s in pidx] for pred, x in zip(preds, logxs)])

    x0, lo, hi = _box(fit, start, priors)
    x_global = _global_search(residuals_many, x0, lo, hi)
    res = optimize.least_squares(lambda x: residuals_many(x[None])[0], x_global, bounds=(lo, hi), diff_step=1e-2,
                                 x_scale="jac", max_nfev=40 * len(fit))
    dof = sum(len(m.values) for m in gaits) + len(priors) - len(fit)
    chi2 = float(np.sum(res.fun**2))
    # the Jacobian of the intervals: central secants over ±SECANT in each log-parameter, all in one
    # batch; the simulated values are rough at smaller scales (joints meeting their stops or not),
    # where a local derivative would overstate the sensitivity and understate the intervals
    X = np.array([res.x + s * SECANT * e for e in np.eye(len(fit)) for s in (1.0, -1.0)])
    RR = residuals_many(np.clip(X, lo, hi))
    J = np.stack([(RR[2 * i] - RR[2 * i + 1]) / (np.clip(X[2 * i, i], lo[i], hi[i]) - np.clip(X[2 * i + 1, i], lo[i], hi[i]))
                  for i in range(len(fit))], axis=1)
    # the residuals are in units of the measurements' σ: a fit worse than they allow widens the
    # intervals (s² = χ²/dof), a better one does not narrow them below the σ's own; with priors the
    # σ's are taken as known and the intervals are the posterior's (Laplace: s² = 1, normal quantile)
    cov, corr = _covariance(J, 1.0 if priors else max(1.0, chi2 / dof), fit)
    half = float(stats.norm.ppf(0.975) if priors else stats.t.ppf(0.975, dof)) * np.sqrt(np.diag(cov))
    values = dict(zip(fit, np.exp(res.x)))
    out_rows = _result_rows(gaits, _predict([apply_parameters(robot, values)], fluid, gaits, groups, dt)[0], rows, priors, values)
    if progress:
        progress(budget, budget)
    return CalibrationResult(list(fit), start, values, dict(zip(fit, np.exp(res.x - half))), dict(zip(fit, np.exp(res.x + half))),
                             corr, out_rows, chi2, dof, calls[0], time.perf_counter() - t0, apply_parameters(robot, values))


def _result_rows(gaits: list[Measurement], pred: list[dict], rows: list[Measurement], priors: dict, values: dict) -> list[dict]:
    """Per row: measured, simulated (a prior: the fitted value) and z of each quantity, in file order."""
    by_line = {}
    for m, p in zip(gaits, pred):
        cells = {qn: {"measured": v, "simulated": p[qn], "z": (p[qn] - v) / m.sd[qn]} for qn, v in m.values.items()}
        by_line[m.line] = {"line": m.line, "command": " ".join([m.kind, *map(str, m.args)]), **cells,
                           "periodic": bool(p["aperiodicity_rad"] < APERIODIC)}
    for m in rows:
        if m.kind == "prior" and m.args[0] in priors:
            v, s = priors[m.args[0]]
            fitted = float(values[m.args[0]])
            by_line[m.line] = {"line": m.line, "command": f"prior {m.args[0]}", "periodic": True,
                               "value": {"measured": v, "simulated": fitted, "z": (fitted - v) / s}}
    return [by_line[k] for k in sorted(by_line)]


class _Randn:
    """pycma's samples from a seeded Generator (the fit is deterministic)."""

    def __init__(self, seed: int):
        self.gen = np.random.Generator(np.random.PCG64(seed))

    def __call__(self, *shape: int) -> np.ndarray:
        return self.gen.standard_normal(shape)


#: the global stage's budget: generations of CMA-ES (its default population, 4 + 3 ln p)
GLOBAL_GENERATIONS = 12
#: a one-parameter fit's global stage: points of its scan over the box
SCAN_POINTS = 41
#: half-width of the secants of the intervals' Jacobian, in the logarithm of each parameter (±10 %)
SECANT = 0.1
#: a simulated gait whose joint angles differ by more than this (rad) one period apart is aperiodic
APERIODIC = 0.01
#: a parameter with a prior is searched within its value ± PRIOR_BOX σ (and above 5 % of the value)
PRIOR_BOX = 4.0


def _global_search(residuals_many, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """CMA-ES on χ² in the box [lo, hi] of log-parameters, a generation per batch; its best point.
    One parameter (pycma needs two): a scan of SCAN_POINTS over the box, one batch."""
    if x0.size == 1:
        X = np.concatenate([x0, np.linspace(lo[0], hi[0], SCAN_POINTS)])[:, None]
        return X[int(np.argmin(np.sum(residuals_many(X) ** 2, axis=1)))]
    es = cma.CMAEvolutionStrategy(list(x0), 1.0, {"bounds": [list(lo), list(hi)], "randn": _Randn(0), "seed": np.nan,
                                                  "verbose": -9, "maxiter": GLOBAL_GENERATIONS})
    best_x, best_f = x0, float(np.sum(residuals_many(x0[None])[0] ** 2))
    while not es.stop():
        X = np.asarray(es.ask())
        f = np.sum(residuals_many(X) ** 2, axis=1)
        es.tell(list(X), list(f))
        if f.min() < best_f:
            best_x, best_f = X[int(np.argmin(f))], float(f.min())
    return best_x


def _covariance(J: np.ndarray, s2: float, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """s² (JᵀJ)⁻¹ and its correlations; refuses parameters the measurements cannot separate."""
    JTJ = J.T @ J
    sv = np.linalg.svd(J, compute_uv=False)
    if sv.min() <= 1e-6 * sv.max():
        dead = [n for n, col in zip(names, J.T) if np.linalg.norm(col) <= 1e-6 * sv.max()]
        what = f"{', '.join(dead)} moves no measured value" if dead else "the parameters' effects are collinear"
        raise ConfigError(f"calibrate: not identifiable from these measurements ({what}); measure other gaits or "
                          f"quantities, or fit fewer parameters")
    cov = np.linalg.inv(JTJ) * s2
    d = np.sqrt(np.diag(cov))
    corr = cov / np.outer(d, d)
    for i in range(len(names)):
        for j in range(i):
            if abs(corr[i, j]) > 0.995:
                raise ConfigError(f"calibrate: {names[j]} and {names[i]} are not identifiable from these measurements "
                                  f"(correlation {corr[i, j]:+.4f}); measure other gaits or quantities, or fit one of them")
    return cov, corr
