"""Matsuoka CPGs: against SciPy's DOP853, Matsuoka's analysis, exact scaling laws, the thesis's
presets, and the two ways of driving the robot."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mubot.cpg import (
    MatsuokaNetwork,
    OriginalNetwork,
    SymmetricStateWarning,
    analyze,
    cpg_rollout,
    integrate,
    load_cpg,
)
from mubot.errors import ConfigError
from mubot.robot import load_robot
from mubot.sim import SimConfig


def _rhs(net: MatsuokaNetwork):
    n = net.n

    def f(t, z):
        x, xa = z[:n], z[n:]
        y = np.maximum(x, 0.0)
        dx = (-x - net.C @ y + net.s - net.b * xa) / net.tau1
        dxa = (-xa + y) / net.tau2
        return np.concatenate([dx, dxa])

    return f


def _networks():
    m22 = load_cpg("thesis-table-2-2").network
    m41 = load_cpg("thesis-table-4-1").network
    return {
        "original table 2-1": load_cpg("thesis-table-2-1").network,
        "original 2-neuron": OriginalNetwork(a=np.array([[0, 2.3], [2.3, 0]]), b=2.5, tau=2.0, tau_x=1.0,
                                             s=np.ones(2), x0=np.array([0.5, 0.0]), xa0=np.zeros(2)),
        "modular thesis coupling": m22,
        "modular antisymmetric": replace(m22, coupling="antisymmetric"),
        "modular 4-1 antisymmetric": replace(m41, coupling="antisymmetric", w=0.3),
    }


@pytest.mark.parametrize("name", list(_networks()))
def test_rk4_matches_dop853(name):
    net = _networks()[name]
    g = net.to_matsuoka()
    T = 2.0
    # steps are cut at the kinks of max(0, x), where RK4 would drop to second order
    traj = integrate(net, T, dt=1e-4, record_rate=100.0)
    # max_step capped: max(0, x) has kinks DOP853's error control alone would step over
    sol = solve_ivp(_rhs(g), (0, T), g.z0(), method="DOP853", rtol=1e-10, atol=1e-12, max_step=1e-3,
                    t_eval=traj.t, dense_output=False)
    assert sol.success
    assert np.abs(traj.z[0]).max() > 0.1
    np.testing.assert_allclose(traj.z[0], sol.y.T, rtol=0, atol=1e-6)


def _two_neuron(a: float, b: float = 2.5, tau: float = 1.0, T: float = 2.0) -> OriginalNetwork:
    return OriginalNetwork(a=np.array([[0, a], [a, 0]]), b=b, tau=T, tau_x=tau, s=np.ones(2),
                           x0=np.array([0.5, 0.0]), xa0=np.zeros(2))


def test_two_neuron_oscillation_region_and_frequency():
    """Matsuoka (1985): sustained oscillation iff 1 + τ/T < a < 1 + b; frequency estimate
    ω = (1/T) √(((τ + T) b − τ a) / (τ a)), good at τ = 1, T = 2, a = 2.3, b = 2.5 (0.1198 Hz)."""
    tau, T, b = 1.0, 2.0, 2.5
    lo, hi = 1 + tau / T, 1 + b
    for a, expect in [(lo - 0.2, False), (lo + 0.2, True), (2.3, True), (hi - 0.2, True), (hi + 0.3, False)]:
        traj = integrate(_two_neuron(a, b, tau, T), 200.0, dt=1e-2, record_rate=20.0)
        late = traj.x[0, traj.t > 150.0]
        swing = late.max(axis=0) - late.min(axis=0)
        assert (swing.min() > 1e-2) == expect, (a, swing)
    traj = integrate(_two_neuron(2.3), 300.0, dt=5e-3, record_rate=50.0)
    y = traj.y[0]
    stats = analyze(traj.t, y[:, :1] - y[:, 1:], transient=100.0)
    w = (1 / T) * math.sqrt(((tau + T) * b - tau * 2.3) / (tau * 2.3))
    assert w / (2 * math.pi) == pytest.approx(0.1198, abs=3e-4)
    assert stats.frequency_hz == pytest.approx(w / (2 * math.pi), rel=0.03)


def test_time_constants_scale_the_frequency_exactly():
    net = load_cpg("thesis-table-2-2").network
    k = 3.0
    slow = replace(net, tau1=0.02 * k, tau2=0.06 * k)
    a = integrate(net, 2.0, dt=1e-4, record_rate=500.0)
    b = integrate(slow, 2.0 * k, dt=1e-4 * k, record_rate=500.0 / k)
    np.testing.assert_allclose(b.z, a.z, rtol=1e-11, atol=1e-12)  # same trajectory, k times slower
    fa = analyze(a.t, a.module_outputs()[0], transient=0.5).frequency_hz
    fb = analyze(b.t, b.module_outputs()[0], transient=0.5 * k).frequency_hz
    assert fa / fb == pytest.approx(k, rel=1e-9)
    assert fa > 1.0


def test_scaled_inputs_scale_every_state():
    net = load_cpg("thesis-table-2-2").network
    k = 2.5
    big = replace(net, u=25.0 * k, x0=net.x0 * k, xa0=net.xa0 * k)
    a = integrate(net, 1.0, dt=1e-4, record_rate=100.0)
    b = integrate(big, 1.0, dt=1e-4, record_rate=100.0)
    np.testing.assert_allclose(b.z, k * a.z, rtol=1e-10, atol=1e-10)  # kinks located by bisection


def test_batched_equals_one_by_one():
    space = load_cpg("thesis-table-4-1").space
    rng = np.random.default_rng(1)
    V = space.defaults() * rng.uniform(0.8, 1.2, size=(4, space.dim))
    nets = [space.network(v) for v in V]
    batch = integrate(nets, 1.0, dt=1e-3, record_rate=100.0)
    for i, n in enumerate(nets):
        assert np.array_equal(integrate(n, 1.0, dt=1e-3, record_rate=100.0).z[0], batch.z[i])
    roll = cpg_rollout("mubot-5", space, V, SimConfig(duration=1.0))
    one = cpg_rollout("mubot-5", space, V[2:3], SimConfig(duration=1.0))
    assert np.array_equal(roll.recording.q[2], one.recording.q[0])


def test_symmetric_initial_state_is_perturbed_with_a_warning():
    net = load_cpg("thesis-table-2-2").network
    sym = replace(net, x0=np.array([1.0, 1.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0]), xa0=np.array([0.2, 0.2] + [0.0] * 6))
    with pytest.warns(SymmetricStateWarning, match="module 1 starts with identical neurons"):
        traj = integrate(sym, 2.0, dt=1e-4, record_rate=200.0)
    assert analyze(traj.t, traj.module_outputs()[0], 1.0).amplitudes[0] > 1.0
    # unperturbed, under the thesis coupling (both neurons get the same input), it never starts
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SymmetricStateWarning)
        general = sym.to_matsuoka()
    general = replace(general, x0=sym.x0.astype(float))
    traj = integrate(general, 2.0, dt=1e-4, record_rate=200.0)
    yout = traj.y[0][:, 0] - traj.y[0][:, 1]
    assert np.abs(yout).max() == 0.0


def test_in_loop_and_precomputed_drive_the_robot():
    space = load_cpg("thesis-table-4-1").space
    v = space.defaults()[None]
    cfg = SimConfig(duration=3.0, record_rate=100.0)
    inloop = cpg_rollout("mubot-5", space, v, cfg, mode="in-loop")
    pre = cpg_rollout("mubot-5", space, v, cfg, mode="precomputed")
    alone = integrate(space.network(v[0]), 3.0, dt=1e-3, record_rate=100.0)
    # precomputed: the applied voltages are the network's outputs at 20 Hz, held
    V = np.clip(alone.voltage[0], -15, 15)
    idx = (np.arange(pre.recording.t.size) // 5).clip(max=59) * 5
    np.testing.assert_allclose(pre.recording.voltage[0], V[idx], atol=1e-12)
    # in the loop (no feedback) the network is the same ODE at the physics step: without joint
    # stops (no steps cut at impacts) its outputs equal it integrated alone at that step
    same_step = integrate(space.network(v[0]), 3.0, dt=cfg.dt, record_rate=100.0)
    free = cpg_rollout(load_robot("mubot-5").with_joints(stops="none"), space, v, cfg, mode="in-loop")
    np.testing.assert_allclose(free.cpg_voltage[0], same_step.voltage[0], rtol=0, atol=1e-12)
    # with the stops, the steps cut at impacts integrate it on RK4's continuous extension
    np.testing.assert_allclose(inloop.cpg_voltage[0], same_step.voltage[0], rtol=0, atol=0.02 * np.abs(V).max())
    np.testing.assert_allclose(np.clip(inloop.cpg_voltage[0], -15, 15), inloop.recording.voltage[0], atol=1e-12)
    for r in (inloop, pre):
        assert not r.recording.diverged.any()
        assert np.abs(r.recording.joint_angles).max() > 0.05


def test_known_sinusoids_give_known_statistics():
    t = np.arange(0, 5, 1e-3)
    lag = 0.7
    y = np.stack([2.0 * np.sin(2 * np.pi * 3.0 * t - k * lag) + 1.0 for k in range(4)], axis=1)
    s = analyze(t, y, transient=1.0)
    assert s.frequency_hz == pytest.approx(3.0, rel=1e-4)
    np.testing.assert_allclose(s.amplitudes, 2.0, rtol=1e-4)
    np.testing.assert_allclose(s.phase_lags_rad, lag, atol=1e-3)
    np.testing.assert_allclose(s.phase_lags_fraction, lag / (2 * np.pi), atol=2e-4)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda n: replace(n, tau1=0.0), "cpg.tau1: must be > 0"),
        (lambda n: replace(n, tau2=-0.1), "cpg.tau2: must be > 0"),
        (lambda n: replace(n, w=-0.1), "cpg.w: must be >= 0"),
        (lambda n: replace(n, a=np.array([2.7, 2.7])), "cpg.a: expected 1 or 4 values, got 2"),
        (lambda n: replace(n, x0=np.zeros(3)), "cpg.initial.x: expected 1 or 8 values, got 3"),
        (lambda n: replace(n, coupling="ring"), "cpg.coupling: expected one of thesis, antisymmetric"),
        (lambda n: replace(n, feedback_from=9), "cpg.feedback_from"),
    ],
)
def test_invalid_networks_are_refused(make, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make(load_cpg("thesis-table-2-2").network)


def test_invalid_original_network_and_vectors():
    with pytest.raises(ConfigError, match="no excitatory connections"):
        OriginalNetwork(a=np.array([[0, -1.0], [1.0, 0]]), b=1, tau=1, s=np.ones(2), x0=np.ones(2), xa0=np.zeros(2))
    space = load_cpg("thesis-table-4-1").space
    with pytest.raises(ConfigError, match=r"expected 6 values \(b, tau1, tau2, a, w, u\)"):
        space.check(np.ones(5))
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        load_cpg("nope")


def test_per_module_layout_maps_each_module():
    spec = load_cpg("thesis-table-4-1")
    from mubot.cpg import ParameterSpace

    space = ParameterSpace(spec.network, "per-module", spec.space.bounds)
    assert space.dim == 24 and space.names[:5] == ["b_1", "b_2", "b_3", "b_4", "tau1_1"]
    v = space.defaults().copy()
    v[space.names.index("u_3")] = 20.0
    net = space.network(v)
    np.testing.assert_array_equal(net.u, [12.0, 12.0, 20.0, 12.0])
    traj = integrate(net, 2.0, dt=1e-4, record_rate=500.0)
    amps = analyze(traj.t, traj.module_outputs()[0], 1.0).amplitudes
    assert amps[2] > 1.3 * amps[0]  # the third module's larger input, alone


def test_cli_cpg_json_and_plot(tmp_path, capsys):
    from mubot.cli.main import main

    png = tmp_path / "cpg.png"
    assert main(["cpg", "--preset", "thesis-table-2-2", "--duration", "2", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frequency_hz"] == pytest.approx(4.2, rel=0.05)
    assert len(out["amplitudes"]) == 4 and len(out["phase_lags_rad"]) == 3
    assert png.stat().st_size > 10_000
    assert main(["cpg", "--preset", "thesis-table-2-2", "--coupling", "ring"]) == 2
    assert "invalid choice: 'ring'" in capsys.readouterr().err


def test_joint_angle_feedback_closes_the_loop():
    """feedback_gain k feeds +k φ_k into neuron 1 and −k φ_k into neuron 2 of module k (F φ)."""
    from mubot.sim.controllers import matsuoka

    net = replace(load_cpg("thesis-table-4-1").network, feedback_gain=20.0)
    g = net.to_matsuoka()
    z = np.random.default_rng(0).normal(size=2 * g.n)
    phi = np.array([0.1, -0.05, 0.02, 0.15])
    zd = np.zeros_like(z)
    matsuoka.derivative(g.controller_row(), z, phi, zd)
    x, xa = z[: g.n], z[g.n :]
    y = np.maximum(x, 0)
    ref = (-x - g.C @ y + g.s + g.F @ phi - g.b * xa) / g.tau1
    np.testing.assert_allclose(zd[: g.n], ref, rtol=1e-12)
    assert g.F[0, 0] == 20.0 and g.F[1, 0] == -20.0
    space = replace(load_cpg("thesis-table-4-1").space, base=net)
    open_loop = cpg_rollout("mubot-5", load_cpg("thesis-table-4-1").space, space.defaults()[None], SimConfig(duration=2.0))
    closed = cpg_rollout("mubot-5", space, space.defaults()[None], SimConfig(duration=2.0))
    assert np.abs(closed.cpg_voltage[0] - open_loop.cpg_voltage[0]).max() > 0.5
