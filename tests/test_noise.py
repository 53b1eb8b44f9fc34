"""``[evaluation] noise``: a training as a stand-in for a noisy robot. The optimiser (and the
reward columns) see the rewards plus N(0, σ²), σ = noise × noise_reference, per (seed, episode);
the answer is reported noise-free."""

from __future__ import annotations

import json

import numpy as np

from mubot.cli.main import main
from mubot.train.config import load_train_config, resolve
from mubot.train.loop import evaluate
from mubot.train.rundir import read_metrics

SETS = ["--set", "optimizer.rollouts=4", "--set", "sim.duration_s=4.0", "--episodes", "2", "--quiet"]


def test_noise_reaches_the_optimiser_only_and_the_answer_is_noise_free(tmp_path):
    noisy = ["--set", "evaluation.noise=0.1", "--set", "evaluation.noise_reference=2.0"]
    assert main(["train", "thesis-trial1", *SETS, "--out", str(tmp_path / "clean")]) == 0
    assert main(["train", "thesis-trial1", *SETS, *noisy, "--out", str(tmp_path / "noisy")]) == 0
    clean, dirty = read_metrics(tmp_path / "clean"), read_metrics(tmp_path / "noisy")
    # episode 1 asks the same 4 sets in both runs: the measured mean differs by the mean of the draws
    eps = 0.2 * np.random.default_rng([0, 1, 0x6E6F6973]).standard_normal(4)
    assert abs(dirty["reward_mean"][0] - clean["reward_mean"][0] - np.mean(eps)) < 1e-12
    assert dirty["mean_params_reward"][0] == clean["mean_params_reward"][0]  # the mean's rollout: simulated, noise-free
    assert dirty["speed_mean_m_s"][0] == clean["speed_mean_m_s"][0]
    assert not np.array_equal(dirty["mu_tau1"][1], clean["mu_tau1"][1])  # the optimiser was told the noisy rewards
    final = json.loads((tmp_path / "noisy" / "final.json").read_text())["final"]
    cfg = resolve(load_train_config(str(tmp_path / "noisy" / "config.toml")))
    assert cfg.evaluation.noise_sigma == 0.2
    ev = evaluate(cfg, np.array([[final["parameters"][n] for n in cfg.space.names]]))
    assert final["speed_m_s"] == float(ev.metrics["mean_forward_speed_m_s"][0])  # re-simulated without noise
    assert final["reward"] == float(ev.rewards[0])


def test_bad_noise_is_a_one_line_error(tmp_path, capsys):
    for value, message in (("-0.1", "evaluation.noise: must be >= 0"), ("'a'", "evaluation.noise: expected a number")):
        assert main(["train", "thesis-trial1", *SETS, "--set", f"evaluation.noise={value}", "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err
        assert not (tmp_path / "r").exists()


def test_a_noisy_bo_run_reports_its_answer_noise_free(tmp_path, capsys):
    """wave-trial1-bo (noisy EI, the noise fitted) with 10 % noise: the JSON's final_speed_m_s is
    the answer re-simulated without noise, and the optimiser was told noisy rewards."""
    out = tmp_path / "bo"
    argv = ["train", "wave-trial1-bo", "--episodes", "3", "--set", "sim.duration_s=4.0", "--set",
            'reward={terms = [{type = "forward_velocity", weight = 0.01, window = [2.0, 4.0]}]}',
            "--set", "evaluation.noise=0.1", "--out", str(out), "--json", "--quiet"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    cfg = resolve(load_train_config(str(out / "config.toml")))
    final = json.loads((out / "final.json").read_text())["final"]
    ev = evaluate(cfg, np.array([[final["parameters"][n] for n in cfg.space.names]]))
    assert s["final_speed_m_s"] == final["speed_m_s"] == float(ev.metrics["mean_forward_speed_m_s"][0])
    state = json.loads((out / "checkpoint.json").read_text())["state"]
    true = evaluate(cfg, cfg.make_optimizer()._to_theta(np.array(state["X"]))).rewards
    assert len(state["y"]) == 15 and np.std(np.array(state["y"]) - true) > 0.2  # σ = 0.1 x 3.85
