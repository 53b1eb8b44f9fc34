"""Dynamics: the compiled kernel against the NumPy reference, Lagrange's equations, closed-form
integrals, and the invariants of the ideal-fluid system."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

from mubot.physics import Fluid, build_model
from mubot.errors import ConfigError
from mubot.physics import model as model_module
from mubot.physics.model import HYDRO_KEYS, TERMS
from mubot.physics import dynamics as D
from mubot.physics.kernel import accel, scratch
from mubot.robot import Segment, list_presets, load_robot, ellipse_perimeter
from mubot.sim import SimConfig, schedule, simulate

from .conftest import IDEAL, lossless


def _kernel_accel(p, q, qd, V):
    n = q.shape[0]
    W, M = scratch(n - 2)
    out = np.zeros(n)
    cur = np.zeros(n - 3)
    accel(p.packed(), q, qd, V, out, cur, W, M)
    return out, cur


@pytest.mark.parametrize("name", list_presets())
def test_kernel_equals_reference(name, rng):
    robot = load_robot(name)
    p = build_model(robot, Fluid(end_terms="segments"))
    n = robot.n_segments + 2
    for _ in range(10):
        q = rng.normal(size=n) * 0.6
        qd = rng.normal(size=n) * 0.8
        V = rng.uniform(-20, 20, size=n - 3)  # beyond the clip on purpose
        ours, cur = _kernel_accel(p, q, qd, V)
        ref, j = D.accelerations(p, q, qd, V)
        np.testing.assert_allclose(ours, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())
        np.testing.assert_allclose(cur, j.current, rtol=1e-13, atol=0)


#: the dynamics with every term of TERMS off: the rigid chain and the commanded torques only
ALL_OFF = Fluid(added_mass=False, end_terms="off", drag=False, friction=False, form_drag=False)


def _switched(name: str, which: str):
    """(robot, fluid): ``name`` with only the term ``which`` on, every term on (``"every term"``)
    or none (``"no term"``)."""
    robot = load_robot(name).with_joints(actuator={"back_emf": False}, stops="none", stiffness=0.0, damping=0.0)
    fluid = ALL_OFF
    terms = [TERMS[which]] if which in TERMS else list(TERMS.values()) if which == "every term" else []
    for term in terms:
        robot, fluid = term.on(robot, fluid)
    return robot, fluid


@pytest.mark.parametrize("which", [*TERMS, "every term"])
@pytest.mark.parametrize("name", ["mubot-5", "eel-tapered"])
def test_kernel_equals_reference_for_each_term(name, which, rng):
    """Each switchable term (TERMS), and all of them at once, in the compiled kernel and the NumPy
    reference; each one moves the accelerations (a switch that does nothing fails here)."""
    robot, fluid = _switched(name, which)
    p, p_off = build_model(robot, fluid), build_model(*_switched(name, "no term"))
    n = robot.n_segments + 2
    moved = 0.0
    for _ in range(10):
        q = rng.normal(size=n) * 0.6
        qd = rng.normal(size=n) * 0.8
        V = rng.uniform(-20, 20, size=n - 3)
        ours, cur = _kernel_accel(p, q, qd, V)
        ref, j = D.accelerations(p, q, qd, V)
        np.testing.assert_allclose(ours, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())
        np.testing.assert_allclose(cur, j.current, rtol=1e-13, atol=0)
        moved = max(moved, float(np.abs(ours - _kernel_accel(p_off, q, qd, V)[0]).max() / np.abs(ours).max()))
    assert moved > 1e-6, f"switching on {which} did not change the accelerations"


def test_every_robot_coefficient_the_model_reads_is_named_by_a_term():
    """A coefficient ``build_model`` reads from the robot (``robot.hydro("key", …)``) is a key a
    robot file may carry only once a term of TERMS names it (HYDRO_KEYS is derived from them):
    a term added without its TERMS entry fails here, and its robot key would be refused."""
    source = (Path(model_module.__file__)).read_text(encoding="utf-8")
    read = set(re.findall(r"robot\.hydro\(\s*\"(\w+)\"", source))
    assert read, "build_model reads no robot coefficient: the pattern above is stale"
    assert read <= set(HYDRO_KEYS), f"add a TERMS entry with hydro={{...}} for {sorted(read - set(HYDRO_KEYS))}"
    assert set(HYDRO_KEYS) == {key for term in TERMS.values() for key in term.hydro}


def test_a_robot_coefficient_no_term_reads_is_refused_naming_the_keys():
    robot = replace(load_robot("mubot-5"), hydrodynamics=(("c_x", 1.0),))
    with pytest.raises(ConfigError, match=r"hydrodynamics\.c_x: unknown key; allowed keys: " + ", ".join(HYDRO_KEYS)):
        build_model(robot)


def test_every_term_has_its_place_in_docs_physics():
    text = (Path(__file__).resolve().parents[1] / "docs" / "physics.md").read_text(encoding="utf-8")
    missing = [name for name in TERMS if f"`{name}`" not in text]
    assert missing == [], f"docs/physics.md names no term {missing}"


def test_lagrange_equations_by_finite_differences(rng):
    """With only the conservative terms (body + added mass), q̈ solves
    d/dt ∂T/∂q̇ − ∂T/∂q = Q for T = ½ q̇ᵀ M(q) q̇, M from the Jacobian-built reference;
    Ṁ and ∂T/∂q by central differences."""
    robot = lossless("eel-tapered")
    p = build_model(robot, IDEAL)
    n = robot.n_segments + 2
    q = rng.normal(size=n) * 0.5
    qd = rng.normal(size=n) * 0.5
    V = rng.uniform(-10, 10, size=n - 3)
    qdd, cur = _kernel_accel(p, q, qd, V)
    h = 1e-6
    Mdot = np.zeros((n, n))
    dTdq = np.zeros(n)
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        Mp, Mm = D.mass_matrix(p, q + e), D.mass_matrix(p, q - e)
        Mdot += (Mp - Mm) / (2 * h) * qd[k]
        dTdq[k] = 0.5 * qd @ ((Mp - Mm) / (2 * h)) @ qd
    K = robot.joints[0].actuator
    phi = q[3:] - q[2:-1]
    tau = (K.k0 + K.k2 * phi**2) * np.clip(V, -15, 15) / K.resistance
    Q = np.zeros(n)
    Q[3:] += tau
    Q[2:-1] -= tau
    lhs = D.mass_matrix(p, q) @ qdd + Mdot @ qd - dTdq
    np.testing.assert_allclose(lhs, Q, rtol=0, atol=1e-8 * np.abs(D.mass_matrix(p, q) @ qdd).max())


def test_lateral_drag_integral_matches_quadrature(rng):
    robot = load_robot("eel-tapered")
    p = build_model(robot)
    for _ in range(20):
        v = rng.normal(size=robot.n_segments)
        om = rng.normal(size=robot.n_segments) * 20
        i0, i1 = D.lateral_drag(p, v, om)
        for i in range(robot.n_segments):
            l, h0, k = p.length[i], p.depth0[i], p.depth_slope[i]

            def f(s, m=0):
                w = v[i] - om[i] * s
                return s**m * (h0 + k * s) * abs(w) * w

            pts = [v[i] / om[i]] if 0 < v[i] / om[i] < l else None
            ref0 = integrate.quad(f, 0, l, points=pts, epsabs=0, epsrel=1e-12)[0]
            ref1 = integrate.quad(lambda s: f(s, 1), 0, l, points=pts, epsabs=0, epsrel=1e-12)[0]
            assert i0[i] == pytest.approx(ref0, rel=1e-9, abs=1e-15)
            assert i1[i] == pytest.approx(ref1, rel=1e-9, abs=1e-17)


def test_segment_integrals_against_closed_forms():
    seg = Segment(length=0.05, width=(0.01, 0.03), depth=(0.02, 0.04))
    rho = 1000.0
    # volume of a frustum with elliptical sections: ∫ π W H / 4 ds
    vol = integrate.quad(lambda s: seg.section_area(s), 0, seg.length)[0]
    assert seg.volume() == pytest.approx(vol, rel=1e-12)
    m, c, J = seg.mass_properties(rho)
    assert m == pytest.approx(rho * vol, rel=1e-12)
    com = integrate.quad(lambda s: s * seg.section_area(s), 0, seg.length)[0] / vol
    assert c == pytest.approx(com, rel=1e-12)
    jz = integrate.quad(
        lambda s: rho * seg.section_area(s) * ((s - com) ** 2 + (0.01 + 0.4 * s) ** 2 / 16), 0, seg.length
    )[0]
    assert J == pytest.approx(jz, rel=1e-10)
    A, B, C = seg.added_mass_moments(rho, 1.0)
    ma = lambda s: rho * math.pi * (0.02 + 0.4 * s) ** 2 / 4  # noqa: E731
    assert A == pytest.approx(integrate.quad(ma, 0, seg.length)[0], rel=1e-12)
    assert B == pytest.approx(integrate.quad(lambda s: s * ma(s), 0, seg.length)[0], rel=1e-12)
    assert C == pytest.approx(integrate.quad(lambda s: s * s * ma(s), 0, seg.length)[0], rel=1e-12)
    for a, b in [(1.0, 1.0), (1.0, 0.5), (3.0, 0.2), (1.0, 1e-3)]:
        arc = integrate.quad(lambda t: math.hypot(a * math.sin(t), b * math.cos(t)), 0, 2 * math.pi, limit=200)[0]
        assert ellipse_perimeter(a, b) == pytest.approx(arc, rel=1e-9)


def test_oblique_translation_of_uniform_body_feels_no_reactive_load():
    """Lighthill end terms and the Kirchhoff (Munk) terms cancel for a straight, uniform body
    translating obliquely: no force, no moment, no joint torque (eq. 4.1–4.3)."""
    robot = lossless("mubot-5")
    p = build_model(robot, Fluid(drag=False, friction=False))
    n = robot.n_segments + 2
    q = np.zeros(n)
    q[2:] = 0.3  # straight, yawed
    qd = np.zeros(n)
    qd[:2] = [0.2, -0.05]
    qdd, _ = _kernel_accel(p, q, qd, np.zeros(n - 3))
    np.testing.assert_allclose(qdd, 0.0, atol=1e-13)


def _momenta(rec, p):
    return np.array([[D.momentum(p, rec.q[b, t], rec.qd[b, t]) for t in range(rec.t.size)] for b in range(rec.batch)])


@pytest.mark.parametrize("stops", [False, True])
def test_momentum_of_body_and_fluid_is_conserved(stops, rng):
    """Internal torques only (drag, end terms, back-EMF off): body + fluid linear and angular
    momentum stay at zero to integrator accuracy, through the joint stops' impacts too."""
    robot = lossless("mubot-5", stops=stops)
    fluid = IDEAL
    if stops:
        V = rng.choice([-15.0, 15.0], size=(3, 40, robot.n_joints))
    else:  # bounded motion without stops: a zero-mean drive
        t = np.arange(40)[:, None] / 20.0
        V = 1.0 * np.sin(2 * np.pi * 3.0 * t + rng.uniform(0, 6, size=(3, 1, robot.n_joints)))
    rec = simulate(robot, schedule(V, 20.0), SimConfig(duration=2.0, dt=1e-3, record_rate=50.0), fluid=fluid)
    assert not rec.diverged.any()
    p = build_model(robot, fluid)
    P = _momenta(rec, p)
    # the gross momentum of the moving parts, Σ m|u| + m_vv|v|, sets the scale
    gross = max(
        float(np.sum(p.mass * np.abs(k.u) + p.mvv * np.abs(k.v)))
        for k in (D.kinematics(p, rec.q[b, t], rec.qd[b, t]) for b in range(rec.batch) for t in range(rec.t.size))
    )
    assert gross > 1e-3
    # impacts are located on the step's cubic interpolant: conservation to that accuracy
    tol = 1e-6 if stops else 1e-8
    assert np.abs(P[..., :2]).max() < tol * gross
    assert np.abs(P[..., 2]).max() < tol * gross * robot.length
    if stops:
        assert np.abs(rec.joint_angles).max() <= robot.joints[0].upper + 1e-12
        assert np.isclose(np.abs(rec.joint_angles).max(), robot.joints[0].upper)


def test_energy_is_conserved_without_dissipation(rng):
    robot = lossless("eel-tapered")
    n = robot.n_segments + 2
    qd0 = np.zeros(n)
    qd0[3:] = rng.normal(size=n - 3)  # joint rates, reduced coordinates
    rec = simulate(robot, schedule(np.zeros((1, robot.n_joints))), SimConfig(duration=1.0, record_rate=10.0),
                   fluid=IDEAL, initial=(np.zeros(n), qd0))
    p = build_model(robot, IDEAL)
    E = np.array([D.kinetic_energy(p, rec.q[0, t], rec.qd[0, t]) for t in range(rec.t.size)])
    assert np.abs(rec.joint_angles).max() > 0.3
    assert np.abs(E / E[0] - 1).max() < 1e-9


def test_inelastic_stops_only_remove_energy(rng):
    robot = lossless("mubot-5", stops=True)
    n = robot.n_segments + 2
    qd0 = np.zeros(n)
    qd0[3:] = [3.0, -2.0, 2.5, -3.0]
    fluid = IDEAL
    rec = simulate(robot, schedule(np.zeros((1, 4))), SimConfig(duration=0.5, dt=1e-3, record_rate=1000.0), fluid=fluid,
                   initial=(np.zeros(n), qd0))
    p = build_model(robot, fluid)
    E = np.array([D.kinetic_energy(p, rec.q[0, t], rec.qd[0, t]) for t in range(rec.t.size)])
    drops = -np.diff(E) / E[0]
    assert drops.min() >= -1e-12  # never gains energy
    assert (drops > 1e-3).sum() >= 2  # impacts: sudden losses
    assert E[-1] < 0.95 * E[0]


def test_mirrored_voltages_mirror_the_trajectory(rng):
    robot = load_robot("mubot-9")
    V = rng.uniform(-15, 15, size=(1, 60, robot.n_joints))
    cfg = SimConfig(duration=3.0, record_rate=20.0)
    a = simulate(robot, schedule(V, 20.0), cfg)
    b = simulate(robot, schedule(-V, 20.0), cfg)
    np.testing.assert_allclose(b.q[..., 0], a.q[..., 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.q[..., 1:], -a.q[..., 1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.energy, a.energy, rtol=1e-12, atol=1e-15)


def test_straight_body_coasting_along_its_axis_feels_only_friction():
    """u̇ = −k u² / m with k = Σ ½ ρ c_f ∫P ds: u(t) = u0 / (1 + k u0 t / m)."""
    robot = load_robot("eel-tapered")
    n = robot.n_segments + 2
    fluid = Fluid()
    p = build_model(robot, fluid)
    u0 = 0.3
    qd0 = np.zeros(n)
    qd0[0] = u0
    rec = simulate(robot, schedule(np.zeros((1, robot.n_joints))), SimConfig(duration=2.0, record_rate=10.0),
                   fluid=fluid, initial=(np.zeros(n), qd0))
    k = p.friction_k.sum()
    m = p.mass.sum()
    t = rec.t
    u = u0 / (1 + k * u0 * t / m)
    x = m / k * np.log1p(k * u0 * t / m)
    np.testing.assert_allclose(rec.qd[0, :, 0], u, rtol=1e-10)
    np.testing.assert_allclose(rec.q[0, :, 0], x, rtol=1e-10, atol=1e-14)
    assert np.abs(rec.q[0, :, 1:]).max() < 1e-14 and np.abs(rec.qd[0, :, 1:]).max() < 1e-14
