"""Converged by construction: the reported speed of a gait is the time step's limit for its initial
state (docs/physics.md, "Time step"), also for gaits whose start-up transient is clipped by the
actuator and hits the stops many times at once."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mubot.cpg import cpg_controller_from_spec
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate, sine
from mubot.sim.controllers import matsuoka
from mubot.sim.kernel import CONTROLLER_H_LAMBDA

DATA = Path(__file__).parent / "data"


def _speed(robot, controller, dt: float, duration: float = 11.0) -> float:
    rec = simulate(robot, controller, SimConfig(duration=duration, dt=dt), record="minimal")
    return float(rec.metrics(window=(duration - 3.0, duration))["mean_forward_speed_m_s"][0])


def test_seed41_wave_gait_is_the_same_gait_at_the_default_step_and_a_quarter_of_it():
    """`mubot train wave-trial1 --seed 41` learned this CPG; at 2 ms its rollout from rest fell
    into a second, faster periodic gait (0.3670 m/s) that no finer step reproduces (0.2877 m/s at
    1, 0.5 and 0.25 ms and with the event-driven reference): the command's crossings of the 15 V
    clip were not located, and RK4 across them is second order."""
    robot = load_robot("mubot-5")
    ctl, _ = cpg_controller_from_spec(DATA / "wave-trial1-seed41.toml", robot.n_segments - 1)
    v2, v05 = _speed(robot, ctl, 0.002), _speed(robot, ctl, 0.0005)
    assert abs(v05 - 0.2877) < 5e-4  # the dt -> 0 limit the issue measured independently
    assert abs(v2 - v05) / v05 < 1e-3  # within 0.1 % (measured 0.007 %); 27 % before the fix


def test_joint_angles_converge_at_fourth_order_through_a_clipped_start():
    """Pointwise over the start-up transient (a ~55 V command spike clipped at 15 V, joints on
    their stops): halving the step divides the error by about 2⁴ (it was about 2¹ with the clip
    crossings and the CPG's state at events taken from the continuous extension)."""
    robot = load_robot("mubot-5")
    ctl, _ = cpg_controller_from_spec(DATA / "wave-trial1-seed41.toml", robot.n_segments - 1)
    # 1 and 0.5 ms: both below the controller's split (h λ ≤ 0.5 with λ ≈ 475 s⁻¹), so the step halves
    recs = {dt: simulate(robot, ctl, SimConfig(duration=0.1, dt=dt, record_rate=500.0)) for dt in (0.001, 0.0005, 0.0000625)}
    ref = recs[0.0000625].joint_angles[0]
    e2, e1 = (np.abs(recs[dt].joint_angles[0] - ref).max() for dt in (0.001, 0.0005))
    assert np.abs(ref).max() > 0.16  # the joints reached their stops (0.169 rad)
    assert e1 < e2 / 8.0 and e2 < 1e-6


def _cpg_jacobian(row) -> np.ndarray:
    """The Matsuoka network's Jacobian with every neuron active, written from eq. 2.2 here."""
    n, nj = int(row[0]), int(row[1])
    L = matsuoka.layout(n, nj)
    t1, t2, b, C = row[L["tau1"]], row[L["tau2"]], row[L["b"]], row[L["C"]].reshape(n, n)
    J = np.zeros((2 * n, 2 * n))
    J[:n, :n] = -(np.eye(n) + C) / t1[:, None]
    J[:n, n:] = np.diag(-b / t1)
    J[n:, :n] = np.diag(1.0 / t2)
    J[n:, n:] = np.diag(-1.0 / t2)
    return J


def test_the_step_is_split_while_the_cpg_is_stiff():
    """The time loop splits each step so that h λ ≤ 0.5 for the CPG's fastest mode: its bound
    (Gelfand's formula, compiled) lies within 5 % above NumPy's eigenvalues, a 2 ms rollout of
    the stiff seed-41 CPG (τ1 = 5 ms: 2 parts) equals a 1 ms one, and Table 4-1's CPG (λ ≈ 172
    s⁻¹) is integrated whole."""
    robot = load_robot("mubot-5")
    for spec, parts in ((DATA / "wave-trial1-seed41.toml", 2), ("thesis-table-4-1", 1)):
        ctl, _ = cpg_controller_from_spec(spec, robot.n_segments - 1)
        row = ctl.rows[0]
        rho = max(np.abs(np.linalg.eigvals(_cpg_jacobian(row))).max(), 1.0 / row[matsuoka.layout(int(row[0]), 4)["tau1"]].min())
        bound = matsuoka.fastest_rate(row)
        assert rho <= bound < 1.05 * rho
        assert int(np.ceil(0.002 * rho / CONTROLLER_H_LAMBDA)) == parts
    ctl, _ = cpg_controller_from_spec(DATA / "wave-trial1-seed41.toml", robot.n_segments - 1)
    a, b = (simulate(robot, ctl, SimConfig(duration=0.5, dt=dt, record_rate=100.0)).joint_angles[0] for dt in (0.002, 0.001))
    assert np.abs(a - b).max() < 1e-7  # events are found per part, not per 1 ms step: 1.5e-8 rad apart


def test_a_sine_commanded_above_the_clip_converges():
    """A sine commanded at 22 V (clipped to 15 V: a squarer wave), 10 Hz, lag 1.35 rad."""
    robot = load_robot("mubot-5")
    v = [_speed(robot, sine(22.0, 10.0, 1.35), dt) for dt in (0.002, 0.0005)]
    assert abs(v[0] - v[1]) / v[1] < 1e-4  # measured 1.7e-5 (1.1e-4 before the clip was located)


def _compliant_all_on():
    from dataclasses import replace

    from mubot.physics import Fluid

    robot = load_robot("mubot-5").with_joints(stops="compliant", damping=1e-4, stiffness=0.01)
    return robot, replace(Fluid(), form_drag=True)


def test_every_optional_term_on_converges_at_the_default_step():
    """Compliant stops, a joint spring and damper, and form drag, on the fastest sine of the
    modelling table (15 V, 8.75 Hz, 1.31 rad): −7.4 % at 2 ms before the step was split inside
    compliant stops and their entries, exits and torque kinks located; measured −0.011 %."""
    robot, fluid = _compliant_all_on()
    v = []
    for dt in (0.002, 0.0005):
        rec = simulate(robot, sine(15.0, 8.75, 1.31), SimConfig(duration=11.0, dt=dt), fluid=fluid, record="minimal")
        v.append(float(rec.metrics(window=(8.0, 11.0))["mean_forward_speed_m_s"][0]))
    assert abs(v[0] - v[1]) / v[1] < 1e-3


def test_compliant_stop_damping_ratio_is_the_one_the_docs_quote():
    """ζ = c √g / (2 √k) with g = D M⁻¹ Dᵀ of each joint of mubot-5's free chain, from the NumPy
    dynamics (not the kernel): docs/physics.md and robot/model.py quote 1.4–1.6 (overdamped),
    and 0.67 for one segment against a fixed base (g = 1 / its yaw inertia about the joint)."""
    from mubot.physics import Fluid
    from mubot.physics.dynamics import mass_matrix
    from mubot.physics.model import model_for

    robot = load_robot("mubot-5").with_joints(stops="compliant")
    model, _ = model_for(robot, Fluid())
    Mi = np.linalg.inv(mass_matrix(model, np.zeros(robot.n_segments + 2)))
    joint = robot.joints[0]
    k, c = joint.stop_stiffness, joint.stop_damping
    zetas = []
    for j in range(robot.n_segments - 1):
        D = np.zeros(robot.n_segments + 2)
        D[2 + j], D[3 + j] = -1.0, 1.0
        zetas.append(c * np.sqrt(D @ Mi @ D / k) / 2.0)
    assert 1.4 <= min(zetas) and max(zetas) <= 1.65
    fixed_base = c / (2.0 * np.sqrt(k * model.mww[-1]))  # the tail segment about its cranial joint
    assert abs(fixed_base - 0.67) < 0.01
    text = (Path(__file__).parents[1] / "docs" / "physics.md").read_text(encoding="utf-8")
    assert "is 1.4–1.6 on mubot-5" in text and "0.67 for one segment" in text
