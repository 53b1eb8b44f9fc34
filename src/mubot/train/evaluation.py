"""How a rollout is scored and an answer checked: the ``[evaluation]`` and ``[verification]``
tables, and the perturbed starts both use.

``[evaluation]`` (the robust objective; defaults: the thesis's, one start from rest, switched on
at once)::

    starts = 1                    # K: each rollout's reward over K starts (start 0 from rest)
    aggregate = "mean"            # or "min": the mean or the worst of the K rewards
    ramp_s = 0.0                  # s: the soft start, the CPG output ramped in over this long
    state_perturbation = 0.05     # standard deviation of each CPG neuron's initial x and x'
    pose_perturbation_rad = 0.05  # rad: standard deviation of each joint's initial angle
    seed = 0                      # of the perturbed starts (the same K starts for every rollout)
    noise = 0.0                   # measurement noise on the rewards the optimiser sees (below)
    noise_reference = 0.0         # reward units: noise is a fraction of it; 0: noise is absolute

``[verification]`` (what every training's answer is checked against at its end, and ``mubot
verify``)::

    starts = 8                    # perturbed starts the answer is re-simulated from
    state_perturbation = 0.05
    pose_perturbation_rad = 0.05
    seed = 1                      # other starts than the objective's: not those it was trained on
    tolerance = 0.01              # the project's rule: a number moving > 1 % is not a result
    fallback = 10                 # when the final mean moves > tolerance at dt/4: the answer is
                                  # the best of the last `fallback` episodes' means that do not
                                  # (0: the final mean stands, flagged; mubot.train.answer)

A perturbed start moves every neuron state of the CPG (x, x', interneurons included) by a normal
deviate of standard deviation ``state_perturbation`` (the states are dimensionless, as in thesis
eq. 2.1) and bends each joint of the body, at rest, to a normal deviate of ``pose_perturbation_rad``
rad clipped to 90 % of its range (the head at the origin, heading along x). Start 0 is always the
unperturbed one, so ``starts = 1`` is the plain rollout from rest.

``noise`` makes a training a stand-in for a noisy robot, to rehearse a physical campaign: every
rollout's reward, as the optimiser is told it (and as metrics.csv's reward columns and the best
rollout so far record it), carries Gaussian noise of standard deviation σ = ``noise`` ×
``noise_reference`` (σ = ``noise`` in reward units when ``noise_reference`` is 0), drawn per
(seed, episode) so a resumed run draws the same (:func:`measured`). Everything the run reports of
its answer (final.json, best.json's evaluation, ``final_speed_m_s``) is re-simulated without it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, check_choice, check_int, check_keys, check_number
from ..robot import Robot

__all__ = ["AGGREGATES", "Perturbation", "EvaluationSettings", "VerificationSettings", "evaluation_from_dict",
           "verification_from_dict", "measured", "perturbed_starts", "aggregate"]

AGGREGATES = ("mean", "min")
#: the largest number of starts a table may ask for
MAX_STARTS = 1000
#: the most episodes' means an answer may fall back on
MAX_FALLBACK = 1000


@dataclass(frozen=True)
class Perturbation:
    """The size of the perturbed starts: ``state`` (σ of each CPG state), ``pose_rad`` (σ of each
    joint angle, rad), and the ``seed`` that draws them."""

    state: float = 0.05
    pose_rad: float = 0.05
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"state_perturbation": self.state, "pose_perturbation_rad": self.pose_rad, "seed": self.seed}


def _perturbation(table: dict, where: str, seed: int) -> Perturbation:
    return Perturbation(
        check_number(table.get("state_perturbation", 0.05), f"{where}.state_perturbation", minimum=0.0, maximum=10.0),
        check_number(table.get("pose_perturbation_rad", 0.05), f"{where}.pose_perturbation_rad", minimum=0.0, maximum=1.0),
        check_int(table.get("seed", seed), f"{where}.seed", minimum=0))


@dataclass(frozen=True)
class EvaluationSettings:
    """``[evaluation]``: K ``starts`` per rollout, their ``aggregate`` (mean or min), the soft
    start ``ramp_s`` (s) and the ``perturbation`` of starts 1..K−1."""

    starts: int = 1
    aggregate: str = "mean"
    ramp_s: float = 0.0
    perturbation: Perturbation = Perturbation()
    noise: float = 0.0
    noise_reference: float = 0.0

    @property
    def noise_sigma(self) -> float:
        """The measurement noise's standard deviation, reward units."""
        return self.noise * self.noise_reference if self.noise_reference > 0 else self.noise

    def to_dict(self) -> dict[str, Any]:
        out = {"starts": self.starts, "aggregate": self.aggregate, "ramp_s": self.ramp_s, **self.perturbation.to_dict()}
        if self.noise or self.noise_reference:  # absent from tables that do not use it
            out.update(noise=self.noise, noise_reference=self.noise_reference)
        return out


@dataclass(frozen=True)
class VerificationSettings:
    """``[verification]``: the answer re-simulated at dt/2 and dt/4 and from ``starts`` perturbed
    starts; a number that moves by more than ``tolerance`` (relative) is flagged."""

    starts: int = 8
    perturbation: Perturbation = Perturbation(seed=1)
    tolerance: float = 0.01
    fallback: int = 10

    def to_dict(self) -> dict[str, Any]:
        return {"starts": self.starts, **self.perturbation.to_dict(), "tolerance": self.tolerance,
                "fallback": self.fallback}


def _table(table: Any, where: str, keys: tuple[str, ...]) -> dict:
    if table is None:
        return {}
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table [{where}], got {table!r}")
    check_keys(table, where, keys)
    return table


def evaluation_from_dict(table: Any) -> EvaluationSettings:
    """The ``[evaluation]`` table (None: the defaults)."""
    t = _table(table, "evaluation", ("starts", "aggregate", "ramp_s", "state_perturbation", "pose_perturbation_rad", "seed",
                                     "noise", "noise_reference"))
    return EvaluationSettings(check_int(t.get("starts", 1), "evaluation.starts", minimum=1, maximum=MAX_STARTS),
                              check_choice(t.get("aggregate", "mean"), "evaluation.aggregate", AGGREGATES),
                              check_number(t.get("ramp_s", 0.0), "evaluation.ramp_s", minimum=0.0, maximum=1.0e3),
                              _perturbation(t, "evaluation", 0),
                              check_number(t.get("noise", 0.0), "evaluation.noise", minimum=0.0, maximum=1.0e6),
                              check_number(t.get("noise_reference", 0.0), "evaluation.noise_reference", minimum=0.0, maximum=1.0e12))


def verification_from_dict(table: Any) -> VerificationSettings:
    """The ``[verification]`` table (None: the defaults)."""
    t = _table(table, "verification", ("starts", "state_perturbation", "pose_perturbation_rad", "seed", "tolerance",
                                       "fallback"))
    return VerificationSettings(check_int(t.get("starts", 8), "verification.starts", minimum=0, maximum=MAX_STARTS),
                                _perturbation(t, "verification", 1),
                                check_number(t.get("tolerance", 0.01), "verification.tolerance", minimum=0.0, strict_min=True,
                                             maximum=1.0),
                                check_int(t.get("fallback", 10), "verification.fallback", minimum=0, maximum=MAX_FALLBACK))


def measured(rewards: np.ndarray, ev: EvaluationSettings, seed: int, episode: int) -> np.ndarray:
    """The rewards of episode ``episode`` (1, 2, …) as a robot with ``ev``'s measurement noise
    reports them: each plus a normal deviate of σ = ``ev.noise_sigma``, from a stream of its own
    seeded by (``seed``, ``episode``); the rewards themselves when there is no noise."""
    r = np.asarray(rewards, dtype=float)
    if ev.noise_sigma == 0:
        return r
    return r + ev.noise_sigma * np.random.default_rng([seed, episode, 0x6E6F6973]).standard_normal(r.shape)


def perturbed_starts(robot: Robot, n_states: int, k: int, p: Perturbation) -> tuple[np.ndarray, np.ndarray]:
    """(CPG state offsets (k, n_states), body poses (k, N + 2) in reduced coordinates) of ``k``
    starts: start 0 unperturbed, the others drawn as the module docstring says."""
    rng = np.random.default_rng(p.seed)
    dz = np.zeros((k, n_states))
    pose = np.zeros((k, robot.n_segments + 2))
    if k > 1:
        lim = robot.joint_limits()
        dz[1:] = p.state * rng.standard_normal((k - 1, n_states))
        phi = p.pose_rad * rng.standard_normal((k - 1, robot.n_joints))
        pose[1:, 3:] = np.clip(phi, 0.9 * lim[:, 0], 0.9 * lim[:, 1])
    return dz, pose


def aggregate(rewards: np.ndarray, metrics: dict[str, np.ndarray], k: int, how: str) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Rollouts of K starts each (rows b·K … b·K + K − 1) reduced to one per rollout: (rewards,
    metrics, the row that stands for each rollout). ``mean``: the mean reward and metrics of the
    K starts (diverged if any start diverged), start 0's row; ``min``: the worst start's reward
    and metrics, its row."""
    r = rewards.reshape(-1, k)
    b = r.shape[0]
    pick = np.argmin(r, axis=1) if how == "min" else np.zeros(b, dtype=int)
    rows = np.arange(b) * k + pick
    if how == "min":
        return r[np.arange(b), pick], {name: v[rows] for name, v in metrics.items()}, rows
    out = {}
    for name, v in metrics.items():
        v2 = np.asarray(v).reshape(b, k)
        out[name] = v2.any(axis=1) if v2.dtype == bool else v2.mean(axis=1)
    return r.mean(axis=1), out, rows
