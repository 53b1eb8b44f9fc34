"""Maneuverability: the CPG's steering asymmetry turns the body the documented way, a mirrored
asymmetry mirrors the path, the heading controller settles on its command, the turning reward
terms compute what they say, and mubot/Reach-v0 follows the Gymnasium API."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mubot  # noqa: F401  (registers the environments)
from mubot.cli.main import main
from mubot.control import HeadingPD, step_response, steer_heading
from mubot.cpg import ParameterSpace, cpg_rollout, load_cpg
from mubot.cpg.network import steer_factors
from mubot.errors import ConfigError
from mubot.rewards import Reward, RewardTerm
from mubot.robot import load_robot
from mubot.sim import SimConfig, sine, simulate
from mubot.sim.recording import body_heading


def _rollout(robot: str, cpg: str, steer: float, mirror: bool = False, duration: float = 20.0):
    spec = load_cpg(cpg).resized(load_robot(robot).n_joints)
    net = replace(spec.network, steer=steer)
    if mirror:  # neuron 1 <-> neuron 2 of every module: the mirror image of the initial state
        net = replace(net, x0=np.asarray(net.x0).reshape(-1, 2)[:, ::-1].ravel(),
                      xa0=np.asarray(net.xa0).reshape(-1, 2)[:, ::-1].ravel())
    space = ParameterSpace(net, spec.space.layout, spec.space.bounds)
    return cpg_rollout(robot, space, space.defaults()[None], SimConfig(duration=duration, record_rate=50.0)).recording


def test_steer_factors_split_the_tonic_input():
    np.testing.assert_allclose(steer_factors(np.array([0.1, -0.2])), [1.1, 0.9, 0.8, 1.2])
    with pytest.raises(ConfigError, match="cpg.steer: expected -1 < steer < 1"):
        replace(load_cpg("wave").network, steer=1.0)


@pytest.mark.parametrize("robot, cpg", [("mubot-5", "wave"), ("eel-tapered", "wave"), ("eel-tapered", "thesis-table-4-1")])
def test_positive_steer_turns_left(robot, cpg):
    rates = {st: float(_rollout(robot, cpg, st).metrics((10.0, 20.0))["mean_yaw_rate_rad_s"][0]) for st in (-0.08, 0.0, 0.08)}
    assert rates[0.08] > 0.05 and rates[-0.08] < -0.05  # clear turns, left for > 0
    assert abs(rates[0.0]) < 0.25 * min(abs(rates[0.08]), abs(rates[-0.08]))  # straight without steer


def test_mirrored_steer_mirrors_the_path():
    a = _rollout("mubot-5", "wave", 0.1, duration=11.0)
    b = _rollout("mubot-5", "wave", -0.1, mirror=True, duration=11.0)
    np.testing.assert_allclose(a.q[0, :, 0], b.q[0, :, 0], atol=1e-5)  # x the same
    np.testing.assert_allclose(a.q[0, :, 1], -b.q[0, :, 1], atol=1e-5)  # y mirrored
    np.testing.assert_allclose(a.q[0, :, 2:], -b.q[0, :, 2:], atol=1e-5)  # yaws mirrored
    assert a.q[0, -1, 1] > 0.1  # and it did turn (left)


def test_heading_controller_settles_on_its_command():
    for target in (90.0, -45.0):
        run = steer_heading("mubot-5", "wave", math.radians(target), duration=30.0)
        resp = step_response(run, math.radians(target))
        assert resp["steady_error_deg"] < 5.0 and resp["settling_time_s"] < 25.0, resp
        late = run.recording.t >= 25.0
        psi = np.degrees(np.unwrap(body_heading(run.recording.q[0])))[late]
        assert np.abs(psi - target).max() < 5.0  # held within 5° after settling, wiggle included
        assert np.abs(run.steer).max() <= HeadingPD().limit + 1e-12
    with pytest.raises(ConfigError, match="heading.kp: must be >= 0"):
        HeadingPD(kp=-1.0)


def test_turning_reward_terms():
    rec = _rollout("mubot-5", "wave", 0.1, duration=11.0)
    m = rec.metrics((5.0, 11.0))
    psi = np.unwrap(body_heading(rec.q[0]))
    i0 = int(np.argmin(np.abs(rec.t - 5.0)))
    assert m["mean_yaw_rate_rad_s"][0] == pytest.approx((psi[-1] - psi[i0]) / 6.0)
    target = (0.3, 0.4)
    r = Reward((RewardTerm("yaw_rate", 2.0, (5.0, 11.0)), RewardTerm("distance_to_target", -1.0, target=list(target)),
                RewardTerm("heading_error", -1.0, target=math.pi), RewardTerm("speed_shortfall", -1.0, unit="m/s", target=1.0)))
    parts = r.term_values(lambda w: rec.metrics(w), 4)
    assert parts[0][0] == pytest.approx(2 * m["mean_yaw_rate_rad_s"][0])
    assert parts[1][0] == pytest.approx(-math.hypot(rec.q[0, -1, 0] - 0.3, rec.q[0, -1, 1] - 0.4))
    final = float(body_heading(rec.q[0, -1]))
    assert parts[2][0] == pytest.approx(-abs((final - math.pi + math.pi) % (2 * math.pi) - math.pi))
    assert parts[3][0] == pytest.approx(-(1.0 - rec.metrics()["path_speed_m_s"][0]))
    for bad, msg in ((dict(type="yaw_rate", target=1.0), "this term takes no target"),
                     (dict(type="distance_to_target"), "missing; expected a point"),
                     (dict(type="speed_shortfall", target=-1.0), "must be >= 0")):
        with pytest.raises(ConfigError, match=msg):
            RewardTerm(**bad)


def test_path_speed_of_a_straight_gait_is_its_speed():
    rec = simulate("mubot-5", sine(15.0, 8.0, 1.3), SimConfig(duration=11.0, record_rate=50.0))
    m = rec.metrics((5.0, 11.0))
    assert m["path_speed_m_s"][0] == pytest.approx(np.hypot(m["mean_forward_speed_m_s"][0], m["mean_lateral_speed_m_s"][0]), rel=0.02)


def test_turn_trial_learns_steering(tmp_path, capsys):
    assert main(["train", "turn-trial", "--episodes", "2", "--set", "optimizer.rollouts=6", "--out", str(tmp_path / "t"),
                 "--quiet", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    final = json.loads((tmp_path / "t" / "final.json").read_text())["final"]
    assert "steer" in final["parameters"] and -0.13 <= final["parameters"]["steer"] <= 0.13
    assert s["final_reward"] == pytest.approx(final["reward"])


def test_simulate_heading_from_the_cli(tmp_path, capsys):
    assert main(["simulate", "--cpg", "wave", "--heading", "60", "--duration", "20", "--json"]) == 0
    h = json.loads(capsys.readouterr().out)
    assert h["heading"]["command_deg"] == 60.0 and abs(h["heading"]["final_heading_deg"] - 60.0) < 5.0
    assert abs(math.degrees(h["final_heading_rad"]) - 60.0) < 10.0
    assert main(["simulate", "--heading", "60"]) == 2
    assert "--heading: needs --cpg" in capsys.readouterr().err


@pytest.mark.parametrize("action", ["voltages", "cpg-steer"])
def test_reach_env_follows_the_api(action):
    env = gym.make("mubot/Reach-v0", action=action)
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 600  # 30 s at 20 Hz
    obs, info = env.reset(seed=3)
    assert np.hypot(info["target_x"], info["target_y"]) == pytest.approx(obs[-1 - (action == "cpg-steer")])
    with pytest.raises(ConfigError, match="action: expected one of voltages, cpg-steer"):
        gym.make("mubot/Reach-v0", action="fins")


def test_reach_pd_beats_random_and_steers_towards_the_target():
    from mubot.envs.tasks import ReachPD

    pd = ReachPD()
    obs = np.zeros(15)
    obs[-4:-1] = [0.0, 0.3, 0.3]  # a target straight to the left
    assert pd(obs)[0, 0] > 0
    env = gym.make("mubot/Reach-v0", action="cpg-steer")
    rng = np.random.default_rng(0)
    hits = {"pd": 0, "random": 0}
    for name, policy in (("pd", lambda o: pd(o)[0]), ("random", lambda o: rng.uniform(-1, 1, size=1).astype(np.float32))):
        for k in range(10):
            obs, _ = env.reset(seed=k)
            done = False
            while not done:
                obs, r, term, trunc, info = env.step(policy(obs))
                done = term or trunc
            hits[name] += bool(info["is_success"])
    # pure pursuit reaches most targets; those beside the head, inside its turning circle (radius
    # ~3 body lengths), it circles (docs/results.md: the success rates over 100 targets)
    assert hits["pd"] >= 5 and hits["pd"] > hits["random"] + 2


def test_turning_radius_from_speed_and_yaw_rate_matches_a_circle_fit():
    rec = _rollout("mubot-5", "wave", 0.12, duration=20.0)
    late = rec.t >= 10.0
    xy = rec.q[0, late, :2]
    A = np.c_[2 * xy, np.ones(len(xy))]
    cx, cy, c = np.linalg.lstsq(A, (xy**2).sum(axis=1), rcond=None)[0]  # least-squares circle (Kåsa)
    radius = math.sqrt(c + cx**2 + cy**2)
    m = rec.metrics((10.0, 20.0))
    # within 4 %: a steered wave is not quite a circle (its radius drifts as the body settles)
    assert m["path_speed_m_s"][0] / m["mean_yaw_rate_rad_s"][0] == pytest.approx(radius, rel=0.04)
