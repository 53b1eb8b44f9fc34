"""``mubot learn status``: where a learn run stands, for the person at the tank: rollouts used of
the budget, the incumbent (the optimiser's answer) and, for Bayesian optimisation, the model's
view of it — its predicted reward and uncertainty, the predicted optimum and the incumbent's share
of it, the expected improvement of the next rollout, and an estimate of the rollouts still needed
to reach a target share (``until_share``, or 0.9) — and the stopping rule: stop when the share
reaches ``until_share`` (BO only: the other optimisers have no model) or the budget is spent.

The estimate (``rollouts_to_share``) divides what the incumbent lacks of the target, target ×
predicted optimum − incumbent's predicted reward, by the expected improvement of the next rollout
(reward units), rounded up: the rollouts needed if each kept improving the incumbent by that much.
It is optimistic (the expected improvement shrinks as the model learns the optimum's
neighbourhood), 0 once the share is reached, and None where the model expects no improvement."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, check_number
from .external import _load
from .rundir import RunLock

__all__ = ["learn_status", "rollouts_to_share"]

#: the target share of ``rollouts_to_share`` when no ``until_share`` is given
DEFAULT_TARGET = 0.9


def rollouts_to_share(model: dict[str, float], target: float) -> int | None:
    """Rollouts still needed for the incumbent's predicted reward to reach ``target`` × the
    predicted optimum, at the expected improvement of the next rollout (see the module docstring)."""
    best = model.get("predicted_optimum", math.nan)
    gap = target * best - model.get("incumbent_mean", math.nan)
    ei = model.get("expected_improvement", math.nan)
    if not math.isfinite(gap):
        return None
    if gap <= 1e-12 * abs(best):  # reached (a share told back as the target rounds both ways)
        return 0
    return int(math.ceil(gap / ei)) if math.isfinite(ei) and ei > 0 else None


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
    target = DEFAULT_TARGET if until_share is None else until_share
    if is_bo:
        model.update(target_share=target, rollouts_to_share=rollouts_to_share(model, target))
    reasons = []
    if used >= budget:
        reasons.append(f"the budget of {budget} rollouts is spent")
    if until_share is not None and math.isfinite(share) and share >= until_share:
        reasons.append(f"the incumbent's predicted share {share:.3f} >= {until_share:g}")
    return {"run_dir": str(d), "optimizer": cfg.optimizer_name, "episodes_done": done, "episodes": cfg.episodes,
            "rollouts_used": used, "rollouts_budget": budget, "incumbent": cfg.space.as_dict(opt.mean(state)),
            "incumbent_spread": cfg.space.as_dict(opt.std(state)), "best_measured_reward": ck["best"]["reward"] if ck else None,
            **model, "stop": bool(reasons), "stop_reasons": reasons}
