"""Faults a person meets driving mubot step by step: runs written by the previous release resume,
a changed setting is refused by name."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import tomli_w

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
