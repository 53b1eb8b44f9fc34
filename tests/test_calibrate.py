"""``mubot calibrate``: parameters that generated synthetic measurements (12 periodic gaits, 2 %
noise) are recovered inside their reported 95 % intervals; the calibrated robot file reproduces
them; bad measurement files and unidentifiable fits get one-line errors."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from mubot.calibrate import calibrate, read_measurements
from mubot.cli.main import main
from mubot.errors import ConfigError
from mubot.robot import load_robot

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _maker():
    spec = importlib.util.spec_from_file_location("make_measurements", EXAMPLES / "make_measurements.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """Fresh measurements (another noise draw than the shipped example's) of the stand-in robot."""
    mm = _maker()
    path = tmp_path_factory.mktemp("cal") / "measurements.csv"
    rows = mm.measure(mm.apply_parameters(load_robot("mubot-5"), mm.TRUTH), mm.GAITS, 0.02, seed=11)
    import csv

    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path, mm.TRUTH


def test_recovers_the_parameters_inside_their_intervals(synthetic):
    path, truth = synthetic
    res = calibrate(read_measurements(path), list(truth), load_robot("mubot-5"))
    for name, true in truth.items():
        assert res.lower95[name] < true < res.upper95[name], (name, res.lower95[name], res.values[name], res.upper95[name])
        assert res.upper95[name] / res.lower95[name] < 1.6  # and the intervals are informative
    assert res.chi2 < 2 * res.dof  # the σ of the measurements explain the residuals
    assert all(r["periodic"] for r in res.rows)


def test_cli_writes_a_calibrated_robot_that_reproduces_the_fit(tmp_path, capsys):
    out = tmp_path / "cal.toml"
    argv = ["calibrate", str(EXAMPLES / "measurements.csv"), "--fit", "c_d,c_f,joint_damping", "--out", str(out), "--json"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    robot = load_robot(str(out))
    assert robot.name == "mubot-5-calibrated"
    assert robot.hydro("c_d", 0.0) == pytest.approx(s["parameters"]["c_d"]["value"])
    assert robot.hydro("c_f", 0.0) == pytest.approx(s["parameters"]["c_f"]["value"])
    assert robot.joints[0].damping == pytest.approx(s["parameters"]["joint_damping"]["value"])
    # the file's robot simulates the fitted speeds
    from mubot.sim import SimConfig, simulate, sine

    row = s["rows"][0]
    A, F, L = (float(x) for x in row["command"].split()[1:])
    v = simulate(robot, sine(A, F, L), SimConfig(duration=11.0)).metrics((8.0, 11.0))["mean_forward_speed_m_s"][0]
    assert v == pytest.approx(row["speed_m_s"]["simulated"], rel=1e-9)


@pytest.mark.parametrize("text, message", [
    ("command,speed_m_s\n", "no measurement rows"),
    ("command,speed\nsine 1 2 3,0.1\n", "unknown column 'speed'"),
    ("speed_m_s\n0.1\n", "needs the columns command and speed_m_s"),
    ("command,speed_m_s\nsine 1 2,0.1\n", "line 2: command: expected 'sine AMPLITUDE_V FREQUENCY_HZ PHASE_LAG_RAD'"),
    ("command,speed_m_s\nwiggle 1,0.1\n", "command must start with one of sine, voltages, cpg"),
    ("command,speed_m_s\nsine 1 2 3,fast\n", "line 2: speed_m_s: not a number: 'fast'"),
    ("command,speed_m_s\nsine 1 2 3,\n", "speed_m_s: missing"),
    ("command,speed_m_s,speed_m_s_sd\nsine 1 2 3,0.1,-1\n", "speed_m_s_sd: must be > 0"),
    ("command,duration_s,window_s,speed_m_s\nsine 1 2 3,5,4 6,0.1\n", "window_s: expected 0 <= T0 < T1 <= duration_s"),
    ("command,speed_m_s\nvoltages nowhere.csv,0.1\n", "not found"),
])
def test_bad_measurement_files_get_one_line_errors(tmp_path, text, message, capsys):
    path = tmp_path / "m.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message):
        read_measurements(path)
    assert main(["calibrate", str(path), "--fit", "c_d"]) == 2
    err = capsys.readouterr().err.strip()
    assert message.split(":")[-1].strip().strip("'") in err and "\n" not in err


def test_refuses_what_it_cannot_fit(tmp_path, capsys):
    rows = read_measurements(EXAMPLES / "measurements.csv")
    robot = load_robot("mubot-5")
    with pytest.raises(ConfigError, match="fit: unknown parameter 'c_x'"):
        calibrate(rows, ["c_x"], robot)
    with pytest.raises(ConfigError, match="3 measured values cannot fit 3 parameters"):
        calibrate(rows[:1], ["c_d", "c_f", "c_m"], robot)
    # skin friction and the ends' form drag both resist the axial motion as u²: collinear
    with pytest.raises(ConfigError, match="c_f and form_drag are not identifiable from these measurements"):
        calibrate(rows[:4], ["c_f", "form_drag"], robot)
    (tmp_path / "bad.csv").write_bytes(b"command,speed_m_s\nsine 1 2 3,0.1\xff\n")
    assert main(["calibrate", str(tmp_path / "bad.csv"), "--fit", "c_d"]) == 2
    assert "not UTF-8" in capsys.readouterr().err
    assert main(["calibrate", str(EXAMPLES / "measurements.csv"), "--fit", "c_d", "--out", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_example_file_matches_its_generator(tmp_path):
    """examples/measurements.csv is what examples/make_measurements.py writes (no hand edits)."""
    mm = _maker()
    out = tmp_path / "m.csv"
    mm.main(str(out))
    assert out.read_text() == (EXAMPLES / "measurements.csv").read_text()
    assert np.isfinite([float(x) for x in out.read_text().split()[-1].split(",")[-3:]]).all()


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_precomputed_cpg_rows_are_simulated_as_mubot_simulate_does(tmp_path, capsys):
    """A cpg row with mode = precomputed is the thesis's 20 Hz table: the fit's simulated speed is
    `mubot simulate --cpg … --mode precomputed`'s, bit for bit; in-loop, another speed."""
    f = _write(tmp_path / "m.csv", "command,mode,duration_s,speed_m_s\ncpg thesis-table-4-1,precomputed,4,0.02\n"
                                   "cpg thesis-table-4-1,,4,0.02\n")
    rows = read_measurements(f)
    assert [(m.mode, m.control_rate) for m in rows] == [("precomputed", 20.0), ("in-loop", 20.0)]
    from mubot.calibrate.fit import _groups, _predict
    from mubot.physics.fluid import Fluid

    robot = load_robot("mubot-5")
    pred = _predict([robot], Fluid(), rows, _groups(rows, 4, 2e-3), 2e-3)[0]
    for mode, p in zip(("precomputed", "in-loop"), pred):
        assert main(["simulate", "--cpg", "thesis-table-4-1", "--mode", mode, "--duration", "4", "--json"]) == 0
        assert p["speed_m_s"] == json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"]
    assert pred[0]["speed_m_s"] != pred[1]["speed_m_s"]


def test_priors_hold_what_the_gaits_cannot_identify(tmp_path):
    """Gaits of a mubot-5 with c_d 2.4 (no noise): c_m with a sharp prior at its true value stays
    there, the posterior no wider than the prior, while c_d is fitted to the gaits; a prior on a
    parameter not fitted is not used (no residual, no degree of freedom)."""
    from mubot.calibrate.fit import apply_parameters
    from mubot.sim import SimConfig, simulate, sine

    gaits = [(6.0, 3.0, 0.8), (10.0, 5.0, 1.3), (15.0, 3.0, 0.8)]
    a, f, lag = (np.array(x) for x in zip(*gaits))
    rec = simulate(apply_parameters(load_robot("mubot-5"), {"c_d": 2.4}), sine(a, f, lag), SimConfig(duration=4.0))
    v = rec.metrics((1.0, 4.0))["mean_forward_speed_m_s"]
    lines = [f"sine {A:g} {F:g} {L:g},4,{float(s)!r},," for (A, F, L), s in zip(gaits, v)]
    text = "\n".join(["command,duration_s,speed_m_s,value,value_sd", *lines, "prior c_m,,,1.0,0.01", "prior c_f,,,0.02,0.001"])
    res = calibrate(read_measurements(_write(tmp_path / "p.csv", text + "\n")), ["c_d", "c_m"], load_robot("mubot-5"))
    assert res.dof == 3 + 1 - 2  # 3 speeds and the c_m prior; the c_f prior unused
    assert abs(res.values["c_m"] - 1.0) < 0.02 and res.lower95["c_d"] < 2.4 < res.upper95["c_d"]
    assert res.upper95["c_m"] - res.lower95["c_m"] <= 2 * 1.96 * 0.01 * 1.05
    assert res.rows[-1]["command"] == "prior c_m" and res.rows[-1]["value"]["simulated"] == res.values["c_m"]
    # one parameter (pycma needs two: a scan) with its prior: the fit stays inside the prior's box
    one = calibrate(read_measurements(_write(tmp_path / "o.csv", text.replace("prior c_f", "prior c_d") + "\n")), ["c_d"],
                    load_robot("mubot-5"))
    assert 0.02 - 4 * 0.001 < one.values["c_d"] < 0.02 + 4 * 0.001 and one.dof == 3


@pytest.mark.parametrize("text, message", [
    ("command,speed_m_s,value,value_sd\nprior c_d,,1.0,\nsine 1 2 3,0.1,,\n", "value_sd: missing"),
    ("command,speed_m_s,value,value_sd\nprior c_d,0.1,1.0,0.1\nsine 1 2 3,0.1,,\n", "speed_m_s: a prior row gives only value"),
    ("command,speed_m_s,value,value_sd\nprior c_d,,1.0,0\nsine 1 2 3,0.1,,\n", "value_sd: must be > 0"),
    ("command,speed_m_s,value,value_sd\nprior c_d,,1.0,0.1\n", "no measurement rows"),
    ("command,speed_m_s,value\nsine 1 2 3,0.1,2\n", "value: only for prior rows"),
    ("command,mode,speed_m_s\nsine 1 2 3,precomputed,0.1\n", "mode: only for cpg rows"),
    ("command,mode,speed_m_s\ncpg thesis-table-4-1,ahead,0.1\n", "mode: expected one of in-loop, precomputed"),
    ("command,mode,control_rate_hz,speed_m_s\ncpg thesis-table-4-1,precomputed,0,0.1\n", "control_rate_hz: must be > 0"),
])
def test_bad_prior_and_mode_columns_get_one_line_errors(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        read_measurements(_write(tmp_path / "m.csv", text))


def test_priors_name_known_parameters_once(tmp_path):
    rows = read_measurements(_write(tmp_path / "m.csv", "command,speed_m_s,value,value_sd\nsine 3 1.5 0.8,0.08,,\n"
                                                        "sine 6 3 0.8,0.12,,\nprior c_x,,1.0,0.1\n"))
    with pytest.raises(ConfigError, match="prior 'c_x': unknown parameter"):
        calibrate(rows, ["c_d"], load_robot("mubot-5"))
    rows = read_measurements(_write(tmp_path / "m.csv", "command,speed_m_s,value,value_sd\nsine 3 1.5 0.8,0.08,,\n"
                                                        "prior c_d,,1.0,0.1\nprior c_d,,2.0,0.1\n"))
    with pytest.raises(ConfigError, match="prior 'c_d': given twice"):
        calibrate(rows, ["c_d"], load_robot("mubot-5"))


def test_body_parameters_are_fitted_and_written(tmp_path, capsys):
    """width and depth of the section: the fit writes them into [body] (the mass follows the
    section, neutrally buoyant), and a profile body is refused."""
    from mubot.calibrate.fit import apply_parameters

    r = apply_parameters(load_robot("mubot-5"), {"width": 0.03, "depth": 0.02, "segment_mass": 0.05})
    assert all(s.width == (0.03, 0.03) and s.depth == (0.02, 0.02) and s.mass == 0.05 for s in r.segments)
    assert r.mass() == pytest.approx(0.25)
    with pytest.raises(ConfigError, match="width needs a body of one uniform section"):
        calibrate(read_measurements(EXAMPLES / "measurements.csv"), ["width"], load_robot("eel-tapered"))
    out = tmp_path / "r.toml"
    f = _write(tmp_path / "m.csv", "command,duration_s,speed_m_s,value,value_sd\nsine 10 3 0.8,4,0.12,,\nprior width,,,0.022,0.003\n"
                                   "prior depth,,,0.03,0.005\n")
    assert main(["calibrate", str(f), "--fit", "width,depth", "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    robot = load_robot(str(out))
    assert robot.segments[2].width[0] == pytest.approx(s["parameters"]["width"]["value"])
    assert robot.segments[2].depth[1] == pytest.approx(s["parameters"]["depth"]["value"])
    assert s["priors"] == 2 and s["dof"] == 1
