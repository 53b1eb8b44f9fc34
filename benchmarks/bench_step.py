"""The step's cost by part, this tree against a baseline commit in one run:
``python benchmarks/run.py step [--quick]`` (``MUBOT_BENCH_BASELINE``: the commit compared
against; default the tree before issue 25's work; ``none``: this tree alone).

Each source tree is measured by ``step_probe.py`` in its own process (the baseline's ``src`` is
exported with ``git archive`` to a cache folder, so its compiled code is kept between runs), the
two alternating, best of three rounds each; times are CPU time of one thread, so the ratio holds
on a shared machine. Rows, per rollout-step of mubot-5 (2 ms, B = 16 rollouts of 11 s):
- one right-hand side (``physics.kernel.accel``) in a compiled loop, and four of them (RK4's);
- the step with the physics alone (a 2 V sine, below the stops and the clip), and what the time
  loop adds around RK4's four right-hand sides (stage bookkeeping, dense output, dispatch,
  recording, event tests);
- what stop events add (a 10 V sine, bench_sim's gait), what trial 1's in-loop CPG adds (its
  kinks located), and trial 1's CPG held at 20 Hz (``thesis-trial1``'s precomputed mode);
- trial 1's CPG solved alone (the precomputed mode's network, per 1 ms step).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
#: main before issue 25 (the performance of the step itself)
DEFAULT_BASELINE = "406d6e0"
ROUNDS = 3


def _baseline_src(ref: str) -> Path | None:
    """The baseline's ``src`` exported to a cache folder (kept: its compiled code stays warm)."""
    try:
        sha = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short=12", ref], check=True, capture_output=True,
                             text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    dest = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "mubot-bench" / sha
    if not (dest / "src" / "mubot").is_dir():
        dest.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(REPO), "archive", sha, "src"], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest / "src"


def _probe(src: Path, quick: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, str(HERE / "step_probe.py")] + (["--quick"] if quick else [])
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
    return json.loads(out.strip().splitlines()[-1])


def _best(src: Path | None, quick: bool, into: dict) -> None:
    if src is None:
        return
    m = _probe(src, quick)
    for k, v in m.items():
        into[k] = min(into.get(k, v), v)


def _parts(m: dict) -> list[tuple[str, float]]:
    """(what, ns) per part from one tree's measurements (seconds)."""
    if not m:
        return []
    ns = {k: v * 1e9 for k, v in m.items()}
    return [("one right-hand side (accel), compiled loop", ns["rhs"]),
            ("RK4's four right-hand sides", 4 * ns["rhs"]),
            ("step, physics alone (2 V sine)", ns["physics"]),
            ("  of it: the time loop around the four right-hand sides", ns["physics"] - 4 * ns["rhs"]),
            ("step with stop events (10 V sine)", ns["stops"]),
            ("  of it: the stop-event path (minus physics alone)", ns["stops"] - ns["physics"]),
            ("step with trial 1's in-loop CPG", ns["cpg"]),
            ("  of it: the CPG, its kinks located (minus physics alone)", ns["cpg"] - ns["physics"]),
            ("step with trial 1's CPG held at 20 Hz (thesis-trial1)", ns["held"]),
            ("trial 1's CPG alone, per 1 ms step (precomputed mode)", ns["network"])]


def run(quick: bool = False) -> list[dict]:
    ref = os.environ.get("MUBOT_BENCH_BASELINE", DEFAULT_BASELINE)
    base_src = None if ref.lower() == "none" else _baseline_src(ref)
    now: dict = {}
    base: dict = {}
    for _ in range(1 if quick else ROUNDS):
        _best(REPO / "src", quick, now)
        _best(base_src, quick, base)
    before = dict(_parts(base))
    rows = []
    for what, after in _parts(now):
        b = before.get(what)
        rows.append(dict(what=what, before=b, after=after, baseline=ref))
    return rows


def table(rows: list[dict]) -> str:
    ref = rows[0]["baseline"] if rows else "-"
    out = [f"{'ns per rollout-step (CPU time, one thread)':<60} {ref:>10} {'this tree':>10} {'ratio':>7}"]
    for r in rows:
        b = "-" if r["before"] is None else f"{r['before']:.0f}"
        ratio = "-" if r["before"] is None or r["after"] <= 0 else f"{r['before'] / r['after']:.2f}x"
        out.append(f"{r['what']:<60} {b:>10} {r['after']:>10.0f} {ratio:>7}")
    return "\n".join(out)
