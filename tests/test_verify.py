"""Verification of answers (mubot verify, final.json's verification block) and the robust
objective ([evaluation] starts, aggregate, ramp_s): issue 22.

tests/data/wave-trial1-seed41.toml is the learned CPG of ``mubot train wave-trial1 --seed 41`` (on
mubot-5): from rest and switched on at once, it drives the body into one of two coexisting
periodic gaits (0.367 and 0.288 m/s over 11 s), and which one depended on the time step until the
integrator located the commands' clip crossings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mubot.cli.main import main
from mubot.cpg import Start, cpg_controller_from_spec, cpg_rollout, load_cpg, soft_start
from mubot.physics.fluid import Fluid
from mubot.rewards import reward_from_spec
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.evaluation import Perturbation, VerificationSettings, perturbed_starts
from mubot.train.loop import evaluate, n_cpg_states
from mubot.train.verify import SPEED_FLOOR, Problem, verify

SEED41 = Path(__file__).parent / "data" / "wave-trial1-seed41.toml"


def _speed(cpg, robot, duration: float, dt: float, ramp: float = 0.0) -> float:
    """The CPG file simulated directly (not through verify): speed over the final 3 s."""
    ctrl, _ = cpg_controller_from_spec(cpg, 4, ramp_s=ramp)
    rec = simulate(load_robot(robot), ctrl, SimConfig(duration=duration, dt=dt, record_rate=10.0), record="minimal")
    return float(rec.metrics((duration - 3.0, duration))["mean_forward_speed_m_s"][0])


def _verify_json(capsys, *argv: str) -> dict:
    """mubot verify's JSON object, with what it wrote on stderr under "stderr"."""
    capsys.readouterr()
    assert main(["verify", *argv, "--json"]) == 0
    out = capsys.readouterr()
    return {**json.loads(out.out), "stderr": out.err}


def test_seed41_gait_is_verified_against_a_direct_resimulation(capsys):
    """The verify numbers are the CPG file simulated at dt, dt/2, dt/4 bit for bit, and the flag is
    the 1 % rule applied to them: whatever the integrator does with this gait (today's 2 ms step
    landed in the other periodic gait before the clip crossings were located: flagged), verify
    says what a direct re-simulation says."""
    cpg, robot = str(SEED41), "mubot-5"
    out = _verify_json(capsys, cpg, "--robot", robot, "--duration", "4", "--starts", "0")
    assert out["dt_s"] == [0.002, 0.001, 0.0005]
    direct = [_speed(cpg, robot, 4.0, dt) for dt in out["dt_s"]]
    assert out["speeds_m_s"] == direct
    assert out["rewards"] == pytest.approx([10.0 * v for v in direct], rel=1e-12)  # 0.01 × v̄ in mm/s
    change = abs(direct[0] - direct[2]) / max(abs(direct[2]), SPEED_FLOOR)
    assert out["dt_change"] == pytest.approx(change, rel=1e-12)
    assert out["dt_sensitive"] is (change > 0.01)
    assert out["start_speeds_m_s"] == [] and out["start_sensitive"] is False
    # the soft start keeps the clipped spike from choosing the basin: one gait at every step
    soft = _verify_json(capsys, cpg, "--robot", robot, "--duration", "4", "--starts", "0", "--ramp", "0.5")
    assert soft["speeds_m_s"] == [_speed(cpg, robot, 4.0, dt, ramp=0.5) for dt in soft["dt_s"]]
    assert soft["dt_sensitive"] is False and soft["dt_change"] < 1e-3


def test_a_gait_on_a_basin_boundary_is_flagged_and_a_converged_one_is_not(capsys):
    """A wave CPG whose gait sits on a basin boundary (its speed from 8 perturbed starts spans
    0.29-0.37 m/s): the step's error is enough to change the gait, and verify flags it with the
    numbers on stderr; the converged seed-41 gait moves by less than 1e-3 and is not flagged. (A
    coarse step alone no longer shows: the time loop splits the step while the CPG is stiff, and
    at 20 ms the wave preset's speed moves by 3e-5.)"""
    cpg = str(SEED41.parent / "wave-basin-boundary.toml")
    flagged = _verify_json(capsys, cpg, "--starts", "0")
    v = [_speed(cpg, "mubot-5", 11.0, dt) for dt in (0.002, 0.001, 0.0005)]
    assert flagged["speeds_m_s"] == v
    assert flagged["dt_change"] > 0.02 and flagged["dt_sensitive"] is True
    assert f"dt_sensitive: {v[0]:.4g} m/s at dt = 0.002 s, {v[2]:.4g} at dt/4" in flagged["stderr"]
    fine = _verify_json(capsys, str(SEED41), "--starts", "0")
    assert fine["dt_change"] < 1e-3 and fine["dt_sensitive"] is False
    assert fine["stderr"] == ""


def _short_problem(ramp: float = 0.0) -> Problem:
    """The wave CPG on mubot-5 for 1 s, scored over the whole second: the start-up matters."""
    reward = reward_from_spec({"terms": [{"type": "forward_velocity", "weight": 0.01, "window": [0.0, 1.0]}]})
    spec = load_cpg("wave").resized(4)
    return Problem(load_robot("mubot-5"), spec.space, SimConfig(duration=1.0, dt=2e-3, record_rate=10.0), "in-loop", 20.0,
                   Fluid(), reward, ramp)


def test_perturbed_starts_are_simulated_as_drawn_and_flagged():
    pb = _short_problem()
    x = pb.space.defaults()
    settings = VerificationSettings(starts=3, perturbation=Perturbation(state=0.05, pose_rad=0.1, seed=5))
    block = verify(pb, x, settings)
    # the starts, simulated directly: CPG states moved, joints bent inside 90 % of their range
    nz = n_cpg_states(resolve(apply_overrides(load_train_config("wave-trial1"), [])))
    dz, pose = perturbed_starts(pb.robot, nz, 4, settings.perturbation)
    assert np.all(dz[0] == 0) and np.all(pose[0] == 0) and np.all(pose[1:, :3] == 0)
    assert np.all(np.abs(pose[1:, 3:]) <= 0.9 * pb.robot.joints[0].upper) and np.any(pose[1:, 3:] != 0)
    roll = cpg_rollout(pb.robot, pb.space, np.repeat(x[None], 3, axis=0), pb.sim, record="minimal",
                       start=Start(0.0, dz[1:], pose[1:]))
    v = roll.recording.metrics((0.0, 1.0))["mean_forward_speed_m_s"]
    assert block["start_speeds_m_s"] == [float(s) for s in v]
    change = float(np.max(np.abs(v - block["speeds_m_s"][0])) / max(abs(block["speeds_m_s"][0]), SPEED_FLOOR))
    assert block["start_change"] == pytest.approx(change, rel=1e-12)
    assert block["start_sensitive"] is (change > 0.01) is True  # over the first second, the start shows
    assert block["start_spread_m_s"] == pytest.approx(np.ptp(np.r_[block["speeds_m_s"][0], v]), rel=1e-12)


def _wave_cfg(*sets: str):
    return resolve(apply_overrides(load_train_config("wave-trial1"),
                                   ["sim.duration_s=1.0", 'reward={terms = [{type = "forward_velocity", weight = 0.01}]}',
                                    *sets]))


@pytest.mark.parametrize("how", ["mean", "min"])
def test_the_robust_objective_aggregates_the_starts(how):
    cfg = _wave_cfg("evaluation.starts=3", f'evaluation.aggregate="{how}"', "evaluation.ramp_s=0.0",
                    "evaluation.pose_perturbation_rad=0.1")
    X = np.vstack([cfg.space.defaults(), cfg.space.defaults() * 1.05])
    ev = evaluate(cfg, X)
    dz, pose = perturbed_starts(cfg.robot, n_cpg_states(cfg), 3, cfg.evaluation.perturbation)
    for i in range(2):
        roll = cpg_rollout(cfg.robot, cfg.space, np.repeat(X[i:i + 1], 3, axis=0), cfg.sim, record="minimal",
                           start=Start(0.0, dz, pose))
        r = cfg.reward(roll.recording)
        assert len(set(r.tolist())) == 3  # three different starts
        assert ev.rewards[i] == (r.mean() if how == "mean" else r.min())
        v = roll.recording.metrics(None)["mean_forward_speed_m_s"]
        assert ev.metrics["mean_forward_speed_m_s"][i] == pytest.approx(v.mean() if how == "mean" else v[np.argmin(r)],
                                                                        rel=1e-12)
    # one start and no ramp is the plain rollout from rest
    plain = _wave_cfg("evaluation.starts=1", "evaluation.ramp_s=0.0")
    assert "evaluation" not in plain.table
    ref = cfg.reward(cpg_rollout(cfg.robot, cfg.space, X, cfg.sim, record="minimal").recording)
    np.testing.assert_array_equal(evaluate(plain, X).rewards, ref)


def test_soft_start_scales_the_command_smoothly():
    """The in-loop command is r(t) times the un-ramped one (the network does not feel the ramp:
    no feedback in the wave CPG), r = 6s⁵ − 15s⁴ + 10s³ rises from 0 to 1 with zero slope
    and curvature at both ends (C²: RK4 keeps its order), and the 55 V start-up spike of the
    seed-41 gait stays at the 15 V clip."""
    ctrl0, _ = cpg_controller_from_spec(SEED41, 4)
    ctrl1, _ = cpg_controller_from_spec(SEED41, 4, ramp_s=0.5)
    cfg = SimConfig(duration=1.0, dt=5e-4, record_rate=1000.0)
    rec0 = simulate("mubot-5", ctrl0, cfg)
    rec1 = simulate("mubot-5", ctrl1, cfg)
    # to the integrator's accuracy (the body's stop events cut the two runs' steps at other times)
    np.testing.assert_allclose(rec1.command[0], soft_start(rec1.t, 0.5)[:, None] * rec0.command[0], rtol=0, atol=0.01)
    assert np.abs(rec0.command[0]).max() > 50.0 and np.abs(rec1.command[0]).max() < 15.1
    s = np.array([0.0, 1e-4, 0.5 - 1e-4, 0.5, 0.25])
    r = soft_start(s, 0.5)
    assert r[0] == 0.0 and r[3] == 1.0 and r[4] == 0.5
    assert r[1] < 1e-10 and 1.0 - r[2] < 1e-10  # ~s³ at both ends: slope and curvature vanish
    np.testing.assert_array_equal(soft_start(s, 0.0), 1.0)


@pytest.mark.parametrize("argv, message", [
    (["verify", "nowhere.toml"], "nowhere.toml"),
    (["verify", "wave", "--starts", "-1"], "--starts"),
    (["verify", "wave", "--which", "best"], "--which"),
    (["verify", "wave", "--dt", "0.0"], "--dt"),
    (["verify", "wave", "--dt", "0.03"], "--dt: the speeds are recorded every 0.1 s"),
    (["verify", "wave", "--duration", "0"], "--duration"),
    (["verify", "wave", "--ramp", "-1"], "--ramp"),
    (["train", "wave-trial1", "--set", 'evaluation.aggregate="max"'], "evaluation.aggregate"),
    (["train", "wave-trial1", "--set", "evaluation.starts=0"], "evaluation.starts"),
    (["train", "wave-trial1", "--set", "evaluation.ramp=1"], "evaluation"),
    (["train", "wave-trial1", "--set", "verification.tolerance=0"], "verification.tolerance"),
    (["train", "wave-trial1", "--set", "verification.fallback=-1"], "verification.fallback"),
    (["simulate", "--sine", "1,1,1", "--ramp", "0.5"], "--ramp"),
])
def test_bad_input_is_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_run_directory_flags_are_refused_for_a_run(tmp_path, capsys):
    (tmp_path / "config.toml").write_text("")
    assert main(["verify", str(tmp_path), "--robot", "mubot-5"]) == 2
    assert "--robot" in capsys.readouterr().err


def test_verify_of_a_run_directory_is_final_json_block(tmp_path, capsys):
    """`mubot verify RUN_DIR` recomputes the block the training wrote into final.json, with the
    run's own step, reward, soft start and [verification] settings."""
    d = tmp_path / "run"
    assert main(["train", "wave-trial1", "--out", str(d), "--quiet", "--json", "--episodes", "1", "--set", "optimizer.rollouts=3",
                 "--set", "sim.duration_s=1.0", "--set", 'reward={terms = [{type = "forward_velocity", weight = 0.01}]}',
                 "--set", "verification.starts=2", "--set", "evaluation.starts=1"]) == 0
    block = json.loads((d / "final.json").read_text())["verification"]
    assert block["starts"] == 2 and block["ramp_s"] == 0.5 and len(block["start_speeds_m_s"]) == 2
    out = _verify_json(capsys, str(d))
    assert {k: out[k] for k in block} == block
    assert _verify_json(capsys, str(d), "--starts", "0")["start_speeds_m_s"] == []
