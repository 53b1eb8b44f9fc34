"""``mubot simulate`` and ``mubot robots``: summaries, output files, reruns, bad input."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys

import numpy as np
import pytest

from mubot.cli.main import main
from mubot.sim.io import read_voltages_csv, write_voltages_csv

KEYS = ["mean_forward_speed_m_s", "body_lengths_per_s", "mean_lateral_speed_m_s", "final_x_m", "final_y_m",
        "mean_power_per_actuator_w", "max_joint_angle_rad"]


def _json(capsys):
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    return json.loads(out[0])


def test_simulate_sine_summary_and_out_dir(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--sine", "10,3,0.8", "--duration", "4", "--out", str(out), "--json"]) == 0
    s = _json(capsys)
    for k in KEYS:
        assert isinstance(s[k], float)
    assert 0.1 < s["mean_forward_speed_m_s"] < 0.5
    assert s["body_lengths_per_s"] == pytest.approx(s["mean_forward_speed_m_s"] / 0.16)
    assert s["max_joint_angle_rad"] <= np.radians(9.7) + 1e-12
    for f in ("trajectory.npz", "trajectory.csv", "summary.json", "robot.toml", "command.txt"):
        assert (out / f).is_file()
    data = np.load(out / "trajectory.npz")
    assert data["q"].shape == (1, 401, 7) and data["segment_points_m"].shape == (1, 401, 6, 2)
    csv = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert csv["head_x_m"][-1] == pytest.approx(s["final_x_m"])
    # the directory reruns itself to the same numbers
    cmd = shlex.split((out / "command.txt").read_text().splitlines()[-1])
    assert cmd[:2] == ["mubot", "simulate"]
    r = subprocess.run([sys.executable, "-m", "mubot.cli.main", *cmd[1:], "--json"], cwd=out, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    again = json.loads(r.stdout)
    for k in KEYS:
        assert again[k] == s[k]


def test_simulate_voltage_file_round_trip(tmp_path, capsys):
    t = np.arange(80) / 20.0
    V = 12.0 * np.sin(2 * np.pi * 2.5 * t[:, None] - 0.6 * np.arange(4))
    f = write_voltages_csv(tmp_path / "v.csv", V, 20.0)
    back, rate = read_voltages_csv(f, 4)
    assert rate == pytest.approx(20.0) and np.allclose(back, V)
    assert main(["simulate", "--voltages", str(f), "--duration", "4", "--json"]) == 0
    s = _json(capsys)
    assert s["controller"]["control_rate_hz"] == pytest.approx(20.0)
    assert s["mean_forward_speed_m_s"] > 0.02


def test_simulate_cpg_swims(capsys):
    assert main(["simulate", "--cpg", "thesis-table-4-1", "--duration", "11", "--json"]) == 0
    s = _json(capsys)
    assert s["diverged"] is False and s["mean_power_per_actuator_w"] > 0.05
    assert main(["simulate", "--robot", "mubot-9", "--cpg", "thesis-table-4-1", "--duration", "2", "--json"]) == 0
    assert _json(capsys)["robot"] == "mubot-9"


def test_robots_lists_presets(capsys):
    assert main(["robots", "--json"]) == 0
    robots = {r["name"]: r for r in _json(capsys)["robots"]}
    assert robots["mubot-5"]["segments"] == 5 and robots["mubot-5"]["length_m"] == pytest.approx(0.16)
    assert robots["mubot-5"]["joint_range_deg"] == pytest.approx([-9.7, 9.7])
    assert robots["eel-tapered"]["mass_kg"] < robots["mubot-9"]["mass_kg"]  # tapered head and tail


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--robot", "nope"], "robot: unknown preset 'nope'"),
        (["simulate", "--sine", "1,2"], "--sine: expected 3 comma-separated numbers"),
        (["simulate", "--sine", "1,nan,2"], "--sine: non-finite value"),
        (["simulate", "--duration", "0"], "sim.duration_s: must be > 0"),
        (["simulate", "--voltages", "missing.csv"], "--voltages: file 'missing.csv' not found"),
        (["simulate", "--window", "5,20", "--duration", "11"], "--window: expected 0 <= T0 < T1 <= 11 (the duration)"),
        (["simulate", "--cpg", "thesis-table-2-1"], "the original model has no joint outputs"),
        (["simulate", "--sine", "1,2,3", "--voltages", "x.csv"], "not allowed with argument"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


def test_out_dir_is_never_half_written(tmp_path, capsys):
    out = tmp_path / "keep"
    out.mkdir()
    (out / "precious.txt").write_text("x")
    assert main(["simulate", "--duration", "1", "--out", str(out)]) == 2
    assert "exists and is not empty (pass --overwrite" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["precious.txt"]
    bad = tmp_path / "v.csv"
    bad.write_text("t_s,joint_1_v\n0,1\n")
    assert main(["simulate", "--voltages", str(bad), "--out", str(tmp_path / "new")]) == 2
    assert not (tmp_path / "new").exists()


def test_simulate_cpg_precomputed_is_the_thesis_20_hz_table(tmp_path, capsys):
    """--mode precomputed: the CPG solved alone (RK4 at 1 ms) and held at 20 Hz, which is what
    replaying that table through --voltages gives, bit for bit; the in-loop CPG swims otherwise."""
    from mubot.cpg import integrate, load_cpg

    argv = ["simulate", "--cpg", "thesis-table-4-1", "--duration", "4", "--json"]
    assert main([*argv, "--mode", "precomputed"]) == 0
    pre = _json(capsys)
    assert pre["controller"] == {"cpg": "thesis-table-4-1", "mode": "precomputed", "control_rate_hz": 20.0}
    spec = load_cpg("thesis-table-4-1")
    traj = integrate([spec.space.network(spec.space.defaults())], 4.0, dt=1e-3, record_rate=20.0)
    f = write_voltages_csv(tmp_path / "v.csv", traj.voltage[0, :-1], 20.0)
    assert main(["simulate", "--voltages", str(f), "--duration", "4", "--json"]) == 0
    table = _json(capsys)
    for k in KEYS:
        assert pre[k] == table[k], k
    assert main(argv) == 0  # the default for a CPG preset: in the loop
    loop = _json(capsys)
    assert loop["controller"]["mode"] == "in-loop"
    assert abs(loop["mean_forward_speed_m_s"] - pre["mean_forward_speed_m_s"]) > 0.1 * abs(pre["mean_forward_speed_m_s"])
    # a slower hold is another table
    assert main([*argv, "--mode", "precomputed", "--control-rate", "10"]) == 0
    assert _json(capsys)["mean_forward_speed_m_s"] != pre["mean_forward_speed_m_s"]


def test_simulate_a_run_cpg_in_the_run_mode(tmp_path, capsys, monkeypatch):
    """A CPG file beside a run's config.toml is simulated in that run's mode: cpg_best.toml of a
    precomputed run reproduces best.json bit for bit without --mode; --mode in-loop does not."""
    d = tmp_path / "run"
    assert main(["train", "thesis-trial1", "--episodes", "1", "--set", "optimizer.rollouts=2", "--set", "sim.duration_s=4",
                 "--out", str(d), "--quiet"]) == 0
    capsys.readouterr()
    best = json.loads((d / "best.json").read_text())
    monkeypatch.chdir(d)
    argv = ["simulate", "--cpg", "cpg_best.toml", "--robot", "robot.toml", "--duration", "4", "--json"]
    assert main(argv) == 0
    s = _json(capsys)
    assert s["controller"]["mode"] == "precomputed" and s["mean_forward_speed_m_s"] == best["evaluation"]["speed_m_s"]
    assert main([*argv, "--mode", "in-loop"]) == 0
    assert _json(capsys)["mean_forward_speed_m_s"] != best["evaluation"]["speed_m_s"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--mode", "precomputed"], "--mode: only with --cpg"),
        (["simulate", "--cpg", "wave", "--mode", "precomputed", "--heading", "30"], "--heading: needs --mode in-loop"),
        (["simulate", "--cpg", "wave", "--control-rate", "10"], "--control-rate: with --cpg, only for --mode precomputed"),
        (["simulate", "--cpg", "wave", "--mode", "ahead"], "argument --mode: invalid choice: 'ahead'"),
    ],
)
def test_mode_bad_input(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err
