"""Joint springs and dampers, compliant stops and form drag: energy bookkeeping, closed forms,
and the compiled kernel against the NumPy reference."""

from __future__ import annotations

import numpy as np
import pytest

from mubot.errors import ConfigError
from mubot.physics import Fluid, build_model
from mubot.physics import dynamics as D
from mubot.physics.kernel import accel, scratch
from mubot.robot import load_robot, robot_from_dict
from mubot.sim import SimConfig, schedule, simulate

from .conftest import IDEAL, RIGID, lossless


def test_kernel_equals_reference_with_compliance_and_form_drag(rng):
    robot = load_robot("eel-tapered").with_joints(stiffness=0.02, damping=3e-4, stops="compliant")
    robot = robot.__class__(**{**robot.__dict__, "head": "blunt", "tail": "rounded"})
    p = build_model(robot, Fluid(form_drag=True))
    assert p.form_fwd[0] > 0 and p.form_bwd[-1] > 0 and np.all(p.stop_k > 0)
    n = robot.n_segments + 2
    W, M = scratch(n - 2)
    for _ in range(10):
        q = rng.normal(size=n) * 0.3
        qd = rng.normal(size=n)
        V = rng.uniform(-15, 15, size=n - 3)
        ours = np.zeros(n)
        accel(p.packed(), q, qd, V, ours, np.zeros(n - 3), W, M)
        ref, j = D.accelerations(p, q, qd, V)
        assert np.abs(j.passive).max() > 0
        np.testing.assert_allclose(ours, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())


def test_energy_the_damper_dissipates_equals_the_work_it_does():
    """With only conservative forces besides the joint damper (and a spring), the mechanical
    energy T + ½ k φ² falls by exactly ∫ c φ̇² dt."""
    k, c = 0.05, 5e-4  # the joints' relative motion decays in ~3 ms: resolved by the 0.1 ms records
    robot = lossless("mubot-5").with_joints(stiffness=k, damping=c)
    n = robot.n_segments + 2
    qd0 = np.zeros(n)
    qd0[3:] = [3.0, -2.0, 2.5, -1.5]
    rec = simulate(robot, schedule(np.zeros((1, 4))), SimConfig(duration=0.3, dt=1e-4, record_rate=10000.0), fluid=IDEAL,
                   initial=(np.zeros(n), qd0))
    p = build_model(robot, IDEAL)
    phi, phid = rec.joint_angles[0], rec.joint_rates[0]
    E = np.array([D.kinetic_energy(p, q, qd) for q, qd in zip(rec.q[0], rec.qd[0])]) + 0.5 * k * (phi**2).sum(axis=1)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(rec.t) * ((c * phid[1:] ** 2).sum(1) + (c * phid[:-1] ** 2).sum(1)))])
    # (the body's own drift and spin, set by the initial joint rates, keeps most of T: the damper
    # only takes the energy of the joints' relative motion)
    assert dissipated[-1] > 0.01 * E[0]
    err = np.abs((E[0] - E) - dissipated).max()
    assert err < 1e-3 * dissipated[-1], err / dissipated[-1]  # the trapezoid rule's error


def test_joint_spring_oscillates_at_its_natural_frequency():
    """One joint of a two-segment chain with only a spring: φ oscillates at ω = √(k/I_eff), I_eff the
    relative inertia of the joint from the mass matrix (no stops, no fluid)."""
    robot = lossless(robot_from_dict({"body": {"segments": 2, "length_m": 0.064}})).with_joints(stiffness=0.01)
    p = build_model(robot, RIGID)
    Mm = D.mass_matrix(p, np.zeros(4))
    # the joint's effective inertia: 1 / (D M⁻¹ Dᵀ), D = ∂φ/∂q
    Dv = np.array([0, 0, -1.0, 1.0])
    w = np.sqrt(0.01 * Dv @ np.linalg.solve(Mm, Dv))
    rec = simulate(robot, schedule(np.zeros((1, 1))), SimConfig(duration=1.0, dt=1e-4, record_rate=10000.0), fluid=RIGID,
                   initial=(np.array([0, 0, 0, 1e-3]), np.zeros(4)))
    phi = rec.joint_angles[0, :, 0]
    assert w * rec.t[-1] > 20  # several periods
    np.testing.assert_allclose(phi, 1e-3 * np.cos(w * rec.t), atol=1e-3 * 1e-3)  # small angles: M(φ) ≈ M(0)


def test_form_drag_on_a_coasting_straight_body_matches_the_analytic_solution():
    """u̇ = −(k_f + k_form) u² / m: skin friction and the form drag of the leading (head) face and
    the trailing (tail) base, u(t) = u0 / (1 + k u0 t / m)."""
    robot = load_robot("mubot-5")
    fluid = Fluid(form_drag=True)
    p = build_model(robot, fluid)
    n = robot.n_segments + 2
    u0 = 0.3
    qd0 = np.zeros(n)
    qd0[0] = u0
    rec = simulate(robot, schedule(np.zeros((1, 4))), SimConfig(duration=2.0, record_rate=10.0), fluid=fluid,
                   initial=(np.zeros(n), qd0))
    k = p.friction_k.sum() + p.form_fwd.sum()
    area = np.pi * 0.022 * 0.030 / 4
    assert p.form_fwd.sum() == pytest.approx(0.5 * 1000 * (0.75 + 0.12) * area)  # blunt head, blunt base
    m = p.mass.sum()
    u = u0 / (1 + k * u0 * rec.t / m)
    np.testing.assert_allclose(rec.qd[0, :, 0], u, rtol=1e-10)
    without = simulate(robot, schedule(np.zeros((1, 4))), SimConfig(duration=2.0, record_rate=10.0), initial=(np.zeros(n), qd0))
    assert rec.q[0, -1, 0] < 0.8 * without.q[0, -1, 0]  # ~3x the skin friction: it matters


def test_compliant_stop_settles_where_spring_and_motor_balance():
    """A constant 15 V presses every joint into its stop: at rest, k_s (φ − φ_max) = |τ_motor|
    (K(φ) V/R with the back-EMF gone at rest), and the stop never pulls a joint leaving it."""
    robot = lossless("mubot-5", stops=True).with_joints(stops="compliant")
    V = np.full((1, 4), 15.0)
    rec = simulate(robot, schedule(V), SimConfig(duration=1.0, dt=5e-4, record_rate=100.0), fluid=RIGID)
    phi = rec.joint_angles[0, -1]
    j = robot.joints[0]
    K = j.actuator.k0 + j.actuator.k2 * phi**2
    tau = np.abs(K * 15.0 / j.actuator.resistance)
    np.testing.assert_allclose(j.stop_stiffness * (np.abs(phi) - j.upper), tau, rtol=1e-6)
    assert 0.3 < np.degrees(np.abs(phi).max() - j.upper) < 0.7  # about 0.5° past the limit, as documented
    p = build_model(robot, RIGID)
    # absolute yaws: φ = (0.2, 0.2, 0, 0), φ̇ = (−50, 0, 0, 0)
    out = D.joint_torques(p, np.r_[0, 0, 0, 0.2, 0.4, 0.4, 0.4], np.r_[0, 0, 0, -50.0, -50, -50, -50], np.zeros(4)).passive
    assert out[0] == 0.0 and out[1] < 0  # joint 1 leaves the stop fast: no pull; joint 2 pushed back


def test_bad_compliance_and_end_settings_are_refused():
    base = {"body": {"segments": 3}}
    for change, message in [({"joints": {"damping_nms_per_rad": -1.0}}, "joints.damping_nms_per_rad: must be >= 0"),
                            ({"joints": {"stops": "soft"}}, "joints.stops: expected one of hard, compliant, none"),
                            ({"body": {"segments": 3, "head": "flat"}}, "body.head: expected one of blunt, rounded, pointed"),
                            ({"hydrodynamics": {"c_d": -1.0}}, "hydrodynamics.c_d: must be >= 0")]:
        with pytest.raises(ConfigError, match=message):
            robot_from_dict({**base, **change})
    # which coefficients exist is the physics' to say: a key no term reads is refused by build_model
    with pytest.raises(ConfigError, match="hydrodynamics.c_x: unknown key; allowed keys: c_d, c_f, c_m, form_drag"):
        build_model(robot_from_dict({**base, "hydrodynamics": {"c_x": 1.0}}))
    with pytest.raises(ConfigError, match="fluid.joint_stops: moved to robot.joints.stops"):
        from mubot.physics import fluid_from_dict

        fluid_from_dict({"joint_stops": False})
