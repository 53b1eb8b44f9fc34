"""Bad input to the commands of the robot loop, sweeps and tuning: one line on stderr naming the
field, exit 2, and no file left behind (not even a lock)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w

import mubot
from mubot.cli.main import main

RELEASE = Path(__file__).parent / "data" / "release-0.2.0"

SWEEP = 'base = "thesis-trial1"\nseeds = [0]\n[set]\nepisodes = 1\n"optimizer.rollouts" = 2\n"sim.duration_s" = 3.0\n'
TUNE = ('name = "t"\nbase = "thesis-trial1"\ntrials = 2\n[set]\nepisodes = 1\n"optimizer.rollouts" = 2\n"sim.duration_s" = 3.0\n'
        '[space]\n"optimizer.alpha_mu" = {low = 0.05, high = 1.0}\n')


@pytest.fixture
def here(tmp_path, monkeypatch):
    """A working directory with the inputs the cases name."""
    monkeypatch.chdir(tmp_path)
    Path("s.toml").write_text(SWEEP)
    Path("dup.toml").write_text(SWEEP.replace("seeds = [0]", "seeds = [0, 1, 0]"))
    Path("dupaxis.toml").write_text(SWEEP + '[axes]\nrobot = ["mubot-5", "mubot-9", "mubot-5"]\n')
    Path("huge.toml").write_text(SWEEP.replace("seeds = [0]", f"seeds = {list(range(30))}")
                                 + '[axes]\n"optimizer.alpha_mu" = ' + str([0.01 * k for k in range(1, 60)]) + "\n")
    Path("t.toml").write_text(TUNE)
    Path("t2.toml").write_text(TUNE.replace("trials = 2", "trials = 3"))
    Path("plain").mkdir()
    (Path("plain") / "mine.txt").write_text("a user's file")
    shutil.copytree(RELEASE / "train", "run")
    Path("damaged_sweep").mkdir()
    (Path("damaged_sweep") / "sweep.toml").write_bytes(b"base = \xff\xfe")
    Path("damaged_tune").mkdir()
    (Path("damaged_tune") / "tune.toml").write_text("trials = [")
    Path("garbage_study").mkdir()
    (Path("garbage_study") / "tune.toml").write_text(TUNE)
    (Path("garbage_study") / "study.log").write_bytes(b'{"op_code": 0, \x00\xff garbage\n')
    Path("other_study").mkdir()
    (Path("other_study") / "tune.toml").write_text(TUNE.replace("trials = 2", "trials = 7"))
    Path("mine.xml").write_text("<mujoco>a user's own model</mujoco>")
    for name, data in (("empty_metrics", b""), ("binary_metrics", bytes(range(256)) * 4), ("nul_metrics", b"episode\x00,x\n1,abc\n")):
        shutil.copytree(RELEASE / "train", name)
        (Path(name) / "metrics.csv").write_bytes(data)
    for name in ("learnrun", "badpending"):
        shutil.copytree(RELEASE / "learn", name)
        (Path(name) / ".lock").touch()  # a run's own lock file (the fixture's was left out)
    pending = json.loads((Path("badpending") / "pending.json").read_text())
    pending["X"][0] = pending["X"][0][:3]
    (Path("badpending") / "pending.json").write_text(json.dumps(pending))
    assert main(["learn", "init", "--out", "otheropt", "--set", "optimizer.rollouts=2", "--set", "sim.duration_s=3"]) == 0
    assert main(["ask", "otheropt", "--json"]) == 0
    cfg = tomllib.loads((Path("otheropt") / "config.toml").read_text())
    cfg["optimizer"] = {"name": "random", "rollouts": 2}
    (Path("otheropt") / "config.toml").write_text(tomli_w.dumps(cfg))
    return tmp_path


def _tree(root: Path) -> dict[str, bytes]:
    """Every path under ``root`` and its bytes (a run's lock file holds the pid of its last holder)."""
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() and p.name != ".lock" else b"") for p in root.rglob("*")}


CASES = [
    # values out of range
    (["train", "--seed", str(2**32), "--out", "o"], "seed: must be <= 4294967295"),
    (["train", "--set", "optimizer.name=cmaes", "--set", "optimizer.rollouts=1000000000", "--out", "o"],
     "optimizer.rollouts: must be <= 10000"),
    (["train", "--set", "optimizer.name=bo", "--set", "optimizer.rollouts=1000000000", "--out", "o"],
     "optimizer.rollouts: must be <= 10000"),
    (["learn", "init", "--set", "optimizer.rollouts=1e9", "--out", "o"], "optimizer.rollouts: must be <= 10000"),
    # settings that do nothing where given
    (["train", "--set", "backend.actors=4", "--out", "o"], "backend.actors: only with backend.kind = \"ray\""),
    (["train", "--set", "backend.address=auto", "--out", "o"], "backend.address: only with backend.kind = \"ray\""),
    # sweeps: repeated values, absurd sizes, unreachable clusters, resumes of what is not this sweep
    (["sweep", "dup.toml", "--out", "o"], "sweep.seeds: 0 is given twice"),
    (["sweep", "dupaxis.toml", "--out", "o"], "sweep.axes.robot: 'mubot-5' is given twice"),
    (["sweep", "huge.toml", "--out", "o"], "sweep: 1770 runs; pass --yes to run more than 1000"),
    (["sweep", "s.toml", "--backend", "ray", "--address", "127.0.0.1:1", "--out", "o"],
     "--address: no Ray cluster answers at 127.0.0.1:1"),
    (["sweep", "s.toml", "--backend", "ray", "--address", "nowhere", "--out", "o"], "--address: expected host:port or auto"),
    (["sweep", "s.toml", "--resume", "--out", "missing"], "--resume: missing does not exist"),
    (["sweep", "s.toml", "--resume", "--out", "plain"], "--resume: plain holds no sweep (no sweep.toml)"),
    (["sweep", "s.toml", "--resume", "--out", "damaged_sweep"], "damaged_sweep/sweep.toml: invalid TOML"),
    # tune: into a run, a user's directory, another study; damaged study files
    (["tune", "t.toml", "--out", "run"], "--out: run holds a training run"),
    (["tune", "t.toml", "--out", "plain"], "--out: plain exists and holds no study"),
    (["tune", "t.toml", "--out", "other_study"], "--out: other_study holds another search"),
    (["tune", "t.toml", "--out", "damaged_tune"], "damaged_tune/tune.toml: invalid TOML"),
    (["tune", "t.toml", "--out", "garbage_study"], "garbage_study/study.log: not a readable Optuna journal"),
    (["tune", "t.toml", "--backend", "ray", "--address", "127.0.0.1:1", "--out", "o"],
     "--address: no Ray cluster answers at 127.0.0.1:1"),
    # options that do nothing without another
    (["simulate", "--cpg", "thesis-table-4-1", "--heading-gains", "1,0.5"], "--heading-gains: only with --heading"),
    (["robots", "mubot-5", "--overwrite"], "--overwrite: only with --export"),
    # a user's file is not overwritten
    (["robots", "mubot-5", "--export", "mjcf", "--out", "mine.xml"], "--out: mine.xml exists (pass --overwrite to replace it)"),
    # damaged run files
    (["train", "--resume", "empty_metrics", "--episodes", "3"], "empty_metrics/metrics.csv: empty"),
    (["train", "--resume", "binary_metrics", "--episodes", "3"], "binary_metrics/metrics.csv: corrupt CSV"),
    (["train", "--resume", "nul_metrics", "--episodes", "3"], "nul_metrics/metrics.csv: corrupt CSV"),
    # the robot loop: told values that overflow, runs that are not there, damaged or foreign batches
    (["tell", "learnrun", "--id", "2-0", "--reward", "1e308"], "--reward: must be <= 1e+100, got 1e+308"),
    (["tell", "learnrun", "--id", "2-0", "--reward", "-1e308"], "--reward: must be >= -1e+100"),
    (["tell", "learnrun", "--id", "2-0", "--reward", "1", "--speed", "1e200"], "--speed: must be <= 1e+100"),
    (["ask", "nope"], "run directory 'nope' not found"),
    (["tell", "nope", "--reward", "1"], "run directory 'nope' not found"),
    (["ask", "badpending"], "badpending/pending.json: X[0]: expected 6 values, got 3"),
    (["tell", "badpending", "--reward", "1"], "badpending/pending.json: X[0]: expected 6 values, got 3"),
    (["ask", "otheropt"], "otheropt/pending.json: written by another configuration: optimizer.name is 'random' now, 'pgpe'"),
    (["tell", "otheropt", "--reward", "1"], "optimizer.name is 'random' now, 'pgpe' when the run started"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_bad_input_is_one_line_and_leaves_nothing(argv, message, here, capsys):
    capsys.readouterr()
    before = _tree(here)
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err
    after = _tree(here)
    assert after.keys() == before.keys(), f"{argv} left {after.keys() - before.keys()}"
    assert {k: v for k, v in after.items() if k in before} == before  # nothing changed either


def test_an_export_replaces_a_file_only_when_asked(here, capsys):
    assert main(["robots", "mubot-5", "--export", "mjcf", "--out", "mine.xml", "--overwrite"]) == 0
    assert Path("mine.xml").read_text().startswith('<mujoco model="mubot-5">')
    assert [p.name for p in here.iterdir() if p.name.startswith(".mine")] == []  # no temporary left


@pytest.mark.parametrize("env_id", ["mubot/Swim-v0", "mubot/CPGSwim-v0", "mubot/CPGTune-v0", "mubot/Reach-v0"])
def test_gymnasium_actions_of_the_wrong_kind_are_one_line(env_id):
    import gymnasium as gym
    import numpy as np

    import mubot.envs  # noqa: F401  (registers the environments)
    from mubot.errors import ConfigError

    env = gym.make(env_id)
    env.reset(seed=0)
    n = env.action_space.shape[0]
    for bad, message in [(0.5, f"expected shape (1, {n})"), ("fast", "got 'fast'"), (None, "got 'None'"),
                         (np.zeros(n + 1), f"got ({n + 1},)"), ([[1.0], [2.0, 3.0]], "numbers per rollout"),
                         (np.full(n, np.nan), "non-finite")]:
        with pytest.raises(ConfigError, match="^action: ") as info:
            env.step(bad)
        assert message in str(info.value) and "\n" not in str(info.value)
    env.step(env.action_space.sample())  # a refused action changes nothing: the episode goes on


def _run(argv: list[str], cwd: Path, stdout=None, stderr=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(Path(mubot.__file__).parents[1])}
    return subprocess.run([sys.executable, "-m", "mubot", *argv], cwd=cwd, env=env, text=True,
                          stdout=stdout if stdout is not None else subprocess.PIPE,
                          stderr=stderr if stderr is not None else subprocess.PIPE)


TINY = ["--episodes", "1", "--set", "optimizer.rollouts=2", "--set", "sim.duration_s=3", "--quiet"]


@pytest.mark.parametrize("argv", [["robots", "mubot-5"], ["robots", "mubot-5", "--export", "urdf"], ["cpg", "--json"],
                                  ["simulate", "--duration", "0.5"], ["export", "thesis-table-4-1", "--c", "c_out"],
                                  ["train", *TINY, "--json", "--out", "run_out"], ["--version"]])
def test_a_full_stdout_is_one_line_and_exit_2(argv, tmp_path):
    with open("/dev/full", "w") as full:
        p = _run(argv, tmp_path, stdout=full)
    assert p.returncode == 2 and p.stderr.strip().splitlines()[-1].endswith("error: stdout: No space left on device"), p.stderr
    assert "Traceback" not in p.stderr


def test_a_full_stderr_loses_the_progress_not_the_training(tmp_path):
    with open("/dev/full", "w") as full:
        p = _run(["train", *TINY[:-1], "--out", "run"], tmp_path, stderr=full)
    assert p.returncode == 0 and (tmp_path / "run" / "final.json").is_file()
