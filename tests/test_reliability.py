"""Reliability: bad input is one stderr line and exit 2 with nothing written, run directories
survive interruption, second writers and damaged files, outputs are replaced only when they are
mubot's, and the Gymnasium environments follow the API to the letter."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from mubot.cli.main import main
from mubot.errors import ConfigError
from mubot.outputs import MARKER
from mubot.report.run_report import make_report
from mubot.sim import SimConfig, simulate, sine
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.loop import train
from mubot.train.rundir import RunLock

SMALL = ["episodes=3", "optimizer.rollouts=4", "sim.duration_s=2.0",
         'reward={terms = [{type = "forward_velocity", weight = 0.01, window = [-1.0, 0.0]}]}']
READ_ONLY = Path("/sys/mubot-test")  # refused to root too (os.access would say yes to root)


def _cfg(*extra: str):
    return resolve(apply_overrides(load_train_config("thesis-trial1-in-loop"), SMALL + list(extra)))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("rel") / "run"
    train(_cfg(), d)
    return d


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _one_line_exit_2(argv: list[str], capsys, cwd: Path, message: str) -> None:
    before = _tree(cwd)
    assert main(argv) == 2, argv
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err, err
    assert _tree(cwd) == before, f"{argv} left {_tree(cwd) - before}"


# --- the CLI-wide table: every subcommand, a broken output location, a broken input file, a bad value


def _cases(run: Path):
    bad = "not_utf8.toml"
    return [
        (["robots", "mubot-5", "--export", "urdf", "--out", f"{READ_ONLY}/r.urdf"], "/sys is not writable"),
        (["robots", bad], "invalid TOML"),
        (["robots", "mubot-5", "--export", "sdf"], "invalid choice: 'sdf'"),
        (["simulate", "--out", "afile/x"], "afile is a file, not a directory"),
        (["simulate", "--voltages", "not_utf8.csv"], "not UTF-8 text"),
        (["simulate", "--control-rate", "0", "--voltages", "ok.csv"], "--control-rate: must be > 0"),
        (["cpg", "--plot", f"{READ_ONLY}/c.png"], "/sys is not writable"),
        (["cpg", "--preset", bad], "invalid TOML"),
        (["cpg", "--dt", "0"], "--dt: must be > 0"),
        (["train", "--out", f"{READ_ONLY}/run"], "/sys is not writable"),
        (["train", bad], "invalid TOML"),
        (["train", "--episodes", "3", "--set", "control_rate_hz=30"], "control_rate_hz: 30 Hz"),
        (["report", str(run), "--out", "afile/rep"], "afile is a file, not a directory"),
        (["report", "broken_run"], "checkpoint.json: expected a JSON object"),
        (["report", str(run), "--out", "theirs", "--overwrite"], "was not written by mubot"),
        (["animate", str(run), "--out", f"{READ_ONLY}/a.gif"], "/sys is not writable"),
        (["animate", "not_utf8.json"], "not UTF-8 text"),
        (["animate", "thesis-table-4-1", "--duration", "0"], "--duration: must be > 0"),
        (["calibrate", "meas.csv", "--fit", "c_d", "--out", f"{READ_ONLY}/r.toml"], "/sys is not writable"),
        (["calibrate", "not_utf8.csv", "--fit", "c_d"], "not UTF-8 text"),
        (["calibrate", "meas.csv", "--fit", "mass"], "fit: unknown parameter 'mass'"),
        (["verify", bad], "invalid TOML"),
        (["verify", "broken_run"], "checkpoint.json: expected a JSON object"),
        (["verify", "thesis-table-4-1", "--duration", "0"], "--duration: must be > 0"),
    ]


def test_every_command_answers_bad_input_in_one_line_and_writes_nothing(run_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    for name in ("not_utf8.toml", "not_utf8.csv", "not_utf8.json"):
        (tmp_path / name).write_bytes(b"\xff\xfe\x00 not text")
    (tmp_path / "ok.csv").write_text("joint_1_v,joint_2_v,joint_3_v,joint_4_v\n1,2,3,4\n")
    shutil.copy(Path(__file__).parents[1] / "examples" / "measurements.csv", tmp_path / "meas.csv")
    broken = tmp_path / "broken_run"
    shutil.copytree(run_dir, broken)
    (broken / "final.json").unlink()
    (broken / "checkpoint.json").write_text("[]")
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "notes.txt").write_text("mine")
    cases = _cases(run_dir)
    assert {argv[0] for argv, _ in cases} == {"robots", "simulate", "cpg", "train", "report", "animate", "calibrate", "verify"}
    for argv, message in cases:
        _one_line_exit_2(argv, capsys, tmp_path, message)
    assert (tmp_path / "theirs" / "notes.txt").read_text() == "mine"


# --- 1, 2, 3: settings checked before the work; resume from zero episodes; one writer


def test_a_start_killed_before_its_first_episode_resumes(tmp_path):
    cfg = _cfg()
    train(cfg, tmp_path / "full")
    d = tmp_path / "killed"  # what a kill before the first checkpoint leaves
    d.mkdir()
    (d / "config.toml").write_text(cfg.to_toml())
    (d / "metrics.csv").write_text("episode\n")
    assert main(["train", "--resume", str(d), "--quiet", "--json"]) == 0
    for f in ("metrics.csv", "checkpoint.json", "final.json", "best.json", "voltages.csv"):
        assert (d / f).read_bytes() == (tmp_path / "full" / f).read_bytes(), f


def test_a_second_writer_is_refused(run_dir, tmp_path, capsys):
    d = tmp_path / "r"
    shutil.copytree(run_dir, d)
    with RunLock(d):
        assert main(["train", "--resume", str(d), "--episodes", "4", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"being written by another mubot process (pid {os.getpid()})" in err
    assert len((d / "metrics.csv").read_text().splitlines()) == 1 + 3  # untouched


# --- 4, 5, 6: file-system errors, --plot inside --out, replacing only mubot's outputs


def test_pipes_closed_early_and_ascii_terminals(tmp_path):
    env = dict(os.environ, PYTHONIOENCODING="ascii")
    r = subprocess.run([sys.executable, "-m", "mubot", "robots"], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and "\\xb0" in r.stdout and r.stderr == ""  # the ° escaped, not a traceback
    p = subprocess.Popen([sys.executable, "-m", "mubot", "cpg", "--duration", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.readline()
    p.stdout.close()  # `mubot cpg | head -1`
    assert p.wait(timeout=120) == 0
    assert p.stderr.read() == b""


def test_plot_inside_out_is_written_into_it(tmp_path, capsys):
    out = tmp_path / "o"
    for extra in ([], ["--overwrite"]):
        assert main(["simulate", "--duration", "1", "--out", str(out), "--plot", str(out / "fig" / "p.png"), "--json", *extra]) == 0
        res = json.loads(capsys.readouterr().out)
        assert Path(res["plot"]).is_file() and (out / "trajectory.npz").is_file() and (out / MARKER).is_file()
    assert main(["simulate", "--duration", "1", "--plot", str(tmp_path / "x.xyz")]) == 2
    assert "expected a .png or .pdf or .svg file" in capsys.readouterr().err


def test_replace_refuses_the_current_directory_and_leaves_no_hidden_dirs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "precious.txt").write_text("keep")
    assert main(["simulate", "--duration", "1", "--out", str(tmp_path), "--overwrite"]) == 2
    assert "current directory" in capsys.readouterr().err and (tmp_path / "precious.txt").exists()
    assert main(["simulate", "--duration", "1", "--out", "o", "--quiet"]) == 0
    before = (tmp_path / "o" / "summary.json").read_bytes()
    real = os.replace

    def failing(src, dst):  # the disk fails as the new output is moved in
        if Path(dst).name == "o" and Path(src).name.startswith(".o."):
            raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    assert main(["simulate", "--duration", "2", "--out", "o", "--overwrite"]) == 2
    monkeypatch.setattr(os, "replace", real)
    assert "No space left on device" in capsys.readouterr().err
    assert (tmp_path / "o" / "summary.json").read_bytes() == before  # the old output is back
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "precious.txt"]  # no .o.xxxx left


# --- 7: damaged run files, one schema reader for resume, report and animate


DAMAGE = [
    ("checkpoint.json", "[]", "checkpoint.json: expected a JSON object"),
    ("checkpoint.json", "null", "checkpoint.json: expected a JSON object"),
    ("checkpoint.json", lambda ck: {**ck, "episodes_done": "3"}, "episodes_done: expected a whole number"),
    ("checkpoint.json", lambda ck: {**ck, "best": None}, "best: expected the best rollout so far"),
    ("checkpoint.json", lambda ck: {**ck, "state": {**ck["state"], "mu": ck["state"]["mu"][:-1]}}, "corrupt optimizer state (ValueError: mu: expected 6 values"),
    ("checkpoint.json", lambda ck: {**ck, "key": {"bit_generator": "MT19937", "state": 1}}, "corrupt optimizer state (ValueError: key: expected a PCG64"),
    ("checkpoint.json", lambda ck: {**ck, "key": {**ck["key"], "state": 1}}, "corrupt optimizer state (TypeError"),
    ("final.json", lambda f: {k: v for k, v in f.items() if k != "initial"}, "final.json: missing 'initial'"),
    ("metrics.csv", lambda text: "\n".join(",".join(r.split(",")[:-1]) for r in text.splitlines()), "metrics.csv: missing column"),
]


@pytest.mark.parametrize("name, change, message", DAMAGE)
def test_damaged_run_files_are_one_line_errors(run_dir, tmp_path, name, change, message, capsys):
    d = tmp_path / "r"
    shutil.copytree(run_dir, d)
    shutil.rmtree(d / "report", ignore_errors=True)
    if name == "checkpoint.json":  # an unfinished run: resume, report and animate read the checkpoint
        (d / "final.json").unlink()
    text = (d / name).read_text()
    if callable(change):
        new = change(text) if name.endswith(".csv") else json.dumps(change(json.loads(text)))
    else:
        new = change
    (d / name).write_text(new)
    commands = [["report", str(d)], ["animate", str(d), "--out", str(tmp_path / "a.gif")]]
    if name == "checkpoint.json":
        commands.append(["train", "--resume", str(d), "--episodes", "4"])
    for argv in commands:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err and "Traceback" not in err, (argv, err)
    assert not (d / "report").exists() and not (tmp_path / "a.gif").exists()


def test_report_of_an_unfinished_run_uses_its_episodes(run_dir, tmp_path):
    d = tmp_path / "r"
    shutil.copytree(run_dir, d)
    (d / "final.json").unlink()
    (d / "best.json").unlink()
    res = make_report(d)
    s = res["summary"]
    assert s["finished"] is False and s["episodes"] == 3
    ck = json.loads((d / "checkpoint.json").read_text())
    assert s["best speed seen (m/s)"] == ck["best"]["fastest_m_s"]
    assert "μ after episode 3" in (d / "report" / "report.html").read_text()


# --- 8, 9: no silent fallbacks, honest outputs


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--sine", ""], "--sine: expected comma-separated numbers, got ''"),
    (["simulate", "--window", "9,12"], "--window: expected 0 <= T0 < T1 <= 11"),
    (["animate", "thesis-table-4-1", "--which", "best"], "--which: only with a run directory"),
    (["cpg", "--duration", "4", "--transient", "-1"], "--transient: must be >= 0"),
    (["cpg", "--w", "nan"], "--w: expected a finite number"),
    (["robots", "--out", "x.xml"], "--out: only with --export"),
])
def test_no_silent_fallbacks(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _one_line_exit_2(argv, capsys, tmp_path, message)


def test_a_list_of_parameters_is_refused(tmp_path, capsys):
    (tmp_path / "p.json").write_text("[1, 2, 3]")
    assert main(["animate", str(tmp_path / "p.json"), "--out", str(tmp_path / "a.gif")]) == 2
    assert "expected a JSON object of parameters (b, tau1, tau2, a, w, u), got a list" in capsys.readouterr().err


def test_voltages_csv_says_what_it_reproduces(run_dir, tmp_path, capsys, monkeypatch):
    head = (run_dir / "voltages.csv").read_text().splitlines()[:2]
    assert "does NOT reproduce best.json's speed" in head[1] and "cpg_best.toml" in head[1]
    best = json.loads((run_dir / "best.json").read_text())
    monkeypatch.chdir(run_dir)
    cmd = head[1].split("`")[1].split()[1:]  # the command the note names, run from the run directory
    assert main([*cmd, "--window", "1,2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"] == best["speed_m_s"]  # bit for bit
    assert main(["simulate", "--voltages", "voltages.csv", "--robot", "robot.toml", "--duration", "2", "--window", "1,2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"] != best["speed_m_s"]  # as the note warns


def test_relative_reward_windows_follow_the_duration():
    for duration in (11.0, 20.0):
        cfg = resolve(apply_overrides(load_train_config("thesis-trial1"), [f"sim.duration_s={duration}"]))
        assert cfg.reward.window(cfg.sim.duration) == (duration - 3.0, duration)  # "the final 3 s"
    rec = simulate("mubot-5", sine(10.0, 3.0, 0.8), SimConfig(duration=5.0))
    from mubot.rewards import Reward, RewardTerm

    rel = Reward((RewardTerm("forward_velocity", 1.0, (-3.0, 0.0), "m/s"),))(rec)
    absolute = Reward((RewardTerm("forward_velocity", 1.0, (2.0, 5.0), "m/s"),))(rec)
    assert rel[0] == absolute[0] != 0
    with pytest.raises(ConfigError, match=r"from the end \(both <= 0"):
        RewardTerm("forward_velocity", 1.0, (-3.0, 1.0))


@pytest.mark.parametrize("body, message", [
    ("density_kg_m3 = 1e-6", "body.density_kg_m3: must be >= 1"),
    ("width_m = 1e-9\ndepth_m = 1e-9", "too small to simulate"),
    ("width_m = 0.001\ndepth_m = 0.001", "too small to simulate"),  # diverges at 2 ms (see MIN_SEGMENT_MASS)
])
def test_degenerate_robots_are_refused(body, message, tmp_path, capsys):
    (tmp_path / "r.toml").write_text(f'name = "tiny"\n[body]\nsegments = 5\nlength_m = 0.16\n{body}\n')
    assert main(["simulate", "--robot", str(tmp_path / "r.toml")]) == 2
    assert message in capsys.readouterr().err


def test_smallest_accepted_bodies_do_not_diverge(tmp_path, capsys):
    (tmp_path / "r.toml").write_text('name = "small"\n[body]\nsegments = 5\nlength_m = 0.16\nwidth_m = 0.0015\ndepth_m = 0.0015\n')
    assert main(["simulate", "--robot", str(tmp_path / "r.toml"), "--sine", "15,8,1.3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["diverged"] is False


def test_run_files_follow_the_umask(run_dir):
    want = 0o666 & ~_umask()
    for f in ("config.toml", "metrics.csv", "checkpoint.json", "final.json", "best.json", "voltages.csv", "meta.json"):
        assert stat.S_IMODE((run_dir / f).stat().st_mode) == want, f


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


# --- 10: Gymnasium


def test_vector_reset_takes_a_list_of_seeds():
    import mubot  # noqa: F401  (registers the environments)

    v = gym.make_vec("mubot/Swim-v0", num_envs=3, vectorization_mode="vector_entry_point", reset_noise_scale=0.1)
    a, _ = v.reset(seed=[5, 6, 7])
    b, _ = v.reset(seed=5)  # an int seeds 5, 6, 7 too
    np.testing.assert_array_equal(a, b)
    c, _ = v.reset(seed=[7, 6, 5])
    np.testing.assert_array_equal(a[::-1], c)
    with pytest.raises(ConfigError, match="expected 3 seeds"):
        v.reset(seed=[1, 2])
    with pytest.raises(ConfigError, match="num_envs: expected a positive integer, got 0"):
        gym.make_vec("mubot/CPGTune-v0", num_envs=0, vectorization_mode="vector_entry_point")


def test_step_needs_a_reset_and_episodes_end_at_the_time_limit():
    from gymnasium.error import ResetNeeded

    from mubot.envs.swim import CPGTuneEnv, SwimEnv, SwimVectorEnv

    env = gym.make("mubot/Swim-v0", duration=0.5)
    assert env.spec.max_episode_steps == 10 == env.unwrapped.task.max_steps
    assert gym.make("mubot/CPGSwim-v0").spec.max_episode_steps == 220  # 11 s at 20 Hz
    for raw in (SwimEnv(duration=0.5), CPGTuneEnv(), SwimVectorEnv(2, duration=0.5)):
        with pytest.raises(ResetNeeded):
            raw.step(raw.action_space.sample())
    raw = SwimEnv(duration=0.5)
    raw.reset(seed=0)
    ends = [raw.step(np.zeros(4))[3] for _ in range(10)]
    assert ends == [False] * 9 + [True]
    with pytest.raises(ResetNeeded):
        raw.step(np.zeros(4))


# --- 11: progress, and long simulations in pieces


def test_progress_pieces_give_the_same_numbers(capsys):
    from mubot.cli.progress import Bar
    from mubot.cpg import cpg_controller_from_spec

    ctrl, _ = cpg_controller_from_spec("thesis-table-4-1", 4)
    cfg = SimConfig(duration=3.0)
    whole = simulate("mubot-5", ctrl, cfg)
    seen = []
    pieces = simulate("mubot-5", ctrl, cfg, progress=lambda t, T: seen.append((t, T)))
    for f in ("q", "qd", "z", "voltage", "torque", "energy"):
        np.testing.assert_array_equal(getattr(whole, f), getattr(pieces, f))
    assert len(seen) == 100 and seen[-1] == (3.0, 3.0) and all(a[0] < b[0] for a, b in zip(seen, seen[1:]))
    bar = Bar("job", delay=0.0)
    bar(1, 4)
    bar(4, 4)
    err = capsys.readouterr().err
    assert "job: [######" in err and "4/4" in err
    quiet = Bar("job", enabled=False, delay=0.0)
    quiet(4, 4)
    assert capsys.readouterr().err == ""


def test_a_rollout_that_diverged_stays_frozen_across_pieces():
    from mubot.sim import schedule

    ctrl = schedule(np.full((2, 40, 4), 5.0), 20.0)
    cfg = SimConfig(duration=2.0)
    q0 = np.zeros((2, 7))
    qd0 = np.zeros((2, 7))
    qd0[0, 0] = 1e300  # a head velocity whose drag overflows at the first step
    whole = simulate("mubot-5", ctrl, cfg, initial=(q0, qd0))
    pieces = simulate("mubot-5", ctrl, cfg, initial=(q0, qd0), progress=lambda t, T: None)
    assert list(whole.diverged) == [True, False] == list(pieces.diverged)
    assert whole.t_diverged[0] == pieces.t_diverged[0]
    np.testing.assert_array_equal(whole.q, pieces.q)


# --- 12: robot files for other tools


@pytest.mark.parametrize("fmt", ["mjcf", "urdf"])
@pytest.mark.parametrize("name", ["mubot-5", "eel-tapered"])
def test_exported_robots_load_in_mujoco(name, fmt, tmp_path, capsys):
    mujoco = pytest.importorskip("mujoco")
    from mubot.robot import load_robot
    from mubot.robot.urdf import max_torque

    out = tmp_path / f"r.{'xml' if fmt == 'mjcf' else 'urdf'}"
    assert main(["robots", name, "--export", fmt, "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["out"] == str(out)
    robot = load_robot(name)
    m = mujoco.MjModel.from_xml_path(str(out))
    masses = [s.mass_properties(1000.0)[0] for s in robot.segments]
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and m.jnt_limited[j]]
    assert len(hinges) == robot.n_joints
    np.testing.assert_allclose(m.jnt_range[hinges], [[j.lower, j.upper] for j in robot.joints], rtol=1e-12)
    if fmt == "mjcf":
        np.testing.assert_allclose(m.body_mass[1:], masses, rtol=1e-12)
    else:  # MuJoCo fixes a URDF's root link to the world: the head's mass is the world's
        np.testing.assert_allclose(m.body_mass[1:], masses[1:], rtol=1e-12)
        yaw = [s.mass_properties(1000.0)[2] for s in robot.segments][1:]
        assert all(np.isclose(m.body_inertia[b], J, rtol=1e-9).any() for b, J in zip(range(1, m.nbody), yaw))
        assert max_torque(robot) == pytest.approx(0.01271 * 15.0 / 90.0)  # |k0| V_max / R: K(φ) is largest at φ = 0
        assert f'effort="{max_torque(robot)!r}"' in out.read_text()
    data = tomllib.loads((Path(__file__).parents[1] / "src" / "mubot" / "robot" / "presets" / f"{name}.toml").read_text())
    assert m.nbody == 1 + data["body"]["segments"] - (fmt == "urdf")


def test_precomputed_runs_replay_their_voltages_bit_for_bit(tmp_path, capsys, monkeypatch):
    d = tmp_path / "pc"
    train(_cfg("mode=precomputed"), d)
    note = (d / "voltages.csv").read_text().splitlines()[1]
    assert "reproduces best.json's rollout" in note
    monkeypatch.chdir(d)
    assert main([*note.split("`")[1].split()[1:], "--window", "1,2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"] == json.loads((d / "best.json").read_text())["speed_m_s"]
