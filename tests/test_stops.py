"""Joint stops against an independent, event-driven reference (``mubot.physics.reference``:
SciPy's DOP853 between events, exact LCPs at impacts and releases, the NumPy dynamics): the
compiled time loop's impacts, grazes, sticking and releases keep its joint-angle trajectory at
the integrator's order, through chattering stops and a closed loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mubot.cpg import ParameterSpace, cpg_rollout, load_cpg
from mubot.physics import build_model
from mubot.physics.reference import CPGArrays, Reference, sine_voltage
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate, sine

RECORD = 250.0
LIMIT = np.radians(9.7)


def _closed_loop_space():
    """Table 4-1's CPG, per-module, with joint-angle feedback (gain 20): the gait whose events
    (impacts, releases, the CPG's kinks) feed back into the controller."""
    spec = load_cpg("thesis-table-4-1")
    net = replace(spec.network, feedback_gain=20.0)
    space = ParameterSpace(net, "per-module", spec.space.bounds)
    return space, space.defaults()


@pytest.fixture(scope="module")
def references():
    model = build_model(load_robot("mubot-5"))
    t = np.arange(int(round(1.0 * RECORD)) + 1) / RECORD
    sine_ref = Reference(model, voltage=sine_voltage(10.0, 3.0, 0.8, 4)).run(t)
    space, v = _closed_loop_space()
    g = space.network(v).to_matsuoka()
    cpg = CPGArrays(g.tau1, g.tau2, g.b, g.s, g.C, g.F, g.O, g.z0())
    t1 = t[: int(0.6 * RECORD) + 1]
    cpg_ref = Reference(model, cpg=cpg).run(t1)
    return {"sine": sine_ref, "cpg": cpg_ref}


def _error(rec, ref):
    phi = ref.q[:, 3:] - ref.q[:, 2:-1]
    return float(np.abs(rec.joint_angles[0] - phi).max())


def test_chattering_sine_gait_matches_the_reference_at_the_default_step(references):
    """The CLI's default gait (10 V, 3 Hz, 0.8 rad: ~50 stop events a second) at dt = 2 ms: the
    joint angles within 0.5 % of the joint range of the reference (issue 12: ≤ 0.1°; 4 % when a
    stop held a joint to the end of its step); measured 2e-5 %."""
    rec = simulate("mubot-5", sine(10.0, 3.0, 0.8), SimConfig(duration=1.0, record_rate=RECORD))
    err = _error(rec, references["sine"])
    assert np.degrees(err) < 0.1
    assert err < 1e-5 * LIMIT


def test_closed_loop_cpg_gait_matches_the_reference(references):
    space, v = _closed_loop_space()
    errs = {}
    for dt in (2e-3, 1e-3):
        rec = cpg_rollout("mubot-5", space, v[None], SimConfig(duration=0.6, dt=dt, record_rate=RECORD)).recording
        errs[dt] = _error(rec, references["cpg"])
    assert np.degrees(errs[2e-3]) < 0.1
    assert errs[2e-3] / errs[1e-3] > 4  # at least second order


def test_joint_angles_converge_at_the_integrators_order_through_chattering_stops():
    """Impacts (grazes too) and releases located inside the step keep the joint-angle trajectory
    at RK4's order, not first order."""
    robot = load_robot("mubot-5")
    lim = robot.joints[0].upper
    phi = {dt: simulate(robot, sine(10.0, 3.0, 0.8), SimConfig(duration=2.0, dt=dt, record_rate=250.0)).joint_angles[0]
           for dt in (4e-3, 2e-3, 2.5e-4)}
    e4 = np.abs(phi[4e-3] - phi[2.5e-4]).max() / lim
    e2 = np.abs(phi[2e-3] - phi[2.5e-4]).max() / lim
    assert e2 < 1e-5  # 8.5e-7 of the limit (3.7e-2 when a stop held a joint to the end of the step)
    assert e4 / e2 > 8  # 13: order 3.7 (2.1: first order)


def test_the_reference_conserves_momentum_through_impacts():
    """With no dissipation and no back-EMF, body + fluid momentum stays zero through the
    reference's impacts and releases too: the check that makes it a reference."""
    from mubot.physics import Fluid
    from mubot.physics import dynamics as D

    robot = load_robot("mubot-5").with_joints(actuator={"back_emf": False})
    model = build_model(robot, Fluid(end_terms="off", drag=False, friction=False))
    out = Reference(model, voltage=sine_voltage(15.0, 4.0, 0.8, 4)).run(np.arange(0, 0.4001, 0.01))
    P = np.array([D.momentum(model, q, qd) for q, qd in zip(out.q, out.qd)])
    gross = max(float(np.abs(D.mass_matrix(model, q) @ qd).sum()) for q, qd in zip(out.q, out.qd))
    assert gross > 1e-4
    assert np.abs(P).max() < 1e-6 * gross  # measured 1.6e-7 (DOP853 at rtol 1e-12 over 40 events); a missing term: O(1)
    assert len(out.events) > 5 and np.isclose(np.abs(out.q[:, 3:] - out.q[:, 2:-1]).max(), LIMIT)
