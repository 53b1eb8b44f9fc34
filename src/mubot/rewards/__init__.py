"""Rollout rewards as weighted sums of named terms computed from a recording.

Terms (``type``; all means exact over the term's window, default the whole rollout: [start, end]
in s from the rollout's start, or from its end when both are <= 0, [-3, 0] being the final 3 s):

  forward_velocity   mean head velocity along x, v̄_x (eq. 3.2)
  lateral_drift      |v̄_y|, the magnitude of the mean lateral head velocity (eq. 5.1, a penalty
                     when its weight is negative)
  final_x            x of the head at the end of the rollout, m (eq. 5.1)
  speed_per_power    v̄_x / P̄_in,total (eq. 5.1), P̄ the mean Joule power of all actuators, W
  power              P̄_in,total, W
  power_per_actuator P̄_in,total / number of actuators, W
  yaw_rate           mean yaw rate of the body heading, rad/s (> 0 turning left)
  heading_error      |final heading − target| wrapped to [0, π], rad (target: the commanded
                     heading, rad; a penalty when its weight is negative)
  distance_to_target distance of the head's final position to target = [x, y], m
  speed_shortfall    max(0, target − path speed), the path speed's deficit below a minimum
                     (target, m/s), in the term's unit (a penalty: "turn, but keep swimming")
  transport_efficiency  m v̄_x / P̄_in,total, kg m/J: the reciprocal of the cost of transport
                     P̄/(m v̄) in J/(kg m), m the body's mass (each rollout's own in a body
                     search); 0 where no power is drawn (maximised, it minimises the cost of transport)
  power_over_budget  max(0, P̄_in,total − target), W above a power budget (target, W; a penalty:
                     with forward_velocity, "speed at a power budget")

Velocities are in the term's ``unit``: ``mm/s`` (eq. 3.2: "v_x,head ... in millimeters-per-second",
the default) or ``m/s``. A reward is Σ weight × term; ``speed_per_power`` takes the two weights of
Table 5-2, velocity and power: (w_v v̄_x) / (w_P P̄).

Presets (``REWARD_PRESETS``; ``turn`` is this project's, for the maneuverability the thesis
names as the robot's goal):
  thesis-trial1  0.01 × v̄_x [mm/s] over the final 3 s of 11 s (eq. 3.2, Table 5-1);
  thesis-trial2  eq. 5.1 with Table 5-2's weights over the whole 20 s:
                 (0.001 v̄_x[mm/s]) / (1.0 P̄[W]) − 3.0 |v̄_y|[mm/s] + 5.0 x_fin[m].
The thesis leaves eq. 5.1's units open. We keep its eq. 3.2 unit for velocities, mm/s, so that
0.001 × v̄_x is the speed in m/s, and SI for position (m) and power (W). With its own results
(0.160 m/s, 1.29 W per actuator, 20 s) the terms are then 0.031 (speed per power), 16 (final
position) and −3 per mm/s of drift: the drift penalty is of the order of the position reward for
a drift of a few mm/s, which is how the thesis describes it working ("the penalty was successful
in correctly quantifying the MUBot's deviation from a straight trajectory"); in m/s it would be
a thousand times weaker than the position term and could not have.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, check_choice, check_keys, check_number

__all__ = ["RewardTerm", "Reward", "absolute_window", "REWARD_PRESETS", "reward_from_spec", "TERMS"]

#: the terms that take a target, and what it is
TARGETS = {"heading_error": "a heading in rad", "distance_to_target": "a point [x, y] in m",
           "speed_shortfall": "a minimum path speed in m/s", "power_over_budget": "a power budget in W"}
UNITS = {"mm/s": 1000.0, "m/s": 1.0}

#: a term's function: (the term, the metrics of its window — :func:`mubot.sim.recording.window_metrics`
#: — and the number of actuators) → its weighted value per rollout
TermFunction = Callable[["RewardTerm", dict[str, np.ndarray], int], np.ndarray]


def forward_velocity(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * UNITS[term.unit] * m["mean_forward_speed_m_s"]


def lateral_drift(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * UNITS[term.unit] * np.abs(m["mean_lateral_speed_m_s"])


def final_x(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * m["final_x_m"]


def speed_per_power(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    p = m["total_power_w"]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p > 0, (term.weight * UNITS[term.unit] * m["mean_forward_speed_m_s"]) / (term.power_weight * p), 0.0)


def power(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * m["total_power_w"]


def power_per_actuator(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * m["total_power_w"] / n_joints


def yaw_rate(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * m["mean_yaw_rate_rad_s"]


def heading_error(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * np.abs(np.angle(np.exp(1j * (m["final_heading_rad"] - term.target))))


def distance_to_target(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * np.hypot(m["final_x_m"] - term.target[0], m["final_y_m"] - term.target[1])


def speed_shortfall(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * UNITS[term.unit] * np.maximum(0.0, term.target - m["path_speed_m_s"])


def transport_efficiency(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    p = m["total_power_w"]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p > 0, term.weight * m["body_mass_kg"] * m["mean_forward_speed_m_s"] / p, 0.0)


def power_over_budget(term: RewardTerm, m: dict[str, np.ndarray], n_joints: int) -> np.ndarray:
    return term.weight * np.maximum(0.0, m["total_power_w"] - term.target)


#: every reward term, by the name a ``[reward]`` table gives as its ``type`` (the module
#: docstring says what each is, in which unit)
TERMS: dict[str, TermFunction] = {
    "forward_velocity": forward_velocity,
    "lateral_drift": lateral_drift,
    "final_x": final_x,
    "speed_per_power": speed_per_power,
    "power": power,
    "power_per_actuator": power_per_actuator,
    "yaw_rate": yaw_rate,
    "heading_error": heading_error,
    "distance_to_target": distance_to_target,
    "speed_shortfall": speed_shortfall,
    "transport_efficiency": transport_efficiency,
    "power_over_budget": power_over_budget,
}


def absolute_window(window: tuple[float, float] | None, duration: float) -> tuple[float, float] | None:
    """A term's window in s from the rollout's start: one that counts from the end (both bounds
    <= 0, e.g. (-3, 0), the final 3 s) is moved by ``duration`` (s)."""
    if window is None or window[0] >= 0:
        return window
    return (duration + window[0], duration + window[1])


@dataclass(frozen=True)
class RewardTerm:
    type: str
    weight: float = 1.0
    window: tuple[float, float] | None = None  # s from the start, or from the end if both <= 0; None: all
    unit: str = "mm/s"
    power_weight: float = 1.0  # speed_per_power only
    target: Any = None  # heading_error: rad; distance_to_target: [x, y] m; speed_shortfall: m/s

    def __post_init__(self) -> None:
        check_choice(self.type, "reward.terms.type", tuple(TERMS))
        self._check_target()
        check_number(self.weight, "reward.terms.weight")
        check_choice(self.unit, "reward.terms.unit", tuple(UNITS))
        check_number(self.power_weight, "reward.terms.power_weight", minimum=0.0, strict_min=True)
        if self.window is not None:
            if len(self.window) != 2:
                raise ConfigError(f"reward.terms.window: expected [start, end] in s, got {self.window!r}")
            a, b = (check_number(v, "reward.terms.window") for v in self.window)
            if not a < b:
                raise ConfigError(f"reward.terms.window: start must be < end, got {list(self.window)!r}")
            if a < 0 < b:
                raise ConfigError(f"reward.terms.window: expected [start, end] s from the start (both >= 0) or from the "
                                  f"end (both <= 0, e.g. [-3, 0]: the final 3 s), got {list(self.window)!r}")

    def _check_target(self) -> None:
        where = f"reward.terms.target ({self.type})"
        if self.type not in TARGETS:
            if self.target is not None:
                raise ConfigError(f"{where}: this term takes no target")
            return
        if self.target is None:
            raise ConfigError(f"{where}: missing; expected {TARGETS[self.type]}")
        if self.type == "distance_to_target":
            if not isinstance(self.target, (list, tuple)) or len(self.target) != 2:
                raise ConfigError(f"{where}: expected {TARGETS[self.type]}, got {self.target!r}")
            object.__setattr__(self, "target", tuple(check_number(v, where) for v in self.target))
        else:
            check_number(self.target, where, minimum=0.0 if self.type in ("speed_shortfall", "power_over_budget") else None)

    def value(self, metrics_at: Callable[[tuple[float, float] | None], dict[str, np.ndarray]], n_joints: int) -> np.ndarray:
        """The weighted term per rollout (its function in :data:`TERMS`); ``metrics_at(window)``
        gives the metrics of :func:`mubot.sim.recording.window_metrics` over a window (it may
        cache them)."""
        return TERMS[self.type](self, metrics_at(self.window), n_joints)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": self.type, "weight": self.weight, "unit": self.unit}
        if self.window is not None:
            d["window"] = list(self.window)
        if self.type == "speed_per_power":
            d["power_weight"] = self.power_weight
        if self.target is not None:
            d["target"] = list(self.target) if isinstance(self.target, tuple) else self.target
        return d


@dataclass(frozen=True)
class Reward:
    terms: tuple[RewardTerm, ...]
    divergence_penalty: float = -1.0  # reward of a rollout that diverged
    name: str = "custom"
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not self.terms:
            raise ConfigError("reward.terms: at least one term is needed")
        check_number(self.divergence_penalty, "reward.divergence_penalty")

    def __call__(self, rec) -> np.ndarray:
        """Reward of each rollout of a :class:`~mubot.sim.Recording` (diverged ones get
        ``divergence_penalty``)."""
        cache: dict = {}

        def metrics_at(window):
            key = absolute_window(tuple(window), float(rec.t[-1])) if window else None
            if key not in cache:
                cache[key] = rec.metrics(key)
            return cache[key]

        return self.evaluate(metrics_at, rec.robot.n_joints, rec.diverged)

    def term_values(self, metrics_at, n_joints: int) -> list[np.ndarray]:
        """Each weighted term per rollout (see :meth:`RewardTerm.value`)."""
        return [t.value(metrics_at, n_joints) for t in self.terms]

    def evaluate(self, metrics_at, n_joints: int, diverged: np.ndarray) -> np.ndarray:
        """Σ of the terms per rollout; ``divergence_penalty`` where a rollout diverged or the
        sum is not finite."""
        r = np.zeros(np.shape(diverged))
        for v in self.term_values(metrics_at, n_joints):
            r = r + v
        return np.where(diverged | ~np.isfinite(r), self.divergence_penalty, r)

    def window(self, duration: float) -> tuple[float, float] | None:
        """The window (s from the start of a ``duration`` s rollout) of the first velocity term,
        for reporting speeds like the reward sees them."""
        for t in self.terms:
            if t.type in ("forward_velocity", "speed_per_power"):
                return absolute_window(t.window, duration)
        return absolute_window(self.terms[0].window, duration)

    def check_duration(self, duration: float) -> None:
        for t in self.terms:
            w = absolute_window(t.window, duration)
            if w is not None and (w[1] > duration + 1e-9 or w[0] < 0):
                raise ConfigError(f"reward.terms.window: {list(t.window)} does not fit in the {duration:g} s rollout")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "divergence_penalty": self.divergence_penalty, "terms": [t.to_dict() for t in self.terms]}


REWARD_PRESETS = {
    "thesis-trial1": Reward(
        (RewardTerm("forward_velocity", 0.01, (-3.0, 0.0), "mm/s"),),
        name="thesis-trial1",
        description="0.01 × mean forward head velocity (mm/s) over the final 3 s (eq. 3.2, Table 5-1)",
    ),
    "thesis-trial2": Reward(
        (
            RewardTerm("speed_per_power", 0.001, None, "mm/s", 1.0),
            RewardTerm("lateral_drift", -3.0, None, "mm/s"),
            RewardTerm("final_x", 5.0),
        ),
        name="thesis-trial2",
        description="eq. 5.1, Table 5-2 weights, over the whole rollout",
    ),
    "turn": Reward(
        (
            RewardTerm("yaw_rate", 1.0, (-6.0, 0.0)),
            RewardTerm("speed_shortfall", -0.02, (-6.0, 0.0), "mm/s", target=0.05),
        ),
        name="turn",
        description="the fastest turn to the left that keeps swimming: yaw rate (rad/s) over the final 6 s, "
                    "less 0.02 per mm/s of path speed below 0.05 m/s",
    ),
}


def reward_from_spec(spec: str | dict[str, Any] | Reward) -> Reward:
    """A reward from a preset name or a ``[reward]`` table."""
    if isinstance(spec, Reward):
        return spec
    if isinstance(spec, str):
        if spec not in REWARD_PRESETS:
            raise ConfigError(f"reward: unknown preset {spec!r}; presets: {', '.join(REWARD_PRESETS)}")
        return REWARD_PRESETS[spec]
    if not isinstance(spec, dict):
        raise ConfigError("reward: expected a preset name or a table")
    check_keys(spec, "reward", ("name", "preset", "terms", "divergence_penalty"))
    if "preset" in spec:
        base = reward_from_spec(spec["preset"])
        terms = base.terms
        name = base.name
    else:
        terms = ()
        name = spec.get("name", "custom")
    if "terms" in spec:
        if not isinstance(spec["terms"], list):
            raise ConfigError("reward.terms: expected an array of tables")
        parsed = []
        for i, t in enumerate(spec["terms"]):
            if not isinstance(t, dict):
                raise ConfigError(f"reward.terms[{i}]: expected a table, got {t!r}")
            check_keys(t, f"reward.terms[{i}]", ("type", "weight", "window", "unit", "power_weight", "target"))
            if "type" not in t:
                raise ConfigError(f"reward.terms[{i}].type: missing; one of {', '.join(TERMS)}")
            w = t.get("window")
            if w is not None and not isinstance(w, list):
                raise ConfigError(f"reward.terms[{i}].window: expected [start, end] in s, got {w!r}")
            parsed.append(RewardTerm(t["type"], t.get("weight", 1.0), tuple(w) if w is not None else None,
                                     t.get("unit", "mm/s"), t.get("power_weight", 1.0), t.get("target")))
        terms = tuple(parsed)
        name = spec.get("name", "custom")
    return Reward(terms, spec.get("divergence_penalty", -1.0), name)
