"""Each reward term against its value computed by hand from a recording's arrays, the registry
``TERMS`` as the one list of terms (docstring, checks, errors), and every term usable in the
environments, whose step metrics come from the same function as training's."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mubot.rewards as rewards
from mubot.envs.tasks import SwimTask
from mubot.errors import ConfigError
from mubot.rewards import TERMS, Reward, RewardTerm, reward_from_spec
from mubot.sim import SimConfig, simulate, sine
from mubot.sim.recording import body_heading

TARGETS = {"heading_error": 1.0, "distance_to_target": (0.3, -0.1), "speed_shortfall": 0.5, "power_over_budget": 0.01}


@pytest.fixture(scope="module")
def rec():
    # a sine gait (it drifts and turns a little) and a body at rest: no power, no motion
    return simulate("mubot-5", sine([12.0, 0.0], 4.0, 0.9), SimConfig(duration=6.0, record_rate=20.0))


def _hand(name: str, rec, i: int) -> float:
    """The term (weight 1, m/s, the whole rollout) of rollout ``i``, from the arrays themselves."""
    T = rec.t[-1]
    q, e = rec.q[i], rec.energy[i]
    vx, vy = (q[-1, 0] - q[0, 0]) / T, (q[-1, 1] - q[0, 1]) / T
    p = (e[-1] - e[0]).sum() / T
    psi = np.unwrap(body_heading(q))
    if name == "forward_velocity":
        return vx
    if name == "lateral_drift":
        return abs(vy)
    if name == "final_x":
        return q[-1, 0]
    if name == "speed_per_power":
        return vx / p if p > 0 else 0.0
    if name == "power":
        return p
    if name == "power_per_actuator":
        return p / 4
    if name == "yaw_rate":
        return (psi[-1] - psi[0]) / T
    if name == "heading_error":
        return abs((psi[-1] - 1.0 + math.pi) % (2 * math.pi) - math.pi)
    if name == "distance_to_target":
        return math.hypot(q[-1, 0] - 0.3, q[-1, 1] + 0.1)
    if name == "speed_shortfall":
        # path speed: 1 s chords of the head's path, each corrected to its arc, over the duration
        idx = np.arange(0, len(rec.t), 20)
        chords = np.linalg.norm(np.diff(q[idx, :2], axis=0), axis=1)
        half = 0.5 * np.diff(psi[idx])
        return max(0.0, 0.5 - float((chords / np.sinc(half / np.pi)).sum() / T))
    if name == "transport_efficiency":
        mass = float(np.sum(rec.model.body_mass))  # mubot-5's neutrally buoyant 5 × 17 g
        return mass * vx / p if p > 0 else 0.0
    if name == "power_over_budget":
        return max(0.0, p - 0.01)
    raise AssertionError(f"no hand-computed value for the reward term {name!r}: add it to _hand and HAND_TERMS")


#: the terms this file computes by hand (adding a term to TERMS without its case here fails below)
HAND_TERMS = ("forward_velocity", "lateral_drift", "final_x", "speed_per_power", "power", "power_per_actuator",
              "yaw_rate", "heading_error", "distance_to_target", "speed_shortfall", "transport_efficiency",
              "power_over_budget")


def test_every_reward_term_has_a_hand_computed_case_and_a_docstring_line():
    assert set(HAND_TERMS) == set(TERMS), "a reward term in TERMS needs its case in tests/test_rewards.py"
    doc = rewards.__doc__
    for name in TERMS:
        assert f"\n  {name} " in doc, f"rewards/__init__.py's docstring has no line for {name}"


@pytest.mark.parametrize("name", HAND_TERMS)
def test_reward_term_against_its_value_by_hand(rec, name):
    term = RewardTerm(name, 1.0, unit="m/s", target=TARGETS.get(name))
    got = Reward((term,))(rec)
    for i in (0, 1):
        assert got[i] == pytest.approx(_hand(name, rec, i), rel=1e-9, abs=1e-12)
    weighted = Reward((RewardTerm(name, -2.5, unit="m/s", target=TARGETS.get(name)),))(rec)
    assert weighted[0] == pytest.approx(-2.5 * got[0], rel=1e-12, abs=1e-15)


def test_an_unknown_term_is_one_line_naming_the_terms():
    with pytest.raises(ConfigError) as err:
        reward_from_spec({"terms": [{"type": "speed"}]})
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("reward.terms.type: expected one of ")
    assert msg.endswith("got 'speed'") and all(n in msg for n in TERMS)


def test_every_term_works_in_the_environments():
    task = SwimTask(2)
    task.reset_rows(np.arange(2), np.random.default_rng(0))
    # the task's own two terms first (its info reports them), then every other term
    names = ["forward_velocity", "power_per_actuator"] + [n for n in TERMS if n not in ("forward_velocity", "power_per_actuator")]
    task.reward = Reward(tuple(RewardTerm(n, 1.0, unit="m/s", target=TARGETS.get(n)) for n in names),
                         divergence_penalty=0.0)
    q0, e0 = task.state.q.copy(), task.state.energy.copy()
    _, r, _, _, info = task.step(np.full((2, 4), 0.5))
    q1, e1 = task.state.q, task.state.energy
    parts = task.reward.term_values(lambda w: task._step_metrics(q0, e0), task.nj)
    by_name = dict(zip(names, parts))
    # the step's terms, by hand from its two poses and energies
    assert by_name["forward_velocity"] == pytest.approx((q1[:, 0] - q0[:, 0]) / task.period, rel=1e-12)
    assert by_name["final_x"] == pytest.approx(q1[:, 0], rel=1e-12)
    assert by_name["power_per_actuator"] == pytest.approx((e1 - e0).sum(axis=1) / task.period / 4, rel=1e-12)
    assert by_name["yaw_rate"] == pytest.approx((body_heading(q1) - body_heading(q0)) / task.period, rel=1e-9)
    assert np.all(np.isfinite(r)) and r == pytest.approx(sum(parts), rel=1e-12)
