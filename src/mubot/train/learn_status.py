"""``mubot learn status``: where a learn run stands, for the person at the tank: rollouts used of
the budget, the incumbent (the optimiser's answer) and, for Bayesian optimisation, the model's
view of it — its predicted reward and uncertainty, the predicted optimum and the incumbent's share
of it, the expected improvement of the next rollout — and the stopping rule: stop when the share
reaches ``until_share`` (BO only: the other optimisers have no model) or the budget is spent."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, check_number
from .external import _load
from .rundir import RunLock

__all__ = ["learn_status"]


def learn_status(run_dir: str | Path, until_share: float | None = None) -> dict[str, Any]:
    """The run's status (see the module docstring); ``stop`` says whether to stop measuring."""
    d = Path(run_dir)
    if until_share is not None:
        until_share = check_number(until_share, "--until-share", minimum=0.0, strict_min=True, maximum=1.0)
    with RunLock(d, create=False):  # a missing run directory is refused, not made
        run = _load(d)
    cfg, opt, state, ck, done = run.cfg, run.opt, run.state, run.ck, run.done
    told = sum(r is not None for r in run.pending["rewards"]) if run.pending else 0
    is_bo = cfg.optimizer_name == "bo"
    if until_share is not None and not is_bo:
        raise ConfigError(f"--until-share: needs a model of the reward (optimizer.name = \"bo\"), this run's is {cfg.optimizer_name!r}")
    budget = cfg.episodes * cfg.optimizer.popsize
    used = (ck["rollouts_done"] if ck else 0) + told
    model = opt.summary(state, np.random.default_rng([cfg.seed, done])) if is_bo else {}
    share = model.get("share", math.nan)
    reasons = []
    if used >= budget:
        reasons.append(f"the budget of {budget} rollouts is spent")
    if until_share is not None and math.isfinite(share) and share >= until_share:
        reasons.append(f"the incumbent's predicted share {share:.3f} >= {until_share:g}")
    return {"run_dir": str(d), "optimizer": cfg.optimizer_name, "episodes_done": done, "episodes": cfg.episodes,
            "rollouts_used": used, "rollouts_budget": budget, "incumbent": cfg.space.as_dict(opt.mean(state)),
            "incumbent_spread": cfg.space.as_dict(opt.std(state)), "best_measured_reward": ck["best"]["reward"] if ck else None,
            **model, "stop": bool(reasons), "stop_reasons": reasons}
