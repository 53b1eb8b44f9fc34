"""Learning from measured rewards: ask/tell from the command line, with mubot simulate standing
in for the robot, is the training run itself; bad tells are refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mubot.cli.main import main
from mubot.optim import key_to_dict, new_key
from mubot.train.config import load_train_config, resolve
from mubot.train.learn_status import rollouts_to_share
from mubot.train.rundir import read_metrics

SETS = ["--set", "optimizer.rollouts=5", "--set", "sim.duration_s=4.0"]


def _round(d, capsys) -> dict:
    assert main(["ask", str(d), "--json"]) == 0
    asked = json.loads(capsys.readouterr().out)
    # the "robot": mubot simulate, in the loop, over the reward's window (the final 3 s)
    assert main(["simulate", "--cpg", asked["cpg_toml"], "--duration", "4", "--json"]) == 0
    speed = json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"]
    assert main(["tell", str(d), "--id", asked["id"], f"--reward={0.01 * 1000 * speed!r}", f"--speed={speed!r}", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_forty_measured_rounds_are_the_training_run(tmp_path, capsys):
    d = tmp_path / "robot"
    # in-loop: the asked cpg.toml, simulated by mubot simulate, is what the training rolls out
    assert main(["learn", "init", "thesis-trial1-in-loop", "--out", str(d), "--episodes", "8", *SETS]) == 0
    capsys.readouterr()
    told = [_round(d, capsys) for _ in range(40)]
    assert sum(t["stepped"] for t in told) == 8 and told[-1]["episode"] == 8
    assert main(["train", "thesis-trial1-in-loop", "--episodes", "8", *SETS, "--out", str(tmp_path / "sim"), "--quiet"]) == 0
    capsys.readouterr()
    ext, ref = read_metrics(d), read_metrics(tmp_path / "sim")
    for col in ("reward_mean", "reward_max", "best_so_far_reward", *(c for c in ref if c.startswith(("mu_", "sigma_")))):
        np.testing.assert_array_equal(ext[col], ref[col], err_msg=col)  # bit for bit: the same optimiser, same rewards
    final = json.loads((tmp_path / "sim" / "final.json").read_text())["final"]["parameters"]
    assert told[-1]["mean"] == pytest.approx(final, rel=0, abs=0)
    assert main(["report", str(d), "--json"]) == 0  # the same run directory: reports work
    assert json.loads(capsys.readouterr().out)["summary"]["episodes"] == 8


def test_tells_that_do_not_match_an_ask_are_refused(tmp_path, capsys):
    d = tmp_path / "robot"
    assert main(["learn", "init", "--out", str(d), *SETS]) == 0
    assert main(["tell", str(d), "--reward", "1.0"]) == 2
    assert "nothing was asked" in capsys.readouterr().err
    assert main(["ask", str(d), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)["id"]
    assert main(["tell", str(d), "--id", "1-3", "--reward", "1.0"]) == 2
    assert "1-3 was never asked" in capsys.readouterr().err
    assert main(["tell", str(d), "--id", "7-0", "--reward", "1.0"]) == 2
    assert "not a set of the open episode 1" in capsys.readouterr().err
    assert main(["tell", str(d), "--id", first, "--reward", "nan"]) == 2
    assert main(["tell", str(d), "--id", first, "--reward", "0.5"]) == 0
    assert main(["tell", str(d), "--id", first, "--reward", "0.6"]) == 2
    assert "was told already" in capsys.readouterr().err
    assert main(["tell", str(d), "--id", first, "--reward", "0.5"]) == 0  # a retried tell: no change
    assert "told already with these values; nothing changed" in capsys.readouterr().out
    assert main(["ask", str(tmp_path)]) == 2


def test_negative_rewards_in_scientific_notation_are_values(tmp_path, capsys):
    d = tmp_path / "robot"
    assert main(["learn", "init", "--out", str(d), *SETS]) == 0
    assert main(["ask", str(d), "--json"]) == 0
    capsys.readouterr()
    assert main(["tell", str(d), "--reward", "-5e-05", "--speed", "-5E-6", "--json"]) == 0  # not options
    assert json.loads(capsys.readouterr().out)["told"] == 1


def _measured(parameters: dict) -> float:
    """A stand-in for the robot's reward: a smooth function of the set, different for every set."""
    return sum(math.sin(3.0 * v + i) for i, v in enumerate(parameters.values()))


@pytest.mark.parametrize("name, sets", [("pgpe", []), ("cmaes", []), ("random", []), ("bo", ["optimizer.initial=4"])])
def test_learn_round_trips_three_batches_with_every_optimizer(tmp_path, capsys, name, sets):
    """Each batch asked whole, then told out of order by id (what failed for CMA-ES and random
    search: their pending batch was not saved); the asked sets, the steps and the checkpoint are
    those of the optimiser driven directly with the same rewards."""
    d = tmp_path / "robot"
    extra = [a for s in [f"optimizer.name={name}", "optimizer.rollouts=3", *sets] for a in ("--set", s)]
    assert main(["learn", "init", "--out", str(d), "--episodes", "3", "--set", "sim.duration_s=4.0", *extra]) == 0
    capsys.readouterr()
    asked, stepped = [], []
    for _ in range(3):
        batch = []
        for _ in range(3):
            assert main(["ask", str(d), "--json"]) == 0
            batch.append(json.loads(capsys.readouterr().out))
        for a in reversed(batch):
            assert main(["tell", str(d), "--id", a["id"], f"--reward={_measured(a['parameters'])!r}", "--json"]) == 0
            stepped.append(json.loads(capsys.readouterr().out)["stepped"])
        asked += batch
    assert stepped == [False, False, True] * 3
    assert [a["id"] for a in asked] == [f"{e}-{i}" for e in (1, 2, 3) for i in range(3)]
    cfg = resolve(load_train_config(str(d / "config.toml")))
    opt, key = cfg.make_optimizer(), new_key(cfg.seed)
    st = opt.init(key)
    for e in range(3):
        X, st = opt.ask(st, key)
        for i, x in enumerate(X):
            assert list(asked[3 * e + i]["parameters"].values()) == x.tolist()  # bit for bit
        st = opt.tell(st, X, np.array([_measured(dict(zip(cfg.space.names, x))) for x in X]))
    ck = json.loads((d / "checkpoint.json").read_text())
    assert ck["episodes_done"] == 3 and ck["state"] == json.loads(json.dumps(opt.state_to_dict(st)))
    assert ck["key"] == key_to_dict(key)
    assert not (d / "pending.json").exists()
    assert main(["ask", str(d)]) == 2 and "all 3 episodes are told" in capsys.readouterr().err


def test_learn_status_reports_the_model_and_the_stopping_rule(tmp_path, capsys):
    """BO after two told batches: the incumbent's predicted reward lies between the rewards told,
    its share of the predicted optimum is at most 1, and --until-share stops at a share it has."""
    d = tmp_path / "robot"
    sets = ["--set", "optimizer.name=bo", "--set", "optimizer.rollouts=3", "--set", "optimizer.initial=4", "--set", "sim.duration_s=4.0"]
    assert main(["learn", "init", "--out", str(d), "--episodes", "3", *sets]) == 0
    assert main(["learn", "status", str(d), "--json"]) == 0
    fresh = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert fresh["rollouts_used"] == 0 and fresh["rollouts_budget"] == 9 and fresh["stop"] is False
    told = []
    for _ in range(7):  # two whole batches and one set of the third
        assert main(["ask", str(d), "--json"]) == 0
        a = json.loads(capsys.readouterr().out)
        told.append(_measured(a["parameters"]))
        assert main(["tell", str(d), "--id", a["id"], f"--reward={told[-1]!r}"]) == 0
        capsys.readouterr()
    assert main(["learn", "status", str(d), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert st["rollouts_used"] == 7 and st["episodes_done"] == 2 and st["best_measured_reward"] == max(told[:6])
    assert min(told[:6]) - 0.1 <= st["incumbent_mean"] <= max(told[:6]) + 0.1 and st["incumbent_std"] >= 0
    assert st["incumbent_mean"] <= st["predicted_optimum"] + 1e-9 and st["expected_improvement"] >= 0
    # rollouts to 0.9 of the optimum: the gap over the expected improvement of a rollout, rounded up
    gap = 0.9 * st["predicted_optimum"] - st["incumbent_mean"]
    assert st["target_share"] == 0.9
    assert st["rollouts_to_share"] == (0 if gap <= 0 else math.ceil(gap / st["expected_improvement"]))
    assert main(["learn", "status", str(d), "--until-share", f"{min(st['share'], 1.0)!r}", "--json"]) == 0
    reached = json.loads(capsys.readouterr().out)
    assert reached["stop"] is True and reached["rollouts_to_share"] == 0 and reached["target_share"] == min(st["share"], 1.0)
    assert main(["learn", "status", str(d)]) == 0 and "stop: no" in capsys.readouterr().out
    for argv, message in ((["learn", "status", str(d), "--until-share", "1.5"], "--until-share: must be <= 1"),
                          (["learn", "status", str(d), "--out", "x"], "give the run directory only"),
                          (["learn", "status"], "give the run directory only"),
                          (["learn", "init", "--until-share", "0.9", "--out", str(tmp_path / "x")], "--until-share: belongs to")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err
    assert not (tmp_path / "x").exists()
    assert main(["learn", "status", str(tmp_path / "nope")]) == 2 and not (tmp_path / "nope").exists()


def test_until_share_needs_a_model(tmp_path, capsys):
    d = tmp_path / "robot"
    assert main(["learn", "init", "--out", str(d), *SETS]) == 0
    capsys.readouterr()
    assert main(["learn", "status", str(d), "--until-share", "0.9"]) == 2
    assert 'needs a model of the reward (optimizer.name = "bo")' in capsys.readouterr().err
    assert main(["learn", "status", str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rollouts_used"] == 0


def test_replicates_re_measure_the_incumbent_and_are_told_as_such(tmp_path, capsys):
    """optimizer.replicates = 1: after the design each batch ends with the observed point of highest
    posterior mean again (ask says so, tell records it); the answer is a re-measured point, and not
    always the same one (the replicate follows the model, not the answer)."""
    d = tmp_path / "robot"
    sets = ["--set", "optimizer.name=bo", "--set", "optimizer.rollouts=3", "--set", "optimizer.initial=3",
            "--set", "optimizer.replicates=1", "--set", "sim.duration_s=4.0"]
    assert main(["learn", "init", "--out", str(d), "--episodes", "3", *sets]) == 0
    capsys.readouterr()
    flags, told = [], []
    for _ in range(9):
        assert main(["ask", str(d), "--json"]) == 0
        a = json.loads(capsys.readouterr().out)
        assert main(["tell", str(d), "--id", a["id"], f"--reward={_measured(a['parameters'])!r}", "--json"]) == 0
        t = json.loads(capsys.readouterr().out)
        assert t["replicate"] == a["replicate"]
        flags.append(a["replicate"])
        told.append(a["parameters"])
    assert flags == [False, False, False, False, False, True, False, False, True]  # the design first, then one a batch
    assert told[5] in told[:3]  # the set re-measured is one told before (the one of highest posterior mean)
    cfg = resolve(load_train_config(str(d / "config.toml")))
    opt = cfg.make_optimizer()
    st = opt.state_from_dict(json.loads((d / "checkpoint.json").read_text())["state"])
    twice = [i for i, u in enumerate(st.X) if sum(np.allclose(u, v, rtol=0, atol=1e-9) for v in st.X) > 1]
    assert twice and st.incumbent in twice
    assert main(["learn", "init", "--out", str(tmp_path / "bad"), "--set", "optimizer.name=bo", "--set", "optimizer.rollouts=3",
                 "--set", "optimizer.replicates=3"]) == 2
    assert "optimizer.replicates: must be <= 2" in capsys.readouterr().err


def test_rollouts_to_share_is_the_gap_over_the_expected_improvement():
    model = {"predicted_optimum": 4.0, "incumbent_mean": 3.0, "expected_improvement": 0.0625}
    assert rollouts_to_share(model, 0.875) == 8  # (3.5 − 3.0) / 0.0625
    assert rollouts_to_share(model, 0.9) == 10  # (3.6 − 3.0) / 0.0625 = 9.6, rounded up
    assert rollouts_to_share(model, 0.75) == 0  # 3.0 is 75 % of 4.0 already
    assert rollouts_to_share({**model, "expected_improvement": 0.0}, 0.9) is None
    assert rollouts_to_share({k: math.nan for k in model}, 0.9) is None
