"""Batched rollouts: joint stops, determinism, divergence handling, the time step, metrics."""

from __future__ import annotations

import numpy as np
import pytest

from mubot.errors import ConfigError
from mubot.physics import Fluid, build_model
from mubot.physics import dynamics as D
from mubot.robot import list_presets, load_robot, robot_from_dict
from mubot.sim import DEFAULT_DT, SimConfig, schedule, simulate, sine


@pytest.mark.parametrize("name", list_presets())
def test_joint_stops_hold_under_random_full_voltage(name, rng):
    robot = load_robot(name)
    V = rng.choice([-15.0, 15.0], size=(6, 60, robot.n_joints))
    rec = simulate(robot, schedule(V, 20.0), SimConfig(duration=3.0))
    lim = robot.joints[0].upper
    assert not rec.diverged.any()
    for a in (rec.q, rec.qd, rec.voltage, rec.current, rec.energy):
        assert np.all(np.isfinite(a))
    # exact hard stops, checked at every physics step (max_abs_joint_angle) — well inside 1°
    assert rec.max_abs_joint_angle.max() <= lim + 1e-9
    assert rec.max_abs_joint_angle.max() >= lim - 1e-9  # and they are reached
    assert np.abs(rec.joint_angles).max() <= lim + 1e-9


def test_batch_equals_one_by_one_bit_for_bit(rng):
    robot = load_robot("mubot-5")
    V = rng.uniform(-15, 15, size=(5, 40, robot.n_joints))
    cfg = SimConfig(duration=2.0)
    batch = simulate(robot, schedule(V, 20.0), cfg)
    for b in range(5):
        one = simulate(robot, schedule(V[b], 20.0), cfg)
        assert np.array_equal(one.q[0], batch.q[b])
        assert np.array_equal(one.qd[0], batch.qd[b])
        assert np.array_equal(one.energy[0], batch.energy[b])
    again = simulate(robot, schedule(V, 20.0), SimConfig(duration=2.0, threads=1))
    assert np.array_equal(again.q, batch.q) and np.array_equal(again.current, batch.current)


def test_diverging_rollout_is_reported_and_contained(rng):
    robot = load_robot("mubot-5")
    n = robot.n_segments + 2
    q0 = np.zeros((2, n))
    qd0 = np.zeros((2, n))
    qd0[0, 2] = 5.0e3  # far past any physical rate
    V = np.zeros((2, 1, robot.n_joints))
    rec = simulate(robot, schedule(V), SimConfig(duration=0.5), initial=(q0, qd0))
    assert rec.diverged.tolist() == [True, False]
    assert rec.t_diverged[0] == pytest.approx(DEFAULT_DT) and np.isnan(rec.t_diverged[1])
    assert np.all(np.isfinite(rec.q)) and np.all(np.isfinite(rec.qd))
    solo = simulate(robot, schedule(V[1]), SimConfig(duration=0.5))
    assert np.array_equal(solo.q[0], rec.q[1])
    m = rec.metrics()
    assert m["diverged"].tolist() == [True, False]


def _numpy_rk4(p, q, qd, V, dt, n):
    for _ in range(n):
        def f(q_, qd_):
            return qd_, D.accelerations(p, q_, qd_, V)[0]

        k1 = f(q, qd)
        k2 = f(q + dt / 2 * k1[0], qd + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], qd + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], qd + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return q, qd


def test_time_loop_equals_reference_rk4():
    robot = load_robot("eel-tapered").with_joints(stops="none")
    fluid = Fluid()
    V = np.array([[8.0, -5.0, 3.0, 10.0, -12.0, 4.0, 0.5, -7.0]])
    rec = simulate(robot, schedule(V), SimConfig(duration=0.2, record_rate=5.0), fluid=fluid)
    p = build_model(robot, fluid)
    n = robot.n_segments + 2
    q, qd = _numpy_rk4(p, np.zeros(n), np.zeros(n), V[0], DEFAULT_DT, int(round(0.2 / DEFAULT_DT)))
    np.testing.assert_allclose(rec.q[0, -1], q, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(rec.qd[0, -1], qd, rtol=1e-9, atol=1e-12)


def test_zero_order_hold_of_voltage_commands():
    robot = load_robot("mubot-5")
    V = np.arange(40.0).reshape(10, 4) / 4.0 - 5.0
    rec = simulate(robot, schedule(V, 20.0), SimConfig(duration=0.5, record_rate=100.0))
    # command k holds over [k/20, (k+1)/20): records at 0, 0.01, ... see commands 0,0,0,0,0,1,...
    idx = np.minimum((rec.t * 20.0 + 1e-9).astype(int), 9)
    np.testing.assert_array_equal(rec.voltage[0], V[idx])


def test_default_step_is_converged():
    """The convergence criterion of docs/results.md: mean speed within 1 % of a 10× finer step."""
    robot = load_robot("mubot-5")
    ctrl = sine([10.0, 15.0, 6.0], [3.0, 2.0, 4.0], [0.8, 0.5, 1.0])
    coarse = simulate(robot, ctrl, SimConfig(duration=6.0), record="minimal").metrics((3.0, 6.0))
    fine = simulate(robot, ctrl, SimConfig(duration=6.0, dt=DEFAULT_DT / 10), record="minimal").metrics((3.0, 6.0))
    v0, v1 = coarse["mean_forward_speed_m_s"], fine["mean_forward_speed_m_s"]
    assert np.all(v1 > 0.05)
    assert np.abs(v0 / v1 - 1).max() < 0.01


def test_metrics_are_exact_window_means(rng):
    robot = load_robot("mubot-5")
    rec = simulate(robot, sine(10.0, 3.0, 0.8), SimConfig(duration=4.0, dt=1e-3, record_rate=1000.0))
    m = rec.metrics((1.0, 4.0))
    i0, i1 = 1000, 4000
    # mean velocity = displacement / time = time-average of the recorded velocity
    vx = np.trapezoid(rec.qd[0, i0 : i1 + 1, 0], rec.t[i0 : i1 + 1]) / 3.0
    # the trapezoid rule's error at the impacts (velocity jumps between records): the event-driven
    # reference (mubot.physics.reference) has 1.23e-4 on this window, and the simulator matches
    # its mean speed to 5e-8
    assert m["mean_forward_speed_m_s"][0] == pytest.approx(vx, rel=3e-4)
    assert m["body_lengths_per_s"][0] == pytest.approx(m["mean_forward_speed_m_s"][0] / 0.16, rel=1e-12)
    # mean Joule power from the integrated energy = average of I²R from the recorded currents
    pw = np.trapezoid(rec.power[0, i0 : i1 + 1].mean(axis=1), rec.t[i0 : i1 + 1]) / 3.0
    assert m["mean_power_per_actuator_w"][0] == pytest.approx(pw, rel=1e-3)
    assert m["max_joint_angle_rad"][0] <= robot.joints[0].upper + 1e-12
    cot = m["total_power_w"][0] / (robot.mass() * 9.81 * m["mean_forward_speed_m_s"][0])
    assert m["cost_of_transport"][0] == pytest.approx(cot)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: schedule(np.zeros((3, 4, 5, 6))), "voltages: expected shape"),
        (lambda: schedule(np.array([[1.0, np.nan, 0.0, 0.0]])), "voltages: non-finite value at index (0, 0, 1)"),
        (lambda: simulate("mubot-5", schedule(np.zeros((2, 3)))), "voltages: mubot-5 has 4 joints; the commands have 3 columns"),
        (lambda: simulate("mubot-9", schedule(np.zeros((2, 8)), 7.0)), "control_rate_hz: the control period 1/7 s"),
        (lambda: load_robot("mubot-7"), f"robot: unknown preset 'mubot-7'; presets: {', '.join(list_presets())} (or a .toml file)"),
        (lambda: robot_from_dict({"body": {"segments": 5, "length_m": -0.1}}), "body.length_m: must be > 0"),
        (lambda: robot_from_dict({"body": {"segments": 1}}), "body.segments: must be >= 2"),
        (lambda: robot_from_dict({"body": {"segmnts": 5}}), "body.segmnts: unknown key; allowed keys"),
        (lambda: robot_from_dict({"body": {}, "joints": {"range_deg": 120}}), "joints.range_deg: must be <= 90"),
        (lambda: SimConfig(duration=1.0, record_rate=333.0), "sim.record_rate_hz"),
        (lambda: SimConfig(duration=-1.0), "sim.duration_s: must be > 0"),
        (lambda: SimConfig(dt=float("nan")), "sim.dt_s: expected a finite number"),
        (lambda: sine(1.0, -2.0, 0.0), "sine frequency: must be >= 0 Hz"),
        (
            lambda: simulate("mubot-5", sine(1.0, 1.0, 0.0), initial=(np.r_[0, 0, 0, 0.5, 0, 0, 0], np.zeros(7))),
            "initial q: joint angles must lie inside the joint range",
        ),
        (lambda: simulate("mubot-5", sine(1.0, 1.0, 0.0), initial=(np.zeros(6), np.zeros(7))), "initial q: expected shape"),
        (lambda: Fluid(end_terms="tail"), "fluid.end_terms: expected one of segments, body, off"),
    ],
)
def test_bad_input_gets_a_clear_one_line_error(call, message):
    with pytest.raises(ConfigError) as exc:
        call()
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)
