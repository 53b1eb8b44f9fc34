"""Convergence study of the time step. Run: ``python benchmarks/run.py convergence``.

1. Mean forward speed (final 3 s of 11 s) and the trajectory itself — the joint angles (max over
   the run of |φ − φ_fine|, % of the ±9.7° limit) and the head's lateral speed (max error, % of its
   largest value) — at each step against the same rollout at a 10× finer step, for three sine
   gaits and the Table 4-1 CPG on the three robots.
2. Learned gaits from rest and every optional term (mean speed against the same rollout at
   0.125 ms): the learned wave CPG of ``tests/data/wave-trial1-seed41.toml`` (a clipped start-up
   spike, many joints on their stops at once), a sine commanded above the clip, and the
   modelling table's two gaits with compliant stops, joint springs and dampers and form drag all
   on, and with compliant stops alone (chaotic: marked).
3. The joint angles against the event-driven reference (``mubot.physics.reference``: SciPy's
   DOP853 between exactly located events, no shared code with the time loop) over 0–2 s, for
   the CLI's default gait (~50 stop events a second) and a closed-loop CPG gait (Table 4-1,
   per-module, joint-angle feedback gain 20), with the observed order.

A gait converges only if it is periodic: some low-amplitude gaits of the long bodies hit their
stops irregularly (a chaotic regime, the joint angles differ from one period to the next), and
their 3 s mean speed and trajectory have no limit as the step shrinks. The table marks each
rollout's periodicity, max |φ(t) − φ(t + T)| over 8–11 s at the finest step (> 0.01 rad:
aperiodic), and the criterion of docs/results.md (1 %) applies to the periodic ones."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mubot.cpg import ParameterSpace, analyze, cpg_controller_from_spec, cpg_rollout, load_cpg
from mubot.physics import Fluid, build_model
from mubot.physics.reference import CPGArrays, Reference, sine_voltage
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate, sine

GAITS = ((10.0, 3.0, 0.8), (15.0, 2.0, 0.5), (6.0, 4.0, 1.0))
STEPS = (4e-3, 2e-3, 1e-3, 5e-4)
ROBOTS = ("mubot-5", "mubot-9", "eel-tapered")
RATE = 250.0  # records every 4 ms: a whole number of steps at every step here and at a tenth of it
FINE_RATE = 500.0  # the finer rollouts record every 2 ms (a whole number of steps at every dt/10): periodicity needs more than RATE


def _controllers(robot):
    a, f, d = (np.array(x) for x in zip(*GAITS))
    ctrl, _ = cpg_controller_from_spec("thesis-table-4-1", robot.n_joints)
    return [(sine(a, f, d), list(f)), (ctrl, [None])]


def _rollouts(robot, dt: float, rate: float = RATE):
    """One full recording per controller of :func:`_controllers` (11 s at ``rate``)."""
    return [simulate(robot, ctrl, SimConfig(duration=11.0, dt=dt, record_rate=rate)) for ctrl, _ in _controllers(robot)]


def _periodicity(recs, robot) -> np.ndarray:
    per = []
    for rec, (_, freqs) in zip(recs, _controllers(robot)):
        late = rec.t >= 8.0
        t = rec.t[late]
        for b, f in enumerate(freqs):
            phi = rec.joint_angles[b, late]
            if f is None:  # the CPG's own period, from its output
                f = analyze(t, rec.voltage[b, late, :1], transient=0.0).frequency_hz
            T = 1.0 / f
            ok = t <= t[-1] - T
            shifted = np.stack([np.interp(t[ok] + T, t, phi[:, k]) for k in range(phi.shape[1])], axis=1)
            per.append(float(np.abs(shifted - phi[ok]).max()))
    return np.array(per)


def _compare(recs, fine, lim):
    speeds, ref, e_phi, e_vy = [], [], [], []
    every = int(round(FINE_RATE / RATE))
    for r, g in zip(recs, fine):
        speeds.append(r.metrics((8.0, 11.0))["mean_forward_speed_m_s"])
        ref.append(g.metrics((8.0, 11.0))["mean_forward_speed_m_s"])
        phi_g, vy_g = g.joint_angles[:, ::every], g.qd[:, ::every, 1]
        e_phi.append(np.abs(r.joint_angles - phi_g).max(axis=(1, 2)) / lim)
        e_vy.append(np.abs(r.qd[..., 1] - vy_g).max(axis=1) / np.abs(vy_g).max(axis=1))
    return (np.concatenate(x) for x in (speeds, ref, e_phi, e_vy))


def _closed_loop():
    spec = load_cpg("thesis-table-4-1")
    space = ParameterSpace(replace(spec.network, feedback_gain=20.0), "per-module", spec.space.bounds)
    return space, space.defaults()


def _against_reference(duration: float) -> list[dict]:
    robot = load_robot("mubot-5")
    model = build_model(robot)
    t_out = np.arange(int(round(duration * RATE)) + 1) / RATE
    space, v = _closed_loop()
    g = space.network(v).to_matsuoka()
    refs = {"sine 10 V 3 Hz 0.8 rad": Reference(model, voltage=sine_voltage(10.0, 3.0, 0.8, 4)),
            "closed-loop CPG (feedback 20)": Reference(model, cpg=CPGArrays(g.tau1, g.tau2, g.b, g.s, g.C, g.F, g.O, g.z0()))}
    rows = []
    for label, ref in refs.items():
        t0 = time.perf_counter()
        out = ref.run(t_out)
        wall = time.perf_counter() - t0
        phi_ref = out.q[:, 3:] - out.q[:, 2:-1]
        errs = []
        for dt in STEPS:
            cfg = SimConfig(duration=duration, dt=dt, record_rate=RATE)
            rec = (simulate(robot, sine(10.0, 3.0, 0.8), cfg) if label.startswith("sine")
                   else cpg_rollout(robot, space, v[None], cfg).recording)
            errs.append(float(np.abs(rec.joint_angles[0] - phi_ref).max()))
        rows.append(dict(label=label, errors=errs, events=len(out.events), wall=wall, limit=robot.joints[0].upper))
    return rows


DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
FINEST = 1.25e-4


def _optional_cases():
    """(label, robot, fluid, controller) of part 2."""
    base = load_robot("mubot-5")
    seed41, _ = cpg_controller_from_spec(DATA / "wave-trial1-seed41.toml", base.n_joints)
    fast = sine(np.array([10.0, 15.0]), np.array([3.0, 8.75]), np.array([0.8, 1.31]))
    allon = base.with_joints(stops="compliant", damping=1e-4, stiffness=0.01)
    return [("learned wave CPG (wave-trial1 seed 41)", base, Fluid(), seed41),
            ("sine commanded at 22 V, 10 Hz, 1.35 rad", base, Fluid(), sine(22.0, 10.0, 1.35)),
            ("all optional terms: sine 10 V 3 Hz / 15 V 8.75 Hz", allon, replace(Fluid(), form_drag=True), fast),
            ("compliant stops alone: the same two sines", base.with_joints(stops="compliant"), Fluid(), fast)]


def _optional(quick: bool) -> list[dict]:
    rows = []
    for label, robot, fluid, ctrl in _optional_cases()[: 2 if quick else None]:
        def speed(dt):
            rec = simulate(robot, ctrl, SimConfig(duration=11.0, dt=dt, record_rate=50.0), fluid=fluid, record="minimal")
            return rec.metrics((8.0, 11.0))["mean_forward_speed_m_s"]
        ref = speed(FINEST)
        rows.append(dict(label=label, ref=ref, errors=[np.abs(speed(dt) / ref - 1) for dt in STEPS]))
    return rows


def run(quick: bool = False) -> list[dict]:
    rows = []
    for name in ROBOTS[:1] if quick else ROBOTS:
        robot = load_robot(name)
        lim = robot.joints[0].upper
        for dt in STEPS[1:3] if quick else STEPS:
            t0 = time.perf_counter()
            recs = _rollouts(robot, dt)
            wall = time.perf_counter() - t0
            fine = _rollouts(robot, dt / 10, FINE_RATE)
            v, ref, e_phi, e_vy = _compare(recs, fine, lim)
            per = _periodicity(fine, robot)
            rows.append(dict(robot=name, dt_ms=dt * 1e3, speeds=v, ref=ref, rel_err=np.abs(v / ref - 1), wall_s=wall,
                             periodic=per < 1e-2, aperiodicity=per, phi_err=e_phi, vy_err=e_vy))
    return [{"kind": "steps", "rows": rows}, {"kind": "reference", "rows": [] if quick else _against_reference(2.0)},
            {"kind": "optional", "rows": _optional(quick)}]


def table(result: list[dict]) -> str:
    rows = result[0]["rows"]
    labels = [f"sine {a:g}V {f:g}Hz {d:g}rad" for a, f, d in GAITS] + ["cpg thesis-table-4-1"]
    out = [f"{'robot':<12} {'dt ms':>6} " + " ".join(f"{lab[:24]:>26}" for lab in labels)
           + f" {'worst periodic':>15} {'wall s':>7}"]
    for r in rows:
        cells = " ".join(
            f"{v:8.4f} m/s ({e * 100:6.3f}%){' ' if p else '*'}" for v, e, p in zip(r["speeds"], r["rel_err"], r["periodic"])
        )
        worst = r["rel_err"][r["periodic"]].max() * 100 if r["periodic"].any() else float("nan")
        out.append(f"{r['robot']:<12} {r['dt_ms']:>6.2f} {cells} {worst:14.3f}% {r['wall_s']:>7.2f}")
    out.append("(each cell: mean speed over 8–11 s, and its error against the same rollout at dt/10;")
    out.append(" * an aperiodic gait, max |φ(t) − φ(t+T)| > 0.01 rad in steady state: no pointwise limit)")
    out.append("")
    out.append(f"{'robot':<12} {'dt ms':>6} " + " ".join(f"{lab[:24]:>26}" for lab in labels))
    for r in rows:
        cells = " ".join(f"φ {100 * a:7.4f}% v_y {100 * b:6.2f}%{' ' if p else '*'}"
                         for a, b, p in zip(r["phi_err"], r["vy_err"], r["periodic"]))
        out.append(f"{r['robot']:<12} {r['dt_ms']:>6.2f} {cells}")
    out.append("(trajectory error against dt/10 over 0–11 s: joint angles, max |Δφ| in % of the ±9.7° limit;")
    out.append(" head lateral speed, max |Δv_y| in % of its largest value)")
    ref = result[1]["rows"]
    if ref:
        out.append("")
        out.append(f"{'mubot-5 against the event-driven reference, 0–2 s':<52} " + " ".join(f"{f'{dt * 1e3:g} ms':>10}" for dt in STEPS)
                   + f" {'order':>6} {'events':>7}")
        for r in ref:
            e = np.array(r["errors"]) / r["limit"] * 100
            order = np.log(r["errors"][1] / r["errors"][2]) / np.log(2.0)
            out.append(f"{r['label']:<52} " + " ".join(f"{x:9.2e}%" for x in e) + f" {order:>6.1f} {r['events']:>7}")
        out.append("(max |φ − φ_ref| over 0–2 s, % of the joint limit; order between 2 and 1 ms)")
    out.append("")
    out.append(f"{'mubot-5, mean speed over 8–11 s from rest':<52} " + " ".join(f"{f'{dt * 1e3:g} ms':>10}" for dt in STEPS)
               + f" {'0.125 ms':>18}")
    for r in result[2]["rows"]:
        for i, ref in enumerate(r["ref"]):
            cells = " ".join(f"{100 * e[i]:9.3f}%" for e in r["errors"])
            out.append(f"{(r['label'] if i == 0 else ''):<52} {cells} {ref:>14.4f} m/s")
    out.append("(error of the mean speed against the same rollout at 0.125 ms; the compliant-stops-alone gaits are")
    out.append(" chaotic: starts 1e-14 apart part within seconds, so their error is their spread, not a step error)")
    return "\n".join(out)
