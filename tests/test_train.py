"""Training: run directory, reproducibility, resume and Ctrl-C, divergences, the CLI."""

from __future__ import annotations

from dataclasses import replace
import json
import tomllib

import numpy as np
import pytest

from mubot.cli.main import main
from mubot.errors import ConfigError
from mubot.rewards import REWARD_PRESETS, Reward, RewardTerm, reward_from_spec
from mubot.sim import SimConfig, sine, simulate
from mubot.sim.io import read_voltages_csv
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.loop import train

from .conftest import interrupt_at_episode

SMALL = ["episodes=4", "optimizer.rollouts=4", "sim.duration_s=2.0",
         'reward={terms = [{type = "forward_velocity", weight = 0.01, window = [1.0, 2.0]}]}']


def _cfg(*extra: str):
    return resolve(apply_overrides(load_train_config("thesis-trial1"), SMALL + list(extra)))


FILES = ("config.toml", "metrics.csv", "checkpoint.json", "best.json", "voltages.csv", "final.json", "meta.json",
         "cpg_learned.toml", "train.log", "cpg_best.toml", "robot.toml", "joint_angles.csv")
SAME = ("config.toml", "metrics.csv", "checkpoint.json", "best.json", "voltages.csv", "final.json", "cpg_learned.toml")


def test_run_directory_is_complete_and_reruns_identically(tmp_path):
    cfg = _cfg()
    s = train(cfg, tmp_path / "a")
    d = tmp_path / "a"
    for f in FILES:
        assert (d / f).is_file(), f
    rows = (d / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 and rows[0].startswith("episode,reward_mean,reward_std,reward_min,reward_max")
    assert "mu_tau1" in rows[0] and "sigma_u" in rows[0] and "time" not in rows[0]
    V, rate = read_voltages_csv(d / "voltages.csv", 4)
    assert rate == pytest.approx(20.0) and V.shape == (40, 4) and np.abs(V).max() <= 15.0
    final = json.loads((d / "final.json").read_text())
    assert final["final"]["speed_m_s"] == pytest.approx(s["final_speed_m_s"])
    assert s["rollouts"] == 16 and s["run_dir"] == str(d)
    # the resolved config reruns the run from its directory alone, to the same bytes
    again = resolve(tomllib.loads((d / "config.toml").read_text()))
    train(again, tmp_path / "b")
    for f in SAME:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    # and the learned CPG file drives the simulator
    from mubot.cpg import cpg_controller_from_spec

    ctrl, spec = cpg_controller_from_spec(d / "cpg_learned.toml", 4)
    assert spec.network.u == pytest.approx(final["final"]["parameters"]["u"])


def test_resume_after_ctrl_c_is_bit_identical(tmp_path):
    cfg = _cfg()
    train(cfg, tmp_path / "full")
    assert interrupt_at_episode(cfg, tmp_path / "cut").episodes_done == 2
    ck = json.loads((tmp_path / "cut" / "checkpoint.json").read_text())
    assert ck["episodes_done"] == 2
    assert "interrupted" in (tmp_path / "cut" / "train.log").read_text()
    assert main(["train", "--resume", str(tmp_path / "cut"), "--episodes", "4", "--json", "--quiet"]) == 0
    for f in SAME:
        assert (tmp_path / "full" / f).read_bytes() == (tmp_path / "cut" / f).read_bytes(), f


def test_resume_extends_a_finished_run(tmp_path):
    train(_cfg(), tmp_path / "short")
    assert main(["train", "--resume", str(tmp_path / "short"), "--episodes", "6", "--quiet", "--json"]) == 0
    long = _cfg("episodes=6")
    train(long, tmp_path / "long")
    for f in SAME:
        assert (tmp_path / "short" / f).read_bytes() == (tmp_path / "long" / f).read_bytes(), f


def test_diverging_rollouts_get_the_penalty_and_are_logged(tmp_path):
    # a 2 cm robot (tiny inertia, fast modes) at a 50 ms step: RK4 is unstable, every rollout diverges
    cfg = _cfg("sim.dt_s=0.05", "sim.record_rate_hz=20.0", "robot.body.length_m=0.02", "reward.divergence_penalty=-7.0")
    s = train(cfg, tmp_path / "d")
    m = np.genfromtxt(tmp_path / "d" / "metrics.csv", delimiter=",", names=True)
    assert np.all(m["diverged"] == 4) and np.all(m["reward_mean"] == -7.0)
    log = (tmp_path / "d" / "train.log").read_text().splitlines()
    assert len(log) == 16 and "diverged at t =" in log[0]
    assert s["episodes"] == 4


def test_reward_presets_and_units():
    rec = simulate("mubot-5", sine([10.0, 0.0], 3.0, 0.8), SimConfig(duration=11.0))
    m = rec.metrics((8.0, 11.0))
    r1 = REWARD_PRESETS["thesis-trial1"](rec)
    np.testing.assert_allclose(r1, 0.01 * 1000 * m["mean_forward_speed_m_s"])
    w = rec.metrics(None)
    r2 = REWARD_PRESETS["thesis-trial2"](rec)
    expect = (0.001 * 1000 * w["mean_forward_speed_m_s"][0]) / w["total_power_w"][0] - 3.0 * 1000 * abs(
        w["mean_lateral_speed_m_s"][0]) + 5.0 * rec.q[0, -1, 0]
    assert r2[0] == pytest.approx(expect)
    assert r2[1] == pytest.approx(5.0 * rec.q[1, -1, 0])  # no power: the ratio term is 0, not NaN
    custom = reward_from_spec({"terms": [{"type": "power_per_actuator", "weight": -1.0}]})
    assert custom(rec)[0] == pytest.approx(-w["mean_power_per_actuator_w"][0])
    with pytest.raises(ConfigError, match="reward.terms.type: expected one of forward_velocity"):
        reward_from_spec({"terms": [{"type": "speed"}]})
    with pytest.raises(ConfigError, match=r"\[8.0, 11.0\] does not fit in the 5 s rollout"):
        Reward((RewardTerm("forward_velocity", 1.0, (8.0, 11.0)),)).check_duration(5.0)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "nope"], "config: unknown preset 'nope'; presets: codesign-trial1, fast, fast-trial2, thesis-trial1, thesis-trial1-bo, thesis-trial1-cmaes, thesis-trial1-in-loop, thesis-trial1-pgpe,"),
        (["train", "--set", "optimizer.alpha=1"], "optimizer.alpha: unknown key"),
        (["train", "--set", "episodes=0"], "episodes: must be >= 1"),
        (["train", "--set", "optimizer.baseline=zero"], "optimizer.baseline: expected one of"),
        (["train", "--set", "layout=per-modul"], "cpg.search.layout: expected one of shared, per-module"),
        (["train", "--set", "cpg_bounds.tau=[0.01, 0.1]"], "cpg.bounds.tau: unknown key; allowed keys: b, tau1"),
        (["train", "--set", "cpg_bounds=3"], "cpg_bounds: expected a table of [lower, upper] pairs, got 3"),
        (["train", "--resume", "/nonexistent/run"], "run directory '/nonexistent/run' not found"),
        (["train", "--set", "sim.duration_s=5", "--set", 'reward={terms = [{type = "forward_velocity", window = [8.0, 11.0]}]}'],
         "[8.0, 11.0] does not fit in the 5 s rollout"),
    ],
)
def test_train_bad_input(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_train_cli_json_and_refuses_a_used_directory(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["train", "--out", str(out), "--json", "--quiet"] + [x for s in SMALL for x in ("--set", s)]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    for k in ("episodes", "rollouts", "wall_time_s", "initial_speed_m_s", "final_speed_m_s", "best_speed_m_s",
              "final_power_per_actuator_w", "final_lateral_speed_m_s", "run_dir"):
        assert k in s
    assert main(argv) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    # a corrupt checkpoint is reported, not a traceback
    (out / "checkpoint.json").write_text("{not json")
    assert main(["train", "--resume", str(out)]) == 2
    assert "checkpoint.json: corrupt JSON" in capsys.readouterr().err


def test_per_module_layout_trains(tmp_path):
    cfg = _cfg("layout=per-module", "episodes=2")
    assert cfg.space.dim == 24
    s = train(cfg, tmp_path / "pm")
    params = json.loads((tmp_path / "pm" / "final.json").read_text())["final"]["parameters"]
    assert set(params) == set(cfg.space.names)
    assert s["episodes"] == 2


def test_cpg_bounds_override_the_cpgs_box_and_keep_the_rest():
    wave = resolve(load_train_config("wave-trial1"))
    bo = resolve(load_train_config("wave-trial1-bo"))  # [cpg_bounds] amplitude = [1.0, 45.0], tau1 = [0.0025, 0.2]
    i, k = bo.space.names.index("amplitude"), bo.space.names.index("tau1")
    assert (wave.space.upper()[i], bo.space.upper()[i], bo.space.lower()[i]) == (15.0, 45.0, 1.0)
    assert (wave.space.lower()[k], bo.space.lower()[k], bo.space.upper()[k]) == (0.005, 0.0025, 0.2)
    rest = [j for j in range(bo.space.dim) if j not in (i, k)]
    assert np.array_equal(wave.space.lower()[rest], bo.space.lower()[rest]) and np.array_equal(wave.space.upper()[rest], bo.space.upper()[rest])
    # the resolved config.toml carries the box in its [cpg] table: a run reruns from its directory
    again = resolve(tomllib.loads(bo.to_toml()))
    assert np.array_equal(again.space.upper(), bo.space.upper())


def test_pgpe_presets_share_one_optimizer_and_the_thesis_budgets():
    t1, t2 = resolve(load_train_config("thesis-trial1-pgpe")), resolve(load_train_config("thesis-trial2-pgpe"))
    th1, th2 = resolve(load_train_config("thesis-trial1")), resolve(load_train_config("thesis-trial2"))
    # trial 2 starts from trial 1's best gait with a smaller initial sigma: its optimizer is otherwise trial 1's
    assert replace(t2.optimizer, sigma_init=t1.optimizer.sigma_init) == t1.optimizer
    assert t1.optimizer.space == "log" and t1.optimizer.fitness_shaping == "utility"
    assert (t1.optimizer.sigma_init, t2.optimizer.sigma_init) == (0.2, 0.05)
    assert t1.episodes * t1.optimizer.popsize <= th1.episodes * th1.optimizer.popsize
    assert t2.episodes * t2.optimizer.popsize <= th2.episodes * th2.optimizer.popsize
    for a, b in ((t1, th1), (t2, th2)):  # the same problem as the thesis trial: only the optimizer (and trial 2's start) differ
        assert (a.sim, a.reward, a.robot.name) == (b.sim, b.reward, b.robot.name)
    assert t1.cpg.to_table() == th1.cpg.to_table()
    assert t2.cpg.name == "thesis-trial1-best"
    same = ("model", "modules", "coupling", "chain", "feedback_from", "gain_v", "initial", "bounds")
    assert {k: t2.cpg.to_table()[k] for k in same} == {k: th2.cpg.to_table()[k] for k in same}


def test_pgpe_preset_trains_and_resumes_bit_identically(tmp_path):
    cfg = resolve(apply_overrides(load_train_config("thesis-trial1-pgpe"), SMALL))
    train(cfg, tmp_path / "full")
    interrupt_at_episode(cfg, tmp_path / "cut")
    assert main(["train", "--resume", str(tmp_path / "cut"), "--episodes", "4", "--json", "--quiet"]) == 0
    for f in SAME:
        assert (tmp_path / "full" / f).read_bytes() == (tmp_path / "cut" / f).read_bytes(), f
    final = json.loads((tmp_path / "full" / "final.json").read_text())["final"]
    lo, hi = cfg.space.lower(), cfg.space.upper()
    p = np.array([final["parameters"][n] for n in cfg.space.names])
    assert np.all(p >= lo) and np.all(p <= hi)


def test_learned_cpg_files_of_a_wave_run_swim_the_learned_gait(tmp_path, capsys):
    """cpg_learned.toml is the whole CPG: the parameters the search holds fixed (the wave CPG's
    u) are written beside the learned ones, so simulating the file gives final.json's speed."""
    d = tmp_path / "w"
    assert main(["train", "wave-trial1", "--episodes", "2", "--set", "optimizer.rollouts=3", "--set", "sim.duration_s=4.0",
                 "--set", "evaluation.starts=1", "--out", str(d), "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    # the answer verified at the end: final.json's block, the summary's flags, the report's lines
    block = json.loads((d / "final.json").read_text())["verification"]
    assert block["dt_s"] == [0.002, 0.001, 0.0005] and len(block["start_speeds_m_s"]) == 8
    assert summary["dt_sensitive"] is block["dt_sensitive"] and summary["start_sensitive"] is block["start_sensitive"]
    assert summary["final_speed_dt4_m_s"] == block["speeds_m_s"][2]
    from mubot.report.run_report import make_report

    rep = make_report(d)["summary"]
    assert rep["dt_sensitive"] is block["dt_sensitive"] and rep["learned speed at dt/2, dt/4 (m/s)"] == block["speeds_m_s"][1:]
    assert tomllib.loads((d / "cpg_learned.toml").read_text())["parameters"]["u"] == 1.0
    assert main(["simulate", "--cpg", str(d / "cpg_learned.toml"), "--duration", "4", "--json"]) == 0
    speed = json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"]
    assert speed == pytest.approx(json.loads((d / "final.json").read_text())["final"]["speed_m_s"], rel=1e-12)
    # best.json's reward is cpg_best.toml re-simulated alone, bit for bit: the amplitude gains and
    # the phase-bias frequency of a network never depend on the rest of the episode's batch
    from mubot.cpg import cpg_controller_from_spec
    from mubot.robot import load_robot

    cfg = resolve(tomllib.loads((d / "config.toml").read_text()))
    best = json.loads((d / "best.json").read_text())
    assert cfg.evaluation.ramp_s == 0.5  # the preset's soft start: simulate takes it from config.toml beside the file
    ctrl, _ = cpg_controller_from_spec(d / "cpg_best.toml", 4, ramp_s=0.5)
    rec = simulate(load_robot(d / "robot.toml"), ctrl, cfg.sim, fluid=cfg.fluid, record="minimal")
    assert cfg.reward(rec)[0] == best["reward"] == best["evaluation"]["reward"]
    # the exported C does not ramp: its provenance says how the run's soft start went
    from mubot.export.sources import from_run

    assert any("soft start" in line and "0.5 s" in line for line in from_run(d).provenance)
