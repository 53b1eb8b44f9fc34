"""Run directories written by the previous release (0.2.0, tests/fixtures/release-0.2.0: one
episode of 3 rollouts of 4 s, made with ``mubot train`` and ``mubot learn init`` + ``mubot ask``)
under this one: a PGPE run resumes from its saved state (its random stream moves from the state
into the checkpoint's key), a learn run's open batch is told and stepped and the next batch is
the one 0.2.0 itself asks (learn-pgpe-episode-2.json, made by 0.2.0), and a CMA-ES checkpoint
(a pycma pickle) is refused in one line, unread."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from mubot.cli.main import main
from mubot.train.rundir import read_metrics

FIXTURES = Path(__file__).parent / "fixtures" / "release-0.2.0"


def _copy(name: str, tmp_path: Path) -> Path:
    return Path(shutil.copytree(FIXTURES / name, tmp_path / name))


def test_a_pgpe_run_resumes_from_its_state(tmp_path, capsys):
    d = _copy("train-pgpe", tmp_path)
    old = json.loads((d / "checkpoint.json").read_text())["state"]
    assert main(["train", "--resume", str(d), "--episodes", "3", "--quiet"]) == 0
    m = read_metrics(d)
    assert m["episode"].tolist() == [1, 2, 3]
    names = [c[3:] for c in m if c.startswith("mu_")]
    assert [m[f"mu_{n}"][1] for n in names] == old["mu"]  # episode 2 sampled around the saved mean
    assert [m[f"sigma_{n}"][1] for n in names] == old["sigma"]
    ck = json.loads((d / "checkpoint.json").read_text())
    assert ck["key"]["bit_generator"] == "PCG64" and "rng" not in ck["state"]  # the stream moved into the key


def test_a_learn_run_with_an_open_batch_is_told_and_stepped(tmp_path, capsys):
    d = _copy("learn-pgpe", tmp_path)
    pending = json.loads((d / "pending.json").read_text())
    assert main(["tell", str(d), "--id", "1-0", "--reward", "0.5"]) == 0
    capsys.readouterr()
    for i in (1, 2):
        assert main(["ask", str(d), "--json"]) == 0
        asked = json.loads(capsys.readouterr().out)
        assert asked["id"] == f"1-{i}" and list(asked["parameters"].values()) == pending["X"][i]  # the batch it had asked
        assert main(["tell", str(d), "--id", asked["id"], "--reward", str(0.1 * i), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["stepped"] is (i == 2)
    assert main(["ask", str(d), "--json"]) == 0
    asked = json.loads(capsys.readouterr().out)
    # the next batch is the one 0.2.0 asks after the same tells: its random stream went on unbroken
    expect = json.loads((FIXTURES / "learn-pgpe-episode-2.json").read_text())
    assert asked["id"] == "2-0" and list(asked["parameters"].values()) == expect["X"][0]
    assert json.loads((d / "pending.json").read_text())["X"] == expect["X"]


def test_a_pycma_checkpoint_is_refused_in_one_line_and_not_unpickled(tmp_path, capsys, monkeypatch):
    import pickle

    def refuse(*args, **kwargs):
        raise AssertionError("unpickled")

    monkeypatch.setattr(pickle, "loads", refuse)
    d = _copy("train-cmaes", tmp_path)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    capsys.readouterr()
    assert main(["train", "--resume", str(d), "--episodes", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "checkpoint.json" in err and "pycma pickle" in err and "not read" in err
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before  # nothing written
    assert main(["report", str(d), "--json"]) == 2
    assert "pycma pickle" in capsys.readouterr().err
