"""Co-design (issue 27): bodies searched beside the CPG. The base robot's values rebuild the base
robot exactly; no sampled body is below the actuator section; a refused body is a penalised
rollout with its reason; categorical parameters round-trip through checkpoints and --resume bit
for bit; robot_learned.toml reproduces the run's rollout in `mubot simulate` and exports to an
MJCF that MuJoCo loads with the body's mass; bad [search] input is one line (exit 2)."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mubot.cli.main import main
from mubot.cluster.sweep import load_sweep
from mubot.errors import ConfigError
from mubot.physics import Fluid
from mubot.physics.model import model_for
from mubot.robot import PRESETS, load_robot, robot_from_dict
from mubot.report.run_report import load_run_rollout, make_report
from mubot.robot.design import ACTUATOR_DEPTH_M, ACTUATOR_WIDTH_M, SLENDER_FIN_RATIO, body_space_from_dict, constraints_at, on_bound
from mubot.sim import SimConfig, simulate, sine
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.loop import evaluate, train

from .conftest import interrupt_at_episode

REPO = Path(__file__).resolve().parents[1]
SMALL = ["episodes=4", "optimizer.rollouts=6", "sim.duration_s=2.0",
         'reward={terms = [{type = "forward_velocity", weight = 0.01, window = [1.0, 2.0]}]}']
SAME = ("config.toml", "metrics.csv", "checkpoint.json", "best.json", "final.json", "cpg_learned.toml",
        "robot_learned.toml", "robot_best.toml")


def _cfg(*extra: str):
    return resolve(apply_overrides(load_train_config("codesign-trial1"), SMALL + list(extra)))


def _space(body: dict, **kw):
    table = tomllib.loads(PRESETS.source_text("mubot-5"))
    return body_space_from_dict({"body": body, **kw}, table, load_robot("mubot-5"))


def test_the_base_values_rebuild_the_base_robot_exactly():
    sp = _space({"tail.depth_m": [0.03, 0.06], "head.shape": ["blunt", "pointed"], "fin.length_m": [0.0, 0.04]})
    body = sp.body(sp.defaults())
    base = load_robot("mubot-5")
    assert body.robot.segments == base.segments and body.robot.joints == base.joints
    assert np.array_equal(model_for(body.robot, Fluid())[1], model_for(base, Fluid())[1])


def test_taper_law_fin_and_shapes_by_hand():
    sp = _space({"head.depth_m": [0.03, 0.06], "tail.depth_m": [0.03, 0.06], "taper.exponent": [0.5, 2.0],
                 "fin.height_m": [0.01, 0.08], "fin.length_m": [0.0, 0.04], "head.shape": ["blunt", "rounded", "pointed"]})
    # head.depth 0.05, tail.depth 0.03, p = 2, fin 0.06 deep x 0.02 long, head "pointed" (coordinate 2.5)
    r = sp.body(np.array([0.05, 0.03, 2.0, 0.06, 0.02, 2.5])).robot
    joints = [0.05 + (0.03 - 0.05) * (k / 3) ** 2 for k in range(4)]
    assert [s.depth[1] for s in r.segments[:-1]] == pytest.approx(joints, rel=1e-12)
    assert r.segments[0].depth[0] == pytest.approx(0.3 * 0.05) and r.head == "pointed"
    assert r.segments[-1].depth == pytest.approx((0.03, 0.06)) and r.segments[-1].width[1] == pytest.approx(0.003)
    assert r.segments[-1].length == pytest.approx(0.032 + 0.02) and r.length == pytest.approx(0.18)
    # neutral buoyancy: the mass is the water the body displaces (robot/model.py's quadrature)
    assert r.mass() == pytest.approx(1000.0 * sum(s.volume() for s in r.segments), rel=1e-12)


def test_no_sampled_body_is_below_the_actuator_section(rng):
    cfg = _cfg()
    sp = cfg.design.body
    lo, hi = cfg.design.lower(), cfg.design.upper()
    # the optimiser's own samples (a CMA-ES generation) and uniform samples of the whole box
    opt = cfg.make_optimizer()
    X, _ = opt.ask(opt.init(rng), rng)
    X = np.vstack([X, lo + (hi - lo) * rng.random((300, lo.size)), lo, hi])
    for b in cfg.design.bodies(X):
        assert b.robot is not None, b.reason
        segs = b.robot.segments
        for k in range(b.robot.n_joints):
            for w in (segs[k].width[1], segs[k + 1].width[0]):
                assert w >= ACTUATOR_WIDTH_M - 1e-15
            for d in (segs[k].depth[1], segs[k + 1].depth[0]):
                assert d >= ACTUATOR_DEPTH_M - 1e-15
    assert sp.actuator_section and {"head.width_m", "tail.depth_m", "head.shape", "tail.shape"} <= set(sp.names)
    # a box that reaches below the section is refused before any rollout, naming the bound
    with pytest.raises(ConfigError, match=r"^search.body.tail.width_m: lower bound 0.015 m is below the actuator section"):
        _cfg("search.body.tail.width_m=[0.015, 0.04]")


@pytest.mark.parametrize("size", ["length", "volume"])
def test_no_sampled_body_changes_a_held_length_or_volume(rng, size):
    cfg = _cfg(f"search.size={size}", "search.mass=fixed")
    base = load_robot("mubot-5")
    held = base.length if size == "length" else sum(s.volume() for s in base.segments)
    lo, hi = cfg.design.lower(), cfg.design.upper()
    X = np.vstack([lo + (hi - lo) * rng.random((200, lo.size)), lo, hi])
    lengths = set()
    for b in cfg.design.bodies(X):
        r = b.robot
        got = r.length if size == "length" else sum(s.volume() for s in r.segments)
        assert got == pytest.approx(held, rel=1e-12)
        assert r.mass() == pytest.approx(base.mass(), rel=1e-12)  # mass = "fixed" over the held size
        lengths.add(round(r.length, 9))
    assert (len(lengths) == 1) == (size == "length")  # a held volume moves the length
    top = cfg.design.body.body(X[-1, cfg.space.dim:])  # the box's top: the longest, deepest fin
    assert top.robot.segments[-1].depth[1] == pytest.approx(0.08)
    assert f"size.{size}" in constraints_at(cfg.design.body, top)["active"]
    assert cfg.table["search"]["size"] == size and "size" not in _cfg().table["search"]
    with pytest.raises(ConfigError, match=rf"^search.body.length_m: the size constraint is '{size}' \(search.size\) and sets"):
        _space({"length_m": [0.1, 0.2]}, size=size)


def test_the_fins_upper_bound_at_half_the_body_length_is_reported_as_the_slender_body_limit():
    base = load_robot("mubot-5")
    assert SLENDER_FIN_RATIO * base.length == pytest.approx(0.08)  # codesign-trial1's box edge
    for hi, label in ((0.08, "upper (slender-body limit)"), (0.10, "upper (box)")):
        sp = _space({"fin.height_m": [0.01, hi], "tail.depth_m": [0.03, 0.06]})
        assert on_bound(sp, {"fin.height_m": hi, "tail.depth_m": 0.03}) == {
            "fin.height_m": label, "tail.depth_m": "lower (actuator section)"}
        assert on_bound(sp, {"fin.height_m": 0.05, "tail.depth_m": 0.045}) == {}
    sp = _space({"fin.length_m": [0.0, 0.04], "taper.exponent": [0.5, 2.0]})
    assert on_bound(sp, {"fin.length_m": 0.0, "taper.exponent": 0.5}) == {"fin.length_m": "lower (zero)",
                                                                          "taper.exponent": "lower (box)"}


def test_a_refused_body_is_a_penalised_rollout_with_its_reason():
    # ballast down to 1/10,000 of the neutral mass: a density of 0.1 kg/m³, below what the step integrates
    cfg = _cfg("search.mass=free", "search.body.mass_scale=[0.0001, 2.0]")
    i = cfg.design.names.index("mass_scale")
    X = np.repeat(cfg.design.defaults()[None], 2, axis=0)
    X[1, i] = 1e-4
    ev = evaluate(cfg, X)
    assert ev.refused[0] is None and "body.density_kg_m3: must be >= 1" in ev.refused[1]
    assert ev.rewards[1] == cfg.reward.divergence_penalty and ev.rewards[0] != ev.rewards[1]
    assert ev.metrics["mean_forward_speed_m_s"][1] == 0.0 and not ev.metrics["diverged"][1]
    alone = evaluate(cfg, X[:1])  # the valid row's numbers do not depend on its refused neighbour
    assert alone.rewards[0] == ev.rewards[0]


def test_cost_of_transport_uses_each_bodys_own_mass():
    light, heavy = load_robot("mubot-5"), robot_from_dict({**tomllib.loads(PRESETS.source_text("mubot-5")),
                                                             "body": {"segments": 5, "length_m": 0.16, "width_m": 0.022,
                                                                      "depth_m": 0.030, "density_kg_m3": 2000.0}})
    rec = simulate(light, sine([12.0, 12.0], 4.0, 0.9), SimConfig(duration=3.0), variants=[(light, None), (heavy, None)])
    m = rec.metrics((1.0, 3.0))
    for i, r in enumerate((light, heavy)):
        p = m["total_power_w"][i]
        assert m["cost_of_transport_j_per_kg_m"][i] == pytest.approx(p / (r.mass() * m["mean_forward_speed_m_s"][i]), rel=1e-12)
    assert heavy.mass() == pytest.approx(2 * light.mass())


def test_learned_body_reproduces_the_run_in_simulate_and_loads_in_mujoco(tmp_path, capsys):
    d = tmp_path / "run"
    train(_cfg(), d)
    final, best = (json.loads((d / f).read_text()) for f in ("final.json", "best.json"))
    for robot, cpg, want in (("robot_learned.toml", "cpg_learned.toml", final["final"]),
                             ("robot_best.toml", "cpg_best.toml", best["evaluation"])):
        assert main(["simulate", "--robot", str(d / robot), "--cpg", str(d / cpg), "--duration", "2", "--window", "1,2",
                     "--json"]) == 0
        got = json.loads(capsys.readouterr().out)
        assert got["mean_forward_speed_m_s"] == want["speed_m_s"]  # bit for bit
        assert got["mean_power_per_actuator_w"] == want["power_per_actuator_w"]
    assert set(final["final"]["body"]) == set(_cfg().design.body.names)
    assert "actuator_section" in final["final"]["constraints"] and "mass.neutral" in final["final"]["constraints"]["active"]
    # the report draws the body before and after, from the rollout on the learned body
    rep = make_report(d)
    assert "body_outline.png" in rep["files"] and rep["summary"]["constraints active at the learned body"]
    rr = load_run_rollout(d, "learned")
    assert rr.rollout.recording.robot.segments == load_robot(str(d / "robot_learned.toml")).segments
    # mubot animate swims the learned body too: its speed is simulate's on robot_learned.toml
    assert main(["simulate", "--robot", str(d / "robot_learned.toml"), "--cpg", str(d / "cpg_learned.toml"), "--duration", "2",
                 "--window", "0,2", "--json"]) == 0
    whole = json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"]
    assert main(["animate", str(d), "--fps", "2", "--out", str(tmp_path / "swim.gif"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"] == whole
    xml = tmp_path / "learned.xml"
    assert main(["robots", str(d / "robot_learned.toml"), "--export", "mjcf", "--out", str(xml)]) == 0
    model = mujoco.MjModel.from_xml_path(str(xml))
    learned = load_robot(str(d / "robot_learned.toml"))
    assert model.nbody - 1 == learned.n_segments
    assert float(model.body_mass[1:].sum()) == pytest.approx(learned.mass(), rel=1e-9)


def test_categorical_parameters_round_trip_through_checkpoints_and_resume(tmp_path):
    cfg = _cfg()
    train(cfg, tmp_path / "full")
    interrupt_at_episode(cfg, tmp_path / "cut")
    assert main(["train", "--resume", str(tmp_path / "cut"), "--episodes", "4", "--json", "--quiet"]) == 0
    for f in SAME:
        assert (tmp_path / "full" / f).read_bytes() == (tmp_path / "cut" / f).read_bytes(), f
    # the categorical coordinates did vary, and the files name the shapes they decode to
    rows = (tmp_path / "full" / "metrics.csv").read_text().splitlines()
    col = rows[0].split(",").index("mu_head.shape")
    assert len({r.split(",")[col] for r in rows[1:]}) > 1
    best = json.loads((tmp_path / "full" / "best.json").read_text())
    sp = cfg.design.body
    x = best["parameters"]["head.shape"]
    assert best["body"]["head.shape"] == sp.choices["head.shape"][min(int(math.floor(x)), 2)]
    assert load_robot(str(tmp_path / "full" / "robot_best.toml")).head == best["body"]["head.shape"]


@pytest.mark.parametrize("setting, message", [
    ('search.body.head.shape=["blunt", "square"]', "search.body.head.shape: expected one of blunt, rounded, pointed; got 'square'"),
    ("search.body.fin.size_m=[0.0, 0.1]", "search.body: unknown parameter 'fin.size_m'; parameters: length_m, segment.ratio,"),
    ("search.body.mass_scale=[0.5, 2.0]", "search.body.mass_scale: the mass constraint is 'neutral' (search.mass)"),
    ("search.mass=light", "search.mass: expected one of neutral, fixed, free"),
    ("search.size=area", "search.size: expected one of free, length, volume"),
    ("search.body.taper.exponent=[2.0, 1.0]", "search.body.taper.exponent: expected [lower, upper] with lower < upper"),
    ("search.body.head.depth_m=[0.02, 0.05]", "search.body.head.depth_m: lower bound 0.02 m is below the actuator section"),
])
def test_bad_search_body_input_is_one_line_exit_2(tmp_path, capsys, setting, message):
    out = tmp_path / "run"
    assert main(["train", "codesign-trial1", "--out", str(out), "--set", setting, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not out.exists()


def test_the_pareto_sweep_resolves_one_budget_a_point():
    points = load_sweep(REPO / "examples" / "codesign-pareto.toml").points()
    budgets = [resolve(p.table).reward.terms[1].target for p in points]
    assert budgets == [0.5, 1.0, 2.0, 4.0, 8.0]
    assert all(resolve(p.table).design.body is not None for p in points)
