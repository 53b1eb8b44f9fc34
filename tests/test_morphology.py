"""benchmarks/morphology.py's robust rows (``--robust``): the configuration it trains, the speed it
reports (from rest, not the mean over the objective's starts) and the counts its table prints."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
import morphology  # noqa: E402  (the study's rows and tables)


def _run(seed: int, rest: float, over_starts: float, dt4: float, change: float) -> dict:
    """A cached row as ``morphology._cached`` writes it: ``speed`` final.json's (over the starts)."""
    return {"seed": seed, "speed": over_starts, "cot": 100.0 + seed, "mass_kg": 0.1,
            "verification": {"speeds_m_s": [rest, rest, dt4], "start_speeds_m_s": [rest, rest * (1 + change)],
                             "start_change": change, "start_sensitive": change > 0.01}}


def test_the_robust_rows_train_codesign_trial1_on_two_starts_under_another_cache_key():
    plain = morphology._config([("seed", 3)], "codesign-trial1")
    robust = morphology._config([*morphology.ROBUST, ("seed", 3)], "codesign-trial1")
    assert (plain.evaluation.starts, robust.evaluation.starts) == (1, 2)
    assert robust.design.body == plain.design.body  # the same body box: only the objective differs
    digest = [hashlib.sha256(c.to_toml().encode()).hexdigest()[:12] for c in (plain, robust)]
    assert digest[0] != digest[1]
    assert len(morphology.SEEDS) == len(morphology.ROBUST_SEEDS) == 8


def test_from_rest_reports_the_answer_from_rest_not_the_mean_over_starts():
    row = morphology.from_rest(_run(0, rest=0.54, over_starts=0.50, dt4=0.54, change=0.002))
    assert (row["speed"], row["speed_over_starts"]) == (0.54, 0.50)


def test_the_robust_table_counts_dt4_movers_and_start_sensitive_seeds():
    # from rest 0.1, 0.2, 0.3, 0.4: median 0.25, quartiles 0.175 and 0.325 (linear interpolation);
    # each run's perturbed starts are at rest's speed and above, so the slowest start is its speed;
    # seed 1 moves 4.8 % at dt/4 (0.01 of its 0.21 there), seeds 2 and 3 swim 3 % and 20 % away from a perturbed start
    runs = [_run(0, 0.1, 0.9, 0.1, 0.0), _run(1, 0.2, 0.9, 0.21, 0.004), _run(2, 0.3, 0.9, 0.3, 0.03),
            _run(3, 0.4, 0.9, 0.4, 0.2)]
    row = {"factor": "co-design", "value": "robust", "runs": [morphology.from_rest(r) for r in runs]}
    line = morphology.robust_markdown([row, {**row, "value": "empty", "runs": []}]).splitlines()
    cellz = [c.strip() for c in line[2].split("|")[1:-1]]
    assert cellz == ["robust", "4", "0.25 [0.175–0.325]", "0.1 (seed 0)", "4.8 %", "1 of 4", "2 of 4", "1.7 % [20 %]",
                     "0.2500 [0.1000]"]
    assert line[3].startswith("| empty | 0 |")
    assert morphology.cells(row)["sensitive"] == "2 of 4"
