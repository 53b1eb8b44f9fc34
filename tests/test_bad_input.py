"""Bad input to the commands of the robot loop, sweeps and tuning: one line on stderr naming the
field, exit 2, and no file left behind (not even a lock)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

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
    return tmp_path


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else b"") for p in root.rglob("*")}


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
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_bad_input_is_one_line_and_leaves_nothing(argv, message, here, capsys):
    before = _tree(here)
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err
    after = _tree(here)
    assert after.keys() == before.keys(), f"{argv} left {after.keys() - before.keys()}"
    assert {k: v for k, v in after.items() if k in before} == before  # nothing changed either
