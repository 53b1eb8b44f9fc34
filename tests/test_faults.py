"""Faults a person meets driving mubot step by step: runs written by the previous release resume,
a changed setting is refused by name; a sweep killed leaves no worker behind; a tune killed or
stopped mid-trial reruns that trial once and asks what an uninterrupted search asks."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import tomli_w

import mubot
from mubot.cli.main import main
from mubot.train.identity import SCHEMA
from mubot.train.rundir import read_metrics

RELEASE = Path(__file__).parent / "data" / "release-0.2.0"


def _copy(name: str, tmp_path: Path) -> Path:
    d = tmp_path / name
    shutil.copytree(RELEASE / name, d)
    return d


def test_a_training_run_of_the_previous_release_resumes(tmp_path, capsys):
    d = _copy("train", tmp_path)
    before = read_metrics(d)
    assert main(["train", "--resume", str(d), "--episodes", "3", "--quiet", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 3
    after = read_metrics(d)
    assert after["episode"].tolist() == [1.0, 2.0, 3.0]
    for col, v in before.items():  # the release's episodes are kept as they were
        assert after[col][:2].tolist() == v.tolist(), col
    ck = json.loads((d / "checkpoint.json").read_text())
    assert ck["schema"] == SCHEMA and ck["episodes_done"] == 3 and ck["identity"]["optimizer"]["name"] == "pgpe"


def test_a_changed_setting_of_a_previous_release_run_is_refused(tmp_path, capsys):
    d = _copy("train", tmp_path)
    cfg = tomllib.loads((d / "config.toml").read_text())
    cfg["optimizer"]["alpha_mu"] = 0.31
    (d / "config.toml").write_text(tomli_w.dumps(cfg))
    assert main(["train", "--resume", str(d), "--episodes", "3", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "written by another configuration than config.toml" in err and err.count("\n") == 1


def test_a_changed_setting_is_named_and_a_new_default_is_not_a_change(tmp_path, capsys):
    d = _copy("train", tmp_path)
    assert main(["train", "--resume", str(d), "--episodes", "2", "--quiet"]) == 0  # migrates the checkpoint only
    capsys.readouterr()
    ck = json.loads((d / "checkpoint.json").read_text())
    assert ck["schema"] == SCHEMA and ck["episodes_done"] == 2
    # a version before fluid.form_drag existed: the identity lacks it, this version's default fills it
    del ck["identity"]["fluid"]["form_drag"]
    ck["config_sha"] = "0" * 16
    (d / "checkpoint.json").write_text(json.dumps(ck))
    (d / "final.json").unlink()
    cfg = tomllib.loads((d / "config.toml").read_text())
    cfg["optimizer"]["alpha_sigma"] = 0.123
    (d / "config.toml").write_text(tomli_w.dumps(cfg))
    assert main(["train", "--resume", str(d), "--episodes", "3", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "optimizer.alpha_sigma is 0.123 now" in err and err.count("\n") == 1, err
    cfg["optimizer"]["alpha_sigma"] = ck["identity"]["optimizer"]["alpha_sigma"]
    (d / "config.toml").write_text(tomli_w.dumps(cfg))
    assert main(["train", "--resume", str(d), "--episodes", "2", "--quiet"]) == 0  # finishes: form_drag is no change


def test_a_learn_run_of_the_previous_release_goes_on(tmp_path, capsys):
    d = _copy("learn", tmp_path)
    assert main(["tell", str(d), "--id", "2-0", "--reward", "0.3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["told"] == 1
    assert main(["ask", str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["id"] == "2-1"
    assert main(["tell", str(d), "--id", "2-1", "--reward", "0.4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stepped"] is True
    m = read_metrics(d)
    assert m["episode"].tolist() == [1.0, 2.0] and m["reward_mean"].tolist() == [0.15000000000000002, 0.35]
    assert json.loads((d / "checkpoint.json").read_text())["schema"] == SCHEMA


# --- sweep and tune killed: no orphan worker; the killed trial rerun once, the same search

TUNE = """
name = "tiny"
base = "thesis-trial1"
trials = 4
seeds = [0]
sampler_seed = 3
[set]
episodes = 4
"optimizer.rollouts" = 2
"sim.duration_s" = 3.0
[space]
"optimizer.alpha_mu" = {low = 0.05, high = 1.0, log = true}
"optimizer.alpha_sigma" = {low = 0.02, high = 0.5, log = true}
[pruning]
enabled = true
warmup_episodes = 1
startup_trials = 2
"""


def _mubot(*args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(Path(mubot.__file__).parents[1])}
    return subprocess.Popen([sys.executable, "-m", "mubot", *args], env=env, text=True,
                            **{"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, **kw})


def _wait_for(root: Path, pattern: str, count: int, p: subprocess.Popen) -> None:
    deadline = time.monotonic() + 300  # a guard against a hang, not a timing
    while len(list(root.glob(pattern))) < count:
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.01)


def _trials(study: Path) -> list[dict]:
    """The trials that count (a rerun stands for its interrupted trial): settings and outcome."""
    rows = csv.DictReader((study / "trials.csv").open())
    return [{k: v for k, v in r.items() if k not in ("trial", "rerun_of")} for r in rows if r["state"] != "interrupted"]


def test_a_tune_killed_mid_trial_reruns_it_once_and_asks_what_an_uninterrupted_one_asks(tmp_path, capsys):
    (tmp_path / "t.toml").write_text(TUNE)
    assert main(["tune", str(tmp_path / "t.toml"), "--out", str(tmp_path / "whole"), "--json"]) == 0
    capsys.readouterr()
    study = tmp_path / "killed"
    p = _mubot("tune", str(tmp_path / "t.toml"), "--out", str(study), "--json")
    _wait_for(study, "trials/0002_seed=0/checkpoint.json", 1, p)  # trial 2 has begun, not finished
    p.kill()
    p.communicate()
    assert not (study / "trials" / "0002_seed=0" / "final.json").exists()
    assert main(["tune", str(tmp_path / "t.toml"), "--out", str(study), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["trials"] == 4 and res["interrupted"] == 1
    rows = list(csv.DictReader((study / "trials.csv").open()))
    assert [(r["trial"], r["state"], r["rerun_of"]) for r in rows][2:4] == [("2", "interrupted", ""), ("3", "complete", "2")]
    assert _trials(study) == _trials(tmp_path / "whole")  # the same settings, the same values, in order
    counted = [(r["optimizer.alpha_mu"], r["optimizer.alpha_sigma"]) for r in _trials(study)]
    assert len(set(counted)) == len(counted)  # no settings tried twice
    assert main(["tune", str(tmp_path / "t.toml"), "--out", str(study), "--json"]) == 0  # nothing is rerun twice
    assert json.loads(capsys.readouterr().out)["trials"] == 4
    assert len(list(csv.DictReader((study / "trials.csv").open()))) == 5


def test_ctrl_c_in_tune_is_one_line_and_the_trial_reruns(tmp_path, capsys):
    (tmp_path / "t.toml").write_text(TUNE)
    study = tmp_path / "study"
    p = _mubot("tune", str(tmp_path / "t.toml"), "--out", str(study))
    _wait_for(study, "trials/0001_seed=0/checkpoint.json", 1, p)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate()
    assert p.returncode == 130
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err and "mubot train --resume" not in err, err
    assert last.startswith("mubot tune: interrupted;") and f"continues the study in {study}" in last
    assert main(["tune", str(tmp_path / "t.toml"), "--out", str(study), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["trials"] == 4 and res["interrupted"] == 1


SWEEP = """
name = "two"
base = "thesis-trial1"
seeds = [0, 1]
[set]
episodes = 400
"optimizer.rollouts" = 2
"sim.duration_s" = 3.0
"""


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has ended


def test_a_sweep_killed_leaves_no_worker_alive(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP)
    out = tmp_path / "sweep"
    # output to files: an orphaned worker holding a pipe would keep the test reading it
    with open(tmp_path / "log", "w") as log:
        p = _mubot("sweep", str(tmp_path / "s.toml"), "--out", str(out), "--workers", "2", "--quiet", stdout=log, stderr=log)
    _wait_for(out, "runs/*/checkpoint.json", 2, p)  # both workers are training
    workers = _children(p.pid)
    assert len(workers) >= 2
    p.kill()  # kill -9 of the main process alone
    p.wait()
    deadline = time.monotonic() + 30
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    alive = [w for w in workers if _alive(w)]
    for w in alive:  # the failure is reported, not left running
        os.kill(w, signal.SIGKILL)
    assert not alive
