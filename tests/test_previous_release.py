"""Run directories written by the previous release (0.2.0, tests/fixtures/release-0.2.0: one
episode of 3 rollouts of 4 s, made with ``mubot train`` and ``mubot learn init`` + ``mubot ask``)
under this one: a PGPE run resumes exactly as an uninterrupted run of this release goes on (its
random stream moves from the state into the checkpoint's key), a learn run's open batch is told
and stepped, and a CMA-ES checkpoint (a pycma pickle) is refused in one line, unread."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from mubot.cli.main import main
from mubot.train.rundir import read_metrics

FIXTURES = Path(__file__).parent / "fixtures" / "release-0.2.0"
SETS = ["--set", "optimizer.rollouts=3", "--set", "sim.duration_s=4.0"]


def _copy(name: str, tmp_path: Path) -> Path:
    return Path(shutil.copytree(FIXTURES / name, tmp_path / name))


def test_a_pgpe_run_resumes_as_if_this_release_had_written_it(tmp_path, capsys):
    d = _copy("train-pgpe", tmp_path)
    assert main(["train", "--resume", str(d), "--episodes", "3", "--quiet"]) == 0
    assert main(["train", "thesis-trial1", "--episodes", "3", *SETS, "--out", str(tmp_path / "fresh"), "--quiet"]) == 0
    old, new = read_metrics(d), read_metrics(tmp_path / "fresh")
    assert len(old["episode"]) == 3
    for col in new:
        np.testing.assert_array_equal(old[col], new[col], err_msg=col)
    assert "key" in json.loads((d / "checkpoint.json").read_text())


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
    assert main(["ask", str(d), "--json"]) == 0 and json.loads(capsys.readouterr().out)["id"] == "2-0"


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
