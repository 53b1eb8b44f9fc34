"""Which parameter vector a training reports as its answer (issue 22: a simulated number is a
result only if it moves by less than the tolerance at a quarter of the time step).

The answer is the optimiser's final mean, unless that mean's gait does not hold at dt/4. An
optimiser can end on such a gait without any integration error to blame: ``thesis-trial1-pgpe``
seed 7 ends on a chaotic gait (a body pose perturbed by 1e-9 rad separates to 0.1 rad within
16 s at 2 ms and at 0.25 ms alike; the speed over successive 3 s windows wanders between 0.21 and
0.26 m/s at every step), so its speed over the reward's window is 0.2525 m/s at 2 ms and 0.2247
at 0.5 ms: no step makes that number converge. The means of the episodes before it hold
(0.2542 m/s at 2 ms and 0.5 ms alike for episode 67's, 0.2762 for episode 63's).

With ``[verification] fallback = N`` (default 10) the final mean is re-simulated from rest (with
the run's soft start) at dt and dt/4; when it moves by more than ``tolerance``, so are the means
of the last N episodes (metrics.csv's ``mu_*`` columns: the distributions those episodes sampled
from), and of those that hold, the one of highest reward at dt is the answer (the newest among
equals). Every candidate's figure is a deterministic simulation that holds at dt/4, so the choice
is a verified evaluation, not a noisy one; the newest holding mean alone can be far slower than
the run's last gaits (a 20-generation morphology run's: 0.151 m/s against its final mean's 0.286).
When none holds, the final mean stands and its verification flags it. ``final.json``'s
``answer`` block says which it is::

    {"source": "final mean" | "mean of episode K", "episode": K or null,
     "final_mean": {"speeds_m_s": [v(dt), v(dt/4)], "dt_change": …},   # only when it fell back
     "tried": number of episode means re-simulated, "held": how many of them hold}

Each check costs one rollout at dt and one at dt/4 (five rollouts' time); the history is checked
only when the final mean fails, in one batch.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .verify import relative_change

__all__ = ["Speeds", "choose_answer", "moved"]

#: ``speeds(X, dt)``: (speeds m/s (B,), rewards (B,), failed (B,): diverged, or a body the rules
#: refuse) of the rows of X from rest at step dt
Speeds = Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def moved(v_dt: np.ndarray, v_dt4: np.ndarray, bad_dt: np.ndarray, bad_dt4: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """(relative change |v(dt) − v(dt/4)| / max(|v(dt/4)|, 1 mm/s), whether each row fails as
    an answer: the change above ``tolerance``, or a rollout that failed at either step)."""
    change = relative_change(v_dt, v_dt4)
    return change, (change > tolerance) | np.asarray(bad_dt, bool) | np.asarray(bad_dt4, bool)


def _check(speeds: Speeds, X: np.ndarray, dt: float, tolerance: float) -> tuple[np.ndarray, ...]:
    """(v(dt), v(dt/4), reward at dt, relative change, fails) of the rows of X."""
    v1, r1, d1 = speeds(X, dt)
    v4, _, d4 = speeds(X, dt / 4)
    change, fails = moved(np.asarray(v1, float), np.asarray(v4, float), d1, d4, tolerance)
    return np.asarray(v1, float), np.asarray(v4, float), np.asarray(r1, float), change, fails


def choose_answer(final_mean: np.ndarray, means: np.ndarray, episodes: np.ndarray, speeds: Speeds, dt: float,
                  tolerance: float, fallback: int) -> tuple[np.ndarray, dict[str, Any]]:
    """(the answer's parameter vector, the ``answer`` block): ``final_mean`` (d,) if it holds at
    dt/4 or ``fallback`` is 0, else of the last ``fallback`` rows of ``means`` (E, d), the means
    episodes ``episodes`` (E,) sampled from, oldest first, the one that holds with the highest
    reward at dt (the newest among equals); the final mean when none holds."""
    final_mean = np.asarray(final_mean, dtype=float)
    block: dict[str, Any] = {"source": "final mean", "episode": None, "tried": 0}
    if fallback == 0:
        return final_mean, block
    v1, v4, _, change, fails = _check(speeds, final_mean[None], dt, tolerance)
    if not fails[0]:
        return final_mean, block
    block["final_mean"] = {"speeds_m_s": [float(v1[0]), float(v4[0])], "dt_change": float(change[0])}
    cand = np.asarray(means, dtype=float)[-fallback:][::-1]  # newest first
    eps = np.asarray(episodes)[-fallback:][::-1]
    block.update(tried=int(cand.shape[0]), held=0)
    if not cand.shape[0]:
        return final_mean, block
    _, _, reward, _, fails = _check(speeds, cand, dt, tolerance)
    ok = np.flatnonzero(~fails)
    block["held"] = int(ok.size)
    if not ok.size:
        return final_mean, block
    i = int(ok[np.argmax(reward[ok])])  # argmax takes the first, the newest, among equals
    block.update(source=f"mean of episode {int(eps[i])}", episode=int(eps[i]))
    return cand[i].copy(), block
