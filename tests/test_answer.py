"""A training's answer (mubot.train.answer, [verification] fallback): the final mean, or the newest
episode mean that holds at dt/4 when the final mean does not (issue 22).

tests/data/thesis-trial1-pgpe-seed7.toml is the final mean of ``mubot train thesis-trial1-pgpe
--seed 7``: a chaotic gait (its speed over 8-11 s is 0.2525 m/s at 2 ms, 0.2247 at 0.5 ms)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mubot.cli.main import main
from mubot.cpg import Start, cpg_rollout, load_cpg
from mubot.physics.fluid import Fluid
from mubot.robot import load_robot
from mubot.sim import SimConfig
from mubot.train.answer import choose_answer, moved
from mubot.train.evaluation import VerificationSettings
from mubot.train.loop import _answer
from mubot.train.rundir import load_run_config, read_metrics
from mubot.train.verify import SPEED_FLOOR, Problem, verify

DATA = Path(__file__).parent / "data"
SEED7 = DATA / "thesis-trial1-pgpe-seed7.toml"
SEED41 = DATA / "wave-trial1-seed41.toml"


def _rollouts(cpg: Path, X: np.ndarray | None, duration: float, dt: float, pose: np.ndarray | None = None):
    """The rows of X (None: the file's own parameters) on mubot-5 in the loop, from rest (or
    ``pose``), recorded every 10 ms."""
    spec = load_cpg(str(cpg)).resized(4)
    X = spec.space.defaults()[None] if X is None else np.atleast_2d(X)
    if pose is not None:
        X = np.repeat(X, pose.shape[0], axis=0)
    return cpg_rollout(load_robot("mubot-5"), spec.space, X, SimConfig(duration=duration, dt=dt, record_rate=100.0),
                       fluid=Fluid(), record="full", start=Start(0.0, None, pose)).recording


def _speeds(cpg: Path, X: np.ndarray, dt: float) -> np.ndarray:
    return _rollouts(cpg, X, 11.0, dt).metrics((8.0, 11.0))["mean_forward_speed_m_s"]  # trial 1's reward: 10 x this


def test_the_seed7_final_mean_is_chaotic_and_the_seed41_gait_is_not():
    """Why no step converges seed 7's speed: a body pose moved by 1e-9 rad separates from the
    unperturbed rollout by more than 0.01 rad within 16 s (0.2 at 2 ms, 0.15 at 0.5 ms), while the
    periodic seed-41 gait keeps the same perturbation below 1e-5 rad (5e-7: a phase shift)."""
    pose = np.zeros((2, 7))
    pose[1, 3] = 1e-9
    for cpg, dt, chaotic in ((SEED7, 2e-3, True), (SEED7, 5e-4, True), (SEED41, 2e-3, False)):
        q = _rollouts(cpg, None, 16.0, dt, pose).q
        sep = float(np.max(np.abs(q[1, -100:, 3:] - q[0, -100:, 3:])))
        assert (sep > 1e-2) if chaotic else (sep < 1e-5), (cpg.name, dt, sep)


def test_a_chaotic_final_mean_falls_back_to_the_newest_episode_mean_that_holds(tmp_path):
    """A short thesis-trial1-pgpe run whose final mean is replaced by seed 7's: the answer is the
    fastest of the episode means that move by less than 1 % at dt/4, each speed as a direct
    re-simulation gives it, and the verification of that answer is clean."""
    d = tmp_path / "run"
    assert main(["train", "thesis-trial1-pgpe", "--episodes", "3", "--out", str(d), "--quiet", "--json"]) == 0
    cfg = load_run_config(d)
    x7 = load_cpg(str(SEED7)).space.defaults()
    x, block = _answer(cfg, d, x7)
    v7 = _speeds(SEED7, x7, 2e-3)[0], _speeds(SEED7, x7, 5e-4)[0]
    assert block["final_mean"]["speeds_m_s"] == [pytest.approx(v7[0], rel=1e-12), pytest.approx(v7[1], rel=1e-12)]
    assert block["final_mean"]["dt_change"] > 0.05
    m = read_metrics(d)
    means = np.column_stack([m[f"mu_{n}"] for n in cfg.design.names])
    v = _speeds(SEED7, means, 2e-3)
    change, fails = moved(v, _speeds(SEED7, means, 5e-4), [False] * 3, [False] * 3, 0.01)
    held = [i for i in range(3) if not fails[i]]  # the check, done here directly
    best = max(held, key=lambda i: (v[i], i))
    assert block["source"] == f"mean of episode {best + 1}" and block["episode"] == best + 1
    assert block["tried"] == 3 and block["held"] == len(held)
    np.testing.assert_array_equal(x, means[best])
    assert verify(Problem.of(cfg), x, VerificationSettings(starts=0))["dt_sensitive"] is False
    # the run itself ended on a mean that holds (three episodes from the Table 4-1 start): kept
    assert json.loads((d / "final.json").read_text())["answer"] == {"source": "final mean", "episode": None, "tried": 0}
    assert _answer(cfg, d, means[best])[1] == {"source": "final mean", "episode": None, "tried": 0}


class _Sim:
    """A stand-in simulator: speed ``v[row]`` at dt and ``v[row] + step[row]`` at dt/4, reward
    10 × speed; counts calls."""

    def __init__(self, table: dict[float, tuple[float, float, bool]]):
        self.table, self.calls = table, []

    def __call__(self, X: np.ndarray, dt: float):
        self.calls.append((X.shape[0], dt))
        rows = [self.table[float(x[0])] for x in X]
        v = np.array([r[0] + (r[1] if dt < 1e-3 else 0.0) for r in rows])
        return v, 10.0 * v, np.array([r[2] for r in rows])


def test_choose_answer_takes_the_best_mean_that_holds():
    # parameter 0 names the row: final mean 9; episodes 1-5 with means 1-5
    sim = _Sim({9.0: (0.30, 0.03, False), 1.0: (0.29, 0.0, False), 2.0: (0.2, 0.0, False), 3.0: (0.28, 0.0, True),
                4.0: (0.25, 0.01, False), 5.0: (0.2, 0.0, False)})
    means, eps = np.array([[1.0], [2.0], [3.0], [4.0], [5.0]]), np.array([1, 2, 3, 4, 5])
    x, block = choose_answer(np.array([9.0]), means, eps, sim, 2e-3, 0.01, 4)
    # of the last 4: episode 4 moves 4 %, episode 3 diverges (as good as refused); 2 and 5 hold at
    # 0.2 m/s each: the newest of equals; episode 1 (0.29) is outside the last 4
    assert x.tolist() == [5.0] and block["source"] == "mean of episode 5" and block["tried"] == 4 and block["held"] == 2
    x, block = choose_answer(np.array([9.0]), means, eps, _Sim(sim.table), 2e-3, 0.01, 5)
    assert x.tolist() == [1.0] and block["episode"] == 1 and block["held"] == 3  # the fastest that holds
    assert block["final_mean"] == {"speeds_m_s": [0.30, pytest.approx(0.33)], "dt_change": pytest.approx(0.03 / 0.33)}
    assert sim.calls == [(1, 2e-3), (1, 5e-4), (4, 2e-3), (4, 5e-4)]  # the history in one batch per step
    # nothing within episodes 3-4 holds: the final mean stands (verification flags it)
    x, block = choose_answer(np.array([9.0]), means[:4], eps[:4], _Sim(sim.table), 2e-3, 0.01, 2)
    assert x.tolist() == [9.0] and block["source"] == "final mean" and block["tried"] == 2 and block["held"] == 0
    assert "final_mean" in block
    # fallback 0: nothing simulated; a final mean that holds: only it
    quiet = _Sim(sim.table)
    assert choose_answer(np.array([9.0]), means, eps, quiet, 2e-3, 0.01, 0)[1]["tried"] == 0 and quiet.calls == []
    assert choose_answer(np.array([1.0]), means, eps, quiet, 2e-3, 0.01, 3)[1] == {"source": "final mean", "episode": None,
                                                                                     "tried": 0}
    assert quiet.calls == [(1, 2e-3), (1, 5e-4)]


def test_moved_is_verifications_rule():
    change, fails = moved(np.array([0.1, 0.0, 0.2]), np.array([0.1005, 0.0005, 0.2]), [False, False, False],
                          [False, False, True], 0.01)
    assert change[0] == pytest.approx(0.0005 / 0.1005) and change[1] == pytest.approx(0.0005 / SPEED_FLOOR)
    assert fails.tolist() == [False, True, True]
