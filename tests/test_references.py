"""benchmarks/references.json, written by ``python benchmarks/run.py references``: its schema, its
figures converged (a quarter of the step moves them < 1 %), the trial-1 reference still what the
simulator gives, and every reference figure the README and docs/*.md quote equal to the file's
as printed.

A quoted figure carries a marker right after it: ``0.395 m/s<!-- ref mubot-5 thesis-trial1 speed_m_s -->``
(``TASK/SPACE`` for one space's entry), and a share of one ``93 %<!-- share 0.369 mubot-5
thesis-trial1 speed_m_s -->`` (0.369 as a percentage of the reference)."""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from mubot.cpg import load_cpg
from mubot.sim import SimConfig, simulate, sine
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.loop import evaluate

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
import bench_warm_start  # noqa: E402  (the benchmarks' marks)
import reference_quotes  # noqa: E402
import sample_efficiency  # noqa: E402

FILE = REPO / "benchmarks" / "references.json"
COMMAND = "python benchmarks/run.py references"
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SPACES = {"sine", "wave", "thesis"}
TASKS = {"thesis-trial1", "thesis-trial2"}
NUMBER = r"(−|-)?(\d[\d,]*(?:\.\d+)?)"
REF = re.compile(NUMBER + r"\s*(?:m/s|V|Hz|rad|W)?\**\s*<!-- ref (\S+) (\S+) (\S+) -->")
SHARE = re.compile(NUMBER + r"\s*%\**\s*<!-- share (\S+) (\S+) (\S+) (\S+) -->")


def _refs() -> dict:
    return json.loads(FILE.read_text(encoding="utf-8"))


def _entries():
    for robot, tasks in _refs().items():
        for task, e in tasks.items():
            yield f"{robot}/{task}", e
            for space, s in e["spaces"].items():
                yield f"{robot}/{task}/{space}", s


def _value(robot: str, where: str, key: str) -> float:
    task, _, space = where.partition("/")
    e = _refs()[robot][task]
    return float((e["spaces"][space] if space else e)[key])


def _printed(sign: str | None, digits: str) -> tuple[float, int]:
    text = digits.replace(",", "")
    return (-1.0 if sign else 1.0) * float(text), len(text.partition(".")[2])


def test_the_schema_is_robot_task_and_one_entry_per_space():
    refs = _refs()
    assert set(refs["mubot-5"]) == TASKS
    for task in TASKS:
        assert set(refs["mubot-5"][task]["spaces"]) == SPACES
    for robot, tasks in refs.items():
        for task, e in tasks.items():
            best = max(e["spaces"].values(), key=lambda s: s["reward"])
            assert {k: v for k, v in e.items() if k not in ("spaces", "robot_sets")} == best, f"{robot}/{task}"
    for where, e in _entries():
        assert isinstance(e["speed_m_s"], float) and isinstance(e["reward"], float), where
        assert isinstance(e["gait"], dict) and e["gait"], where
        assert e["command"] == COMMAND, where
        assert e["space"] in SPACES and e["rollouts"] > 0, where


def test_every_reference_moves_less_than_one_percent_at_a_quarter_of_its_step():
    for where, e in _entries():
        for key in ("speed_m_s", "reward"):
            change = abs(e[key] - e[key + "_dt4"]) / abs(e[key + "_dt4"])
            assert change < 0.01, f"{where} {key}: {e[key]} at {e['dt_s']} s, {e[key + '_dt4']} at a quarter"
        assert math.isclose(e["relative_change_dt4"], max(abs(e[k] - e[k + "_dt4"]) / abs(e[k + "_dt4"])
                                                         for k in ("speed_m_s", "reward")), rel_tol=1e-9), where


def test_no_reference_sits_on_a_search_box_bound_that_is_not_physical():
    for where, e in _entries():
        assert "box" not in e["on_bound"].values(), f"{where}: {e['on_bound']}"
        for name, (lo, hi) in e["box"].items():
            assert lo < hi, where


def test_trial_one_best_known_gait_is_at_least_the_clipped_sine_of_the_issue():
    """A sine commanded at 22 V, 10 Hz, lag 1.35 rad swims 0.3954 m/s at 0.5 ms (issue 22)."""
    assert _refs()["mubot-5"]["thesis-trial1"]["speed_m_s"] >= 0.395


def test_the_trial_one_sine_reference_is_what_the_simulator_gives_now():
    e = _refs()["mubot-5"]["thesis-trial1"]["spaces"]["sine"]
    g = e["gait"]
    rec = simulate("mubot-5", sine(g["amplitude_v"], g["frequency_hz"], g["lag_rad"]),
                   SimConfig(duration=11.0, dt=e["dt_s"], record_rate=10.0), record="minimal")
    speed = float(rec.metrics((8.0, 11.0))["mean_forward_speed_m_s"][0])
    assert speed == pytest.approx(e["speed_m_s"], rel=1e-6)
    assert g["clipped"] == (g["amplitude_v"] > 15.0)


def test_the_trial_one_wave_reference_is_what_the_simulator_gives_now():
    """The wave CPG's entry, a stiff network the time loop splits each step for (h λ <= 0.5): a
    kernel change that moves it fails here, not silently in the docs."""
    e = _refs()["mubot-5"]["thesis-trial1"]["spaces"]["wave"]
    g = e["gait"]
    cfg = resolve(apply_overrides(load_train_config(g["preset"]),
                                  ["evaluation.starts=1", "evaluation.ramp_s=0.0", f"sim.dt_s={g['dt_s']!r}"]))
    ev = evaluate(cfg, np.array([[g[n] for n in cfg.space.names]]))
    assert cfg.cpg.to_table().get("name") == g["cpg"] and cfg.sim.dt == e["dt_s"]
    assert float(ev.metrics["mean_forward_speed_m_s"][0]) == pytest.approx(e["speed_m_s"], rel=1e-6)
    assert float(ev.rewards[0]) == pytest.approx(e["reward"], rel=1e-6)


def _quotes():
    for path in DOCS:
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for m in REF.finditer(line):
                yield f"{path.relative_to(REPO)}:{i}", "ref", m.groups()
            for m in SHARE.finditer(line):
                yield f"{path.relative_to(REPO)}:{i}", "share", m.groups()


def test_docs_quote_the_references_as_the_file_has_them():
    quotes = list(_quotes())
    assert sum(1 for w, _, _ in quotes if w.startswith("README.md")) >= 1
    assert sum(1 for w, _, _ in quotes if w.startswith("docs/results.md")) >= 4
    for where, kind, groups in quotes:
        value, decimals = _printed(groups[0], groups[1])
        if kind == "ref":
            expected = _value(*groups[2:])
        else:
            expected = 100.0 * float(groups[2]) / _value(*groups[3:])
        assert value == round(expected, decimals), f"{where}: {value} printed, the file gives {expected}"


def test_the_quotes_are_regenerated_from_the_file_at_their_printed_decimals():
    """``python benchmarks/references.py --quotes`` rewrites each marked figure from the file."""
    refs = {"r": {"t": {"speed_m_s": 0.39546, "rollouts": 12345, "spaces": {"s": {"reward": -2.5}}}}}
    text = ("a 0.1 m/s<!-- ref r t speed_m_s --> b 7<!-- ref r t rollouts --> c 1,000<!-- ref r t rollouts --> "
            "d −1.00<!-- ref r t/s reward --> e 10.0 %<!-- share 0.2 r t speed_m_s -->")
    assert reference_quotes.requote(text, refs) == ("a 0.4 m/s<!-- ref r t speed_m_s --> b 12345<!-- ref r t rollouts --> "
                                                    "c 12,345<!-- ref r t rollouts --> d −2.50<!-- ref r t/s reward --> "
                                                    "e 50.6 %<!-- share 0.2 r t speed_m_s -->")
    table = "| robot, task | parameter space | speed m/s (at dt/4) | reward | gait |\n| x |"
    assert reference_quotes.retable(f"p\n{table.replace('x', 'old')}\n| older |\n\nq", table) == f"p\n{table}\n\nq"


def test_the_benchmarks_marks_are_the_files():
    refs = _refs()["mubot-5"]
    assert sample_efficiency.BEST_KNOWN == {"thesis-trial1": refs["thesis-trial1"]["spaces"]["thesis"]["reward"],
                                           "wave-trial1": refs["thesis-trial1"]["spaces"]["wave"]["reward"],
                                           "thesis-trial2": refs["thesis-trial2"]["spaces"]["thesis"]["reward"]}
    wave = refs["thesis-trial1"]["spaces"]["wave"]["reward"]
    assert load_train_config("wave-trial1-bo")["evaluation"]["noise_reference"] == wave  # its noise: a share of it
    assert bench_warm_start.REAL_BEST_KNOWN == _refs()["mubot-5-stand-in"]["thesis-trial1"]["spaces"]["thesis"]["reward"]
    assert bench_warm_start.REAL == _refs()["mubot-5-stand-in"]["thesis-trial1"]["robot_sets"]


def test_the_trial_two_warm_start_is_within_two_percent_of_the_files_trial_one_gait():
    """cpg preset thesis-trial1-best (fast-trial2's and thesis-trial2-pgpe's start) holds a trial-1
    gait in Table 4-1's box (the file's best is at u = 43, above that box's 30) that swims within
    2 % of the file's best in the Table 4-1 CPG's space, with Table 4-1's structure, initial state
    and bounds."""
    e = _refs()["mubot-5"]["thesis-trial1"]["spaces"]["thesis"]
    warm, table41 = load_cpg("thesis-trial1-best"), load_cpg("thesis-table-4-1")
    names = warm.space.names
    assert names == table41.space.names
    x = warm.space.defaults()
    assert np.all(x >= table41.space.lower()) and np.all(x <= table41.space.upper())
    cfg = resolve(apply_overrides(load_train_config(e["gait"]["preset"]),
                                  ["evaluation.starts=1", "evaluation.ramp_s=0.0", f"sim.dt_s={e['dt_s']!r}"]))
    reward = float(evaluate(cfg, x[None]).rewards[0])
    assert 0.98 * e["reward"] <= reward <= e["reward"]  # measured 2.8662 against 2.9050
    assert warm.space.lower().tolist() == table41.space.lower().tolist()
    assert warm.space.upper().tolist() == table41.space.upper().tolist()
    strip = ("name", "description", "parameters", "search")
    assert {k: v for k, v in warm.to_table().items() if k not in strip} == \
        {k: v for k, v in table41.to_table().items() if k not in strip}
    for preset in ("fast-trial2", "thesis-trial2-pgpe"):
        assert load_train_config(preset)["cpg"] == "thesis-trial1-best"
