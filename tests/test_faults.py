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
import threading
import time
import tomllib
from pathlib import Path

import optuna
import pytest
import tomli_w

import mubot
from mubot.cli.main import main
from mubot.cluster.study import _tell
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
    assert main(["train", "--resume", str(d), "--episodes", "3"]) == 2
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
    assert main(["train", "--resume", str(d), "--episodes", "3"]) == 2
    err = capsys.readouterr().err
    assert "optimizer.alpha_sigma is 0.123 now" in err and err.count("\n") == 1, err  # before any other output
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


def _sigint_default() -> None:
    # a shell's background job starts with SIGINT ignored, and Python then installs no Ctrl-C
    # handler: the child gets a terminal's disposition, whatever runs the tests
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _mubot(*args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(Path(mubot.__file__).parents[1])}
    return subprocess.Popen([sys.executable, "-m", "mubot", *args], env=env, text=True, preexec_fn=_sigint_default,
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
    assert p.returncode == 130, repr(err)
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err and "mubot train --resume" not in err, err
    assert last.startswith("mubot tune: interrupted;") and f"continues the study in {study}" in last
    assert main(["tune", str(tmp_path / "t.toml"), "--out", str(study), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["trials"] == 4 and res["interrupted"] == 1



def test_an_interrupt_inside_optunas_journal_lock_is_still_an_interrupt(tmp_path):
    """Optuna's lock release, interrupted after its unlink, unlinks again and raises
    FileNotFoundError over the KeyboardInterrupt (the flake of a Ctrl-C in tune): the trial is left
    to rerun and the search stops as interrupted; an error of its own still fails the trial."""
    study = optuna.create_study(storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / "study.log"))))
    lock = optuna.storages.journal.JournalFileOpenLock(str(tmp_path / "x.log"))

    def report_interrupted():  # Optuna's own release, with Ctrl-C landing after its unlink
        lock.acquire()
        real = os.unlink

        def unlink(path):
            real(path)
            os.unlink = real
            raise KeyboardInterrupt
        os.unlink = unlink
        try:
            lock.release()
        finally:
            os.unlink = real

    def missing():
        raise FileNotFoundError(2, "No such file or directory", str(tmp_path / "gone"))

    stop = threading.Event()
    trial = study.ask()
    with pytest.raises(KeyboardInterrupt):
        _tell(study, trial, report_interrupted, lambda n, o: None, stop)
    assert stop.is_set() and study.trials[0].state == optuna.trial.TrialState.FAIL
    trial, stop = study.ask(), threading.Event()
    with pytest.raises(FileNotFoundError):
        _tell(study, trial, missing, lambda n, o: None, stop)
    assert stop.is_set() and study.trials[1].state == optuna.trial.TrialState.FAIL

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


# --- the robot loop: kill -9 before every write of ask and tell, then go on as a person would

WRITES = ("replace", "rename", "unlink", "fsync")  # every file a command changes goes through one of these
LEARN = ["--episodes", "2", "--set", "optimizer.rollouts=2", "--set", "sim.duration_s=3"]


class _Sink:
    """stdout of a forked command, buffered as a terminal's is: what is flushed is what the person
    saw (written to ``fd``); each write and flush is a point the command can be killed at."""

    def __init__(self, hit, fd: int):
        self.hit, self.fd, self.buf = hit, fd, ""

    def write(self, text: str) -> int:
        self.hit()
        self.buf += text
        return len(text)

    def flush(self) -> None:
        self.hit()
        os.write(self.fd, self.buf.encode())
        self.buf = ""


def _killed_at(argv: list[str], n: int, seen: Path) -> bool:
    """Run ``mubot argv`` in a forked child that SIGKILLs itself just before its n-th write (or
    output), what it showed in ``seen``; True if it was killed, False if it finished first."""
    pid = os.fork()
    if pid == 0:  # the child: no cleanup of any kind runs after the kill
        count = [0]

        def hit() -> None:
            count[0] += 1
            if count[0] == n:
                os.kill(os.getpid(), signal.SIGKILL)

        def hooked(f):
            def call(*a, **k):
                hit()
                return f(*a, **k)
            return call

        try:
            fd = os.open(seen, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            for name in WRITES:
                setattr(os, name, hooked(getattr(os, name)))
            sys.stdout, sys.stderr = _Sink(hit, fd), _Sink(lambda: None, os.open(os.devnull, os.O_WRONLY))
            os._exit(main(argv))
        except BaseException:
            os._exit(99)
    deadline = time.monotonic() + 120  # a guard against a hang, not a timing
    while (done := os.waitpid(pid, os.WNOHANG))[0] == 0:
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            raise AssertionError(f"{argv} hung")
        time.sleep(0.005)
    status = done[1]
    if os.WIFSIGNALED(status):
        assert os.WTERMSIG(status) == signal.SIGKILL
        return True
    assert os.WEXITSTATUS(status) == 0, f"{argv} failed unkilled"
    return False


def _reward(parameters: dict) -> float:
    """The robot's measurement: a function of the set's parameters, so a reward filed under the
    wrong set changes the run."""
    return round(sum(v * (k + 1) for k, v in enumerate(parameters.values())) * 1e-3, 12)


class _Person:
    """Someone driving the run: asks until two sets of episode 1 are in hand, tells the second,
    then the first (the optimiser steps), asks for a set of episode 2 and tells it without --id.
    A command that died without showing its result is run again; a set shown twice is the same
    set. ``kill = (k, n)``: the k-th command is killed before its n-th write."""

    def __init__(self, d: Path, capsys, kill: tuple[int, int] | None = None):
        self.d, self.capsys, self.kill, self.issued, self.killed = d, capsys, kill, 0, False

    def run(self, argv: list[str]) -> dict | None:
        self.issued += 1
        if self.kill and self.issued == self.kill[0] + 1:
            seen = self.d.parent / f"{self.d.name}.seen"
            self.killed = _killed_at(argv, self.kill[1], seen)
            text = seen.read_text()
            return json.loads(text) if text.endswith("\n") else None
        assert main(argv) == 0, (self.kill, argv, self.capsys.readouterr().err)
        return json.loads(self.capsys.readouterr().out)

    def until(self, argv: list[str]) -> dict:
        while (out := self.run(argv)) is None:
            pass
        return out

    def tell(self, ident: str | None, parameters: dict) -> dict:
        return self.until(["tell", str(self.d), *(["--id", ident] if ident else []), f"--reward={_reward(parameters)!r}", "--json"])

    def session(self) -> list[str]:
        held: dict[str, dict] = {}
        while len(held) < 2:
            out = self.until(["ask", str(self.d), "--json"])
            held.setdefault(out["id"], out["parameters"])
        for ident in reversed(list(held)):
            self.tell(ident, held[ident])
        while (out := self.until(["ask", str(self.d), "--json"]))["episode"] != 2:
            pass
        self.tell(None, out["parameters"])
        return [*held, out["id"]]


def _state(d: Path) -> dict:
    """What a run holds: its files (but the lock), metrics.csv's bytes, the checkpoint and batch."""
    files = sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.name != ".lock")
    read = (lambda name: json.loads((d / name).read_text()) if (d / name).exists() else None)
    return {"files": files, "metrics": (d / "metrics.csv").read_bytes(), "checkpoint": read("checkpoint.json"),
            "pending": read("pending.json")}


def test_a_kill_at_any_write_of_ask_or_tell_loses_duplicates_and_misfiles_nothing(tmp_path, capsys):
    start = tmp_path / "start"
    assert main(["learn", "init", "--out", str(start), *LEARN]) == 0
    capsys.readouterr()
    ref = tmp_path / "ref"
    shutil.copytree(start, ref)
    ids = _Person(ref, capsys).session()
    assert ids == ["1-0", "1-1", "2-0"]
    expected = _state(ref)
    assert expected["checkpoint"]["episodes_done"] == 1 and expected["pending"]["rewards"][0] is not None
    kills = 0
    for k in range(6):  # the six commands of the uninterrupted session
        for n in range(1, 100):
            d = tmp_path / "run"
            shutil.rmtree(d, ignore_errors=True)
            shutil.copytree(start, d)
            person = _Person(d, capsys, kill=(k, n))
            assert person.session() == ids, (k, n)  # the same sets, under the same ids
            got = _state(d)
            assert got == expected, (k, n)  # no reward lost, told twice or filed under another set; no file left
            if not person.killed:
                break
            kills += 1
    assert kills >= 20  # every command had writes to be killed at


def test_a_tell_without_id_is_refused_when_two_sets_are_out(tmp_path, capsys):
    d = tmp_path / "robot"
    assert main(["learn", "init", "--out", str(d), *LEARN]) == 0
    for _ in range(2):
        assert main(["ask", str(d), "--json"]) == 0
    capsys.readouterr()
    assert main(["tell", str(d), "--reward", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err == "mubot tell: error: --id: 2 sets are out (1-0, 1-1); say which with --id\n"
    assert json.loads((d / "pending.json").read_text())["rewards"] == [None, None]


def test_an_ask_whose_output_fails_hands_the_same_set_out_again(tmp_path, capsys):
    d = tmp_path / "robot"
    assert main(["learn", "init", "--out", str(d), *LEARN]) == 0
    with open("/dev/full", "w") as full:
        p = subprocess.run([sys.executable, "-m", "mubot", "ask", str(d)], stdout=full, stderr=subprocess.PIPE, text=True,
                           env={**os.environ, "PYTHONPATH": str(Path(mubot.__file__).parents[1])})
    assert p.returncode == 2 and p.stderr == "mubot ask: error: stdout: No space left on device\n"
    assert json.loads((d / "pending.json").read_text())["asked"] == [False, False]  # never shown: not out
    capsys.readouterr()
    assert main(["ask", str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["id"] == "1-0"
    assert main(["tell", str(d), "--reward", "0.5"]) == 0  # the one set out: filed under 1-0
    assert json.loads((d / "pending.json").read_text())["rewards"] == [0.5, None]
