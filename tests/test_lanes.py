"""The lane kernel (mubot.sim.lanes, lanes.c) against the Numba kernel: the same numbers to the bit.

Each comparison runs the same batch twice in this process, once with ``MUBOT_KERNEL=numba`` (the
scalar Numba time loop) and once with the lane kernel, and asserts every recorded array equal:
the stop events, impacts, joints held on their stops, the actuator clip's crossings, divergence,
partial groups, per-rollout physics, the thread split and a state carried across calls.
"""

from __future__ import annotations

import ctypes
import subprocess
import sys

import numpy as np
import pytest

from mubot.errors import ConfigError
from mubot.robot import load_robot
from mubot.sim import SimConfig, lanes, simulate, sine
from mubot.sim.controllers import schedule
from mubot.sim.rollout import advance
from mubot.sim.state import State

pytestmark = pytest.mark.skipif(not lanes.available(), reason="no C compiler: the lane kernel is not built here")

FIELDS = ("q", "qd", "command", "voltage", "current", "torque", "energy", "max_abs_joint_angle", "diverged", "t_diverged")


def _both(monkeypatch, fn):
    """fn() under the Numba kernel, then under the lane kernel."""
    monkeypatch.setenv("MUBOT_KERNEL", "numba")
    a = fn()
    monkeypatch.setenv("MUBOT_KERNEL", "lanes")
    return a, fn()


def _same(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if x is None:
            assert y is None
            continue
        np.testing.assert_array_equal(x, y, err_msg=f)


def test_sine_gaits_with_stops_and_clip_events_are_bit_identical(monkeypatch):
    # 10 V: the joints hit their stops and rest on them; 18 V commands cross mubot-5's 15 V clip
    # (events cut the step), 15 V grazes it (the near-clip search). 7 rollouts: a whole group
    # and a partial one.
    B = 7
    ctrl = sine(np.array([10.0, 18.0, 15.0, 3.0, 18.0, 10.0, 8.0]), np.linspace(1.0, 4.0, B), np.linspace(0.2, 1.2, B))
    a, b = _both(monkeypatch, lambda: simulate("mubot-5", ctrl, SimConfig(duration=6.0)))
    _same(a, b)
    assert a.max_abs_joint_angle.max() == pytest.approx(np.radians(9.7), rel=1e-9)  # the stops were reached
    assert np.ptp(a.voltage) == 30.0 and np.ptp(a.command) > 35.0  # the clip was reached
    a9, b9 = _both(monkeypatch, lambda: simulate("mubot-9", sine(np.full(5, 10.0), np.linspace(1.0, 3.0, 5), 0.6),
                                                 SimConfig(duration=3.0), record="minimal"))
    _same(a9, b9)


def test_schedules_from_perturbed_starts_and_per_rollout_physics_are_bit_identical(monkeypatch):
    rng = np.random.default_rng(3)
    B = 6
    ctrl = schedule(rng.uniform(-10.0, 10.0, (B, 60, 4)), 20.0)
    q0 = np.zeros((B, 7))
    q0[:, 2] = rng.uniform(-3.0, 3.0, B)
    q0[:, 3:] = rng.uniform(-0.15, 0.15, (B, 4))
    qd0 = 0.3 * rng.standard_normal((B, 7))
    from mubot.physics.fluid import Fluid

    robot = load_robot("mubot-5")
    # per-rollout physics: fluid density and drag, joint springs, no stops on one body
    variants = [(robot.with_joints(stiffness=0.01 * i) if i != 4 else robot.with_joints(stops="none"),
                 Fluid(density=950.0 + 20.0 * i, c_d=1.2 + 0.2 * i)) for i in range(B)]
    run = lambda: simulate(robot, ctrl, SimConfig(duration=3.0), initial=(q0, qd0), variants=variants)  # noqa: E731
    a, b = _both(monkeypatch, run)
    _same(a, b)


def test_divergence_is_flagged_at_the_same_time_and_the_others_go_on(monkeypatch):
    ctrl = schedule(np.full((5, 40, 4), 5.0), 20.0)
    q0 = np.zeros((5, 7))
    qd0 = np.zeros((5, 7))
    qd0[2, 0] = 1e300  # drag overflows at the first step
    a, b = _both(monkeypatch, lambda: simulate("mubot-5", ctrl, SimConfig(duration=1.0), initial=(q0, qd0)))
    _same(a, b)
    assert list(b.diverged) == [False, False, True, False, False] and b.t_diverged[2] == pytest.approx(0.002)


def test_the_numbers_do_not_depend_on_the_split_threads_or_calls(monkeypatch):
    monkeypatch.setenv("MUBOT_KERNEL", "lanes")
    B = 9
    ctrl = sine(np.full(B, 10.0), np.linspace(1.5, 3.5, B), 0.8)
    whole = simulate("mubot-5", ctrl, SimConfig(duration=2.0, threads=2), record="minimal")
    one = simulate("mubot-5", ctrl, SimConfig(duration=2.0, threads=1), record="minimal")
    np.testing.assert_array_equal(whole.q, one.q)
    for i in (0, 4, 8):  # alone: a group of one lane
        alone = simulate("mubot-5", ctrl.take([i]), SimConfig(duration=2.0), record="minimal")
        np.testing.assert_array_equal(alone.q[0], whole.q[i])
    robot = load_robot("mubot-5")
    st = State.initial(robot, ctrl.z0)
    for _ in range(4):  # four calls of 250 steps carry the state (stops held across calls)
        advance(robot, ctrl, st, 250)
    np.testing.assert_array_equal(st.q, whole.q[:, -1])
    assert np.all(st.step == 1000)


def test_the_lane_kernel_serves_stateless_kinds_without_compliant_stops_only(monkeypatch):
    from mubot.physics.fluid import Fluid
    from mubot.physics.model import model_for
    from mubot.sim.controllers import SCHEDULE, SINE, matsuoka

    monkeypatch.setenv("MUBOT_KERNEL", "auto")
    P = model_for(load_robot("mubot-5"), Fluid())[1][None]
    Pc = model_for(load_robot("mubot-5").with_joints(stops="compliant"), Fluid())[1][None]
    assert lanes.serves(SINE, P, 0) and lanes.serves(SCHEDULE, P, 0)
    assert not lanes.serves(matsuoka.KIND, P, 8) and not lanes.serves(SINE, Pc, 0)
    monkeypatch.setenv("MUBOT_KERNEL", "numba")
    assert not lanes.serves(SINE, P, 0)
    monkeypatch.setenv("MUBOT_KERNEL", "simd")
    with pytest.raises(ConfigError, match="MUBOT_KERNEL: expected one of auto, numba, lanes; got 'simd'"):
        lanes.available()


def test_without_a_compiler_the_numba_kernel_runs_everything(monkeypatch, tmp_path):
    ctrl = sine(np.full(3, 10.0), np.array([1.0, 2.0, 3.0]), 0.8)
    want = simulate("mubot-5", ctrl, SimConfig(duration=1.0), record="minimal")
    monkeypatch.setattr(lanes, "_candidates", lambda: [tmp_path / "lanes-x.so"])
    monkeypatch.setattr(lanes, "_lib", None)
    monkeypatch.setattr(lanes, "_tried", False)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(RuntimeError, match="no-such-cc"):
        lanes.build(tmp_path / "lanes-x.so")
    assert not lanes.available() and list(tmp_path.iterdir()) == []  # nothing half-written left
    got = simulate("mubot-5", ctrl, SimConfig(duration=1.0), record="minimal")
    np.testing.assert_array_equal(got.q, want.q)
    monkeypatch.setenv("MUBOT_KERNEL", "lanes")
    with pytest.raises(ConfigError, match="MUBOT_KERNEL=lanes: the lane kernel could not be built"):
        simulate("mubot-5", ctrl, SimConfig(duration=1.0), record="minimal")


def test_the_build_is_keyed_on_source_flags_and_cpu(monkeypatch, tmp_path):
    # the build pip install ships, or the first run leaves, sits under the key of this source,
    # these flags and this CPU; another source (an edit) or CPU gets a key of its own
    path = lanes._candidates()[0]
    assert path.parent.name == "__pycache__" and path.name == f"lanes-{lanes._key()}.so"
    key = lanes._key()
    monkeypatch.setattr(lanes, "_cpu", lambda: "model name: another CPU")
    assert lanes._key() != key
    src = tmp_path / "lanes.c"
    src.write_text(lanes.SOURCE.read_text() + "\n/* edited */\n")
    monkeypatch.setattr(lanes, "SOURCE", src)
    monkeypatch.undo()
    assert lanes._key() == key
    monkeypatch.setattr(lanes, "SOURCE", src)
    assert lanes._key() != key
    built = lanes.build(tmp_path / "lanes-test.so")  # a whole library, loadable, its entry points there
    lib = ctypes.CDLL(str(built))
    assert lib.mubot_lanes_width() == lanes.WIDTH and not list(tmp_path.glob("*.tmp"))


def test_a_training_the_lane_kernel_serves_loads_no_numba_kernel(tmp_path):
    # the thesis's trial runs wholly on the lane kernel: its process never imports the Numba time
    # loop (whose import loads its eagerly typed kernels) nor loads any compiled Numba function
    code = """
import runpy, sys
import numba.core.dispatcher as D
loaded = []
compile = D.Dispatcher.compile
D.Dispatcher.compile = lambda self, sig: (loaded.append(self.py_func.__qualname__), compile(self, sig))[1]
sys.argv = ["mubot", "train", "thesis-trial1", "--episodes", "2", "--quiet", "--json", "--out", sys.argv[1]]
try:
    runpy.run_module("mubot", run_name="__main__")
except SystemExit as e:
    assert e.code in (0, None), e.code
print(loaded, "mubot.sim.kernel" in sys.modules, "mubot.physics.stops" in sys.modules)
"""
    run = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], capture_output=True, text=True, check=True)
    assert run.stdout.split("\n")[-2] == "[] False False"
    assert (tmp_path / "run" / "final.json").is_file()


@pytest.mark.parametrize("joints", [4, 8, 6])  # 8 and 16 neurons (the sizes compiled apart), 12 (any size)
def test_the_precomputed_networks_are_bit_identical(monkeypatch, joints):
    # perturbed Table 4-1 networks whose neurons' kinks cut steps in some lanes and not others
    # (lanes step asynchronously), 7 of them: a whole group and a partial one
    from mubot.cpg import cpg_controller_from_spec
    from mubot.cpg.integration import integrate

    space = cpg_controller_from_spec("thesis-table-4-1", joints)[1].space
    rng = np.random.default_rng(joints)
    x = space.defaults() * (1.0 + 0.2 * rng.standard_normal((7, space.dim)))
    nets = [space.network(v) for v in space.check(np.clip(x, space.lower(), space.upper()))]
    a, b = _both(monkeypatch, lambda: integrate(nets, 3.0, dt=1e-3, record_rate=100.0))
    np.testing.assert_array_equal(a.z, b.z)
    np.testing.assert_array_equal(a.voltage, b.voltage)
    assert ((a.x.min(axis=1) < 0) & (a.x.max(axis=1) > 0)).any(axis=1).all()  # neurons of every network cross zero: kinks
