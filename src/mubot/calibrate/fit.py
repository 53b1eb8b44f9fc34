"""The fit: chosen physical parameters of a robot's model adjusted so that the simulated gaits
reproduce the measured ones (``mubot calibrate``).

Weighted least squares on the residuals (simulated − measured)/σ of every measured quantity of
every row, over the logarithms of the parameters (all positive; relative steps suit
coefficients spanning decades). The gaits' speeds are rough functions of the parameters (joints
hitting their stops or not), which stalls a trust-region method far from the optimum, so the fit
runs in two stages: CMA-ES (pycma) on χ² over a box of ±3 in the logarithms around the start,
each generation's parameter sets simulated as one batch (``simulate(..., variants=...)``), then
SciPy's ``least_squares`` from its best point. The 95 % intervals come from the
Jacobian at the solution, cov = s² (JᵀJ)⁻¹ with s² = max(1, χ²/dof) (the residuals are in units
of the measurements' σ) and Student's t quantile, J taken as central secants over ±10 % of each parameter (the simulated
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
}
_JOINT_FIELD = {"joint_damping": "damping", "joint_stiffness": "stiffness", "stop_stiffness": "stop_stiffness"}
_BOUNDS = (1e-9, 1e3)


def _current(robot: Robot, fluid: Fluid, name: str) -> float:
    kind, start = FITTABLE[name][2], FITTABLE[name][3]
    if kind == "hydrodynamics":
        default = {"c_d": fluid.c_d, "c_f": fluid.c_f, "c_m": fluid.c_m}.get(name, start)
        return robot.hydro(name, default)
    value = getattr(robot.joints[0], _JOINT_FIELD[name])
    return value if value > 0 else start


def apply_parameters(robot: Robot, values: dict[str, float]) -> Robot:
    """``robot`` with the fitted ``values`` (names of FITTABLE) in its description."""
    hydro = dict(robot.hydrodynamics)
    joints = {}
    for name, v in values.items():
        if FITTABLE[name][2] == "hydrodynamics":
            hydro[name] = float(v)
        else:
            joints[_JOINT_FIELD[name]] = float(v)
    out = replace(robot, hydrodynamics=tuple(sorted(hydro.items())))
    return out.with_joints(**joints) if joints else out


def _controller(m: Measurement, n_joints: int):
    if m.kind == "sine":
        return sine(*m.args)
    if m.kind == "voltages":
        v, rate = read_voltages_csv(m.args[0], n_joints, field=f"measurements line {m.line}: voltages")
        return schedule(v, rate or 20.0)
    return cpg_controller_from_spec(m.args[0], n_joints)[0]


def _groups(rows: list[Measurement], n_joints: int) -> list[tuple[list[int], Any, float]]:
    """(row indices, one controller batch, duration) for rows that can share a simulation."""
    groups: dict[tuple, list[int]] = {}
    ctrls = [_controller(m, n_joints) for m in rows]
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


def calibrate(rows: list[Measurement], fit: list[str], robot: Robot, fluid: Fluid | None = None,
              dt: float = DEFAULT_DT, progress: Callable[[int, int], None] | None = None) -> CalibrationResult:
    """Fit the parameters ``fit`` (names of FITTABLE) of ``robot`` in ``fluid`` to ``rows``;
    ``progress(done, total)`` after each batch of simulations (total: the most the fit can take)."""
    fluid = Fluid() if fluid is None else fluid
    if not fit:
        raise ConfigError(f"fit: name at least one parameter of {', '.join(FITTABLE)}")
    for name in fit:
        if name not in FITTABLE:
            raise ConfigError(f"fit: unknown parameter {name!r}; parameters: {', '.join(FITTABLE)}")
    if len(set(fit)) != len(fit):
        raise ConfigError("fit: a parameter is named twice")
    if "stop_stiffness" in fit and robot.joints[0].stops != "compliant":
        raise ConfigError("fit: stop_stiffness needs a robot with compliant stops ([joints] stops = \"compliant\")")
    n_obs = sum(len(m.values) for m in rows)
    if n_obs <= len(fit):
        raise ConfigError(f"measurements: {n_obs} measured values cannot fit {len(fit)} parameters with any confidence; "
                          f"measure more gaits or quantities")
    t0 = time.perf_counter()
    groups = _groups(rows, robot.n_joints)
    start = {n: _current(robot, fluid, n) for n in fit}
    calls = [0, 0]
    budget = GLOBAL_GENERATIONS + 1 + 40 * len(fit) + 2  # batches: global stage, least squares, intervals

    def residuals_many(logxs: np.ndarray) -> np.ndarray:
        calls[0] += len(logxs)
        calls[1] += 1
        if progress:
            progress(min(calls[1], budget - 1), budget)
        robots = [apply_parameters(robot, dict(zip(fit, np.exp(x)))) for x in logxs]
        preds = _predict(robots, fluid, rows, groups, dt)
        return np.array([[(p[q] - v) / s for p, m in zip(pred, rows) for q, v, s in zip(m.values, m.values.values(), [m.sd[q] for q in m.values])]
                         for pred in preds])

    x0 = np.log([start[n] for n in fit])
    lo = np.maximum(x0 - 3.0, np.log(_BOUNDS[0]))
    hi = np.minimum(x0 + 3.0, np.log(_BOUNDS[1]))
    x_global = _global_search(residuals_many, x0, lo, hi)
    res = optimize.least_squares(lambda x: residuals_many(x[None])[0], x_global, bounds=(lo, hi), diff_step=1e-2,
                                 x_scale="jac", max_nfev=40 * len(fit))
    dof = n_obs - len(fit)
    chi2 = float(np.sum(res.fun**2))
    # the Jacobian of the intervals: central secants over ±SECANT in each log-parameter, all in one
    # batch; the simulated values are rough at smaller scales (joints meeting their stops or not),
    # where a local derivative would overstate the sensitivity and understate the intervals
    X = np.array([res.x + s * SECANT * e for e in np.eye(len(fit)) for s in (1.0, -1.0)])
    RR = residuals_many(np.clip(X, lo, hi))
    J = np.stack([(RR[2 * i] - RR[2 * i + 1]) / (np.clip(X[2 * i, i], lo[i], hi[i]) - np.clip(X[2 * i + 1, i], lo[i], hi[i]))
                  for i in range(len(fit))], axis=1)
    # the residuals are in units of the measurements' σ: a fit worse than they allow widens the
    # intervals (s² = χ²/dof), a better one does not narrow them below the σ's own
    cov, corr = _covariance(J, max(1.0, chi2 / dof), fit)
    q = float(stats.t.ppf(0.975, dof))
    half = q * np.sqrt(np.diag(cov))
    values = dict(zip(fit, np.exp(res.x)))
    pred = _predict([apply_parameters(robot, values)], fluid, rows, groups, dt)[0]
    if progress:
        progress(budget, budget)
    out_rows = []
    for m, p in zip(rows, pred):
        cells = {qn: {"measured": v, "simulated": p[qn], "z": (p[qn] - v) / m.sd[qn]} for qn, v in m.values.items()}
        out_rows.append({"line": m.line, "command": " ".join([m.kind, *map(str, m.args)]), **cells,
                         "periodic": bool(p["aperiodicity_rad"] < APERIODIC)})
    return CalibrationResult(list(fit), start, values, dict(zip(fit, np.exp(res.x - half))), dict(zip(fit, np.exp(res.x + half))),
                             corr, out_rows, chi2, dof, calls[0], time.perf_counter() - t0, apply_parameters(robot, values))


class _Randn:
    """pycma's samples from a seeded Generator (the fit is deterministic)."""

    def __init__(self, seed: int):
        self.gen = np.random.Generator(np.random.PCG64(seed))

    def __call__(self, *shape: int) -> np.ndarray:
        return self.gen.standard_normal(shape)


#: the global stage's budget: generations of CMA-ES (its default population, 4 + 3 ln p)
GLOBAL_GENERATIONS = 12
#: half-width of the secants of the intervals' Jacobian, in the logarithm of each parameter (±10 %)
SECANT = 0.1
#: a simulated gait whose joint angles differ by more than this (rad) one period apart is aperiodic
APERIODIC = 0.01


def _global_search(residuals_many, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """CMA-ES on χ² in the box [lo, hi] of log-parameters, a generation per batch; its best point."""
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
