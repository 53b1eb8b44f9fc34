"""The libraries the field uses for sample-efficient learning, behind the optimiser seam for the
sample-efficiency benchmark only: Optuna's ``GPSampler`` and ``TPESampler`` and BoTorch's noisy
expected improvement (``qLogNoisyExpectedImprovement``, a Gaussian process fitted by gpytorch).

Each searches the box the project's BO searches (``wave-trial1-bo``'s: the CPG's bounds, a log
scale where a positive parameter spans a decade or more), as the same unit cube, in batches of the
preset's 5 rollouts (Optuna: five asks, then five tells; BoTorch: q = 5). The answer — what the
benchmark re-simulates noise-free — is defined as for the project's BO: the observed point of
highest posterior mean under the project's GP, fitted to the same observations
(:class:`mubot.optim.bo.BayesOpt`), so the rows differ only in where they sample. These adapters
hold a library's mutable study or data in their state: they are benchmark drivers, not mubot
optimisers (no checkpoint). Optuna's GPSampler and BoTorch need PyTorch: ``pip install
"mubot[bo-libraries]"`` (CPU torch==2.13.0)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mubot.optim.bo import BayesOpt

SAMPLERS = ("optuna-gp", "optuna-tpe", "botorch-qlognei")


@dataclass(frozen=True)
class LibraryState:
    bo: Any  # the project's BO state fed the same observations: its incumbent is the answer
    study: Any = None  # Optuna's study (mutable)
    trials: tuple = ()  # Optuna trials asked and not yet told
    X: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))  # BoTorch: observations, unit cube
    y: np.ndarray = field(default_factory=lambda: np.empty(0))


class LibrarySampler:
    """``kind`` (one of :data:`SAMPLERS`) over the box of ``bo`` (a :class:`BayesOpt`)."""

    def __init__(self, kind: str, bo: BayesOpt, seed: int):
        if kind not in SAMPLERS:
            raise ValueError(f"kind: expected one of {', '.join(SAMPLERS)}, got {kind!r}")
        self.kind, self.bo, self.seed = kind, bo, seed
        self.d = bo._u0.size

    @property
    def popsize(self) -> int:
        return self.bo.popsize

    def init(self, key: np.random.Generator) -> LibraryState:
        bo_state = self.bo.init(key)
        if self.kind == "botorch-qlognei":
            return LibraryState(bo_state, X=np.empty((0, self.d)))
        import optuna

        optuna.logging.set_verbosity(optuna.logging.ERROR)
        sampler = (optuna.samplers.GPSampler(seed=self.seed) if self.kind == "optuna-gp"
                   else optuna.samplers.TPESampler(seed=self.seed))
        return LibraryState(bo_state, study=optuna.create_study(direction="maximize", sampler=sampler))

    def ask(self, state: LibraryState, key: np.random.Generator) -> tuple[np.ndarray, LibraryState]:
        if self.kind == "botorch-qlognei":
            return self._ask_botorch(state, key)
        import optuna

        space = {f"u{i}": optuna.distributions.FloatDistribution(0.0, 1.0) for i in range(self.d)}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            trials = tuple(state.study.ask(space) for _ in range(self.popsize))
        U = np.array([[t.params[f"u{i}"] for i in range(self.d)] for t in trials])
        return self.bo._to_theta(U), replace(state, trials=trials)

    def _ask_botorch(self, state: LibraryState, key: np.random.Generator) -> tuple[np.ndarray, LibraryState]:
        design = state.bo.design  # the project's BO's initial design (the start, then a Latin hypercube)
        if design.shape[0] >= self.popsize:
            return self.bo._to_theta(design[:self.popsize]), replace(state, bo=replace(state.bo, design=design[self.popsize:]))
        return self.bo._to_theta(_qlognei(state.X, state.y, self.popsize, int(key.integers(2**31 - 1)))), state

    def tell(self, state: LibraryState, x: np.ndarray, f: np.ndarray) -> LibraryState:
        f = np.asarray(f, dtype=float)
        if self.kind != "botorch-qlognei":
            for t, v in zip(state.trials, f):
                state.study.tell(t, float(v))
            new = replace(state, trials=())
        else:
            new = replace(state, X=np.vstack([state.X, self.bo._to_u(x)]), y=np.concatenate([state.y, f]))
        return replace(new, bo=self.bo.tell(state.bo, x, f))

    def mean(self, state: LibraryState) -> np.ndarray:
        return self.bo.mean(state.bo)

    def std(self, state: LibraryState) -> np.ndarray:
        return self.bo.std(state.bo)


def _qlognei(X: np.ndarray, y: np.ndarray, q: int, seed: int) -> np.ndarray:
    """BoTorch's batch of ``q`` points in the unit cube: a SingleTaskGP (its default Matérn-5/2
    ARD kernel, fitted noise) on the standardised rewards, qLogNEI maximised by optimize_acqf."""
    import torch
    from botorch.acquisition.logei import qLogNoisyExpectedImprovement
    from botorch.fit import fit_gpytorch_mll
    from botorch.models import SingleTaskGP
    from botorch.models.transforms.outcome import Standardize
    from botorch.optim import optimize_acqf
    from gpytorch.mlls import ExactMarginalLogLikelihood

    torch.manual_seed(seed)
    tx = torch.tensor(X, dtype=torch.float64)
    ty = torch.tensor(y, dtype=torch.float64).unsqueeze(-1)
    model = SingleTaskGP(tx, ty, outcome_transform=Standardize(m=1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        acq = qLogNoisyExpectedImprovement(model, X_baseline=tx, prune_baseline=True)
        bounds = torch.stack([torch.zeros(X.shape[1]), torch.ones(X.shape[1])]).to(torch.float64)
        cand, _ = optimize_acqf(acq, bounds=bounds, q=q, num_restarts=4, raw_samples=256, options={"maxiter": 60})
    return cand.detach().numpy()


def make(kind: str, bo: BayesOpt, seed: int) -> LibrarySampler:
    """The adapter ``kind`` over ``bo``'s box."""
    return LibrarySampler(kind, bo, seed)


__all__ = ["SAMPLERS", "LibrarySampler", "LibraryState", "make"]
