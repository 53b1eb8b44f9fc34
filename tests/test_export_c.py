"""``mubot export --c``: the CPG as dependency-free C99. The export compiles warning-free
(``-std=c99 -Wall -Wextra -Werror -pedantic``), and its float64 build reproduces mubot's own
integration of the network to ≤ 1e-9 over 11 s at the 20 Hz control rate: open loop against
:func:`mubot.cpg.integrate`, closed loop (recorded joint angles held per control period) against
:mod:`mubot.export.reference`, itself held to ``integrate`` and to SciPy's DOP853 on the plain
equations. The float32 build agrees to TOL32 (measured: 7.4e-4 V and 7.1e-4 in the state over
11 s, closed loop; 4.6e-4 V open loop)."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mubot.cli import export_cmd
from mubot.cli.main import main
from mubot.cpg import cpg_from_dict, cpg_rollout, integrate, load_cpg
from mubot.errors import ConfigError, RunDirError
from mubot.export import WHICH, from_cpg, prepare, resolve_source, write_c
from mubot.export.reference import held_rollout, substeps
from mubot.sim import SimConfig
from mubot.sim.io import read_voltages_csv
from mubot.version import __version__

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
CXX = shutil.which("c++") or shutil.which("g++") or shutil.which("clang++")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on PATH: the C export cannot be built")

FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
F32 = ["-DMUBOT_CPG_FLOAT32", "-Wdouble-promotion"]  # float32 and no silent double arithmetic
TOL64 = 1e-9
TOL32 = 3e-3  # V and state units, ~4x the largest float32 error measured over 11 s
DT, TICKS = 0.05, 221  # 20 Hz for 11 s: t = 0 .. 11 s


def _build(d: Path, *flags: str, name: str = "trace") -> Path:
    exe = d / name
    r = subprocess.run([CC, *FLAGS, *flags, "-o", str(exe), str(d / "mubot_cpg.c"), str(d / "mubot_cpg_trace.c")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def _trace(exe: Path, nj: int, ticks: int = TICKS, dt: float = DT, angles: np.ndarray | None = None):
    """(header, V (ticks, nj), z (ticks, 2n), kinks (ticks,)) of the driver's trace."""
    args = [str(exe), str(ticks), repr(dt)]
    if angles is not None:
        path = exe.parent / f"angles_{exe.name}.txt"
        np.savetxt(path, angles, fmt="%.17g", header="recorded joint angles, rad")
        args.append(str(path))
    r = subprocess.run(args, capture_output=True, text=True, check=True)
    lines = r.stdout.splitlines()
    a = np.loadtxt(lines[1:], ndmin=2)
    assert np.allclose(a[:, 0], np.arange(ticks) * dt, rtol=0, atol=1e-12)
    return lines[0], a[:, 1:1 + nj], a[:, 1 + nj:-1], a[:, -1].astype(int)


def _feedback_spec(gain: float = 5.0):
    """Table 4-1's CPG with joint-angle feedback (closed loop)."""
    return cpg_from_dict(dict(load_cpg("thesis-table-4-1").to_table(), name="thesis-feedback", feedback_gain=gain))


@pytest.fixture(scope="module")
def thesis(tmp_path_factory):
    d = tmp_path_factory.mktemp("thesis")
    src = from_cpg("thesis-table-4-1")
    write_c(src, d)
    return prepare(src), src, _build(d), _build(d, *F32, name="trace32")


@pytest.fixture(scope="module")
def closed_loop(tmp_path_factory):
    """The feedback CPG's export and joint angles recorded at 20 Hz in a closed-loop rollout."""
    d = tmp_path_factory.mktemp("feedback")
    spec = _feedback_spec()
    roll = cpg_rollout("mubot-5", spec.space, spec.space.defaults()[None], SimConfig(duration=11.0, record_rate=1 / DT))
    phi = roll.recording.joint_angles[0]
    src = from_cpg(spec)
    write_c(src, d)
    return prepare(src), phi, _build(d), _build(d, *F32, name="trace32")


def test_open_loop_float64_matches_mubot_integrate(thesis):
    exp, src, exe, _ = thesis
    head, V, z, kinks = _trace(exe, exp.n_joints)
    assert "8 neurons, 4 joints, float64, internal step 0.002 s" in head
    traj = integrate(src.network, 11.0, dt=0.002, record_rate=1 / DT)
    assert V.shape == (TICKS, 4) and z.shape == (TICKS, 16)
    assert np.abs(V - np.clip(traj.voltage[0], -15, 15)).max() <= TOL64
    assert np.abs(z - traj.z[0]).max() <= TOL64
    assert np.ptp(V) > 5.0  # it oscillates: a constant output would match nothing above
    ref = held_rollout(exp.network, DT, TICKS - 1, 0.002, voltage_limit=exp.voltage_limit)
    assert kinks.sum() > 100 and np.array_equal(kinks[:-1], ref.kinks)  # the same steps cut at the same kinks


@pytest.mark.parametrize("preset", ["thesis-table-4-1", "wave"])
def test_reference_is_mubot_integrate_open_loop(preset):
    exp = prepare(from_cpg(preset))
    traj = integrate(exp.network, 11.0, dt=0.002, record_rate=1 / DT)
    ref = held_rollout(exp.network, DT, TICKS - 1, 0.002)
    assert np.abs(ref.z - traj.z[0]).max() <= 1e-12
    assert np.abs(ref.command - traj.voltage[0]).max() <= 1e-11


def test_closed_loop_float64_matches_the_reference_with_recorded_angles(closed_loop):
    exp, phi, exe, _ = closed_loop
    assert np.abs(phi).max() > 0.1  # the body really bent: ±9.7° joints
    ticks = TICKS - 1  # one held angle per period
    _, V, z, kinks = _trace(exe, 4, ticks=ticks, angles=phi[:ticks])
    ref = held_rollout(exp.network, DT, ticks, 0.002, phi[:ticks], exp.voltage_limit)
    assert np.abs(V - ref.voltage[:-1]).max() <= TOL64
    assert np.abs(z - ref.z[:-1]).max() <= TOL64
    assert np.array_equal(kinks, ref.kinks)
    _, V_open, _, _ = _trace(exe, 4, ticks=ticks)
    assert np.abs(V_open - V).max() > 1.0  # the feedback term is in the C: open loop is another trajectory


def test_closed_loop_reference_is_the_matsuoka_equations(closed_loop):
    """Independent of mubot's kernels: SciPy's DOP853 on τ_r ẋ = −x − C y + s + F φ − b x',
    τ_a ẋ' = −x' + y (the NumPy form of mubot.physics.reference), φ held per period, 2 s."""
    exp, phi, _, _ = closed_loop
    g, n, ticks = exp.network, exp.n, 40

    def rhs(_t, z, p):
        x, xa = z[:n], z[n:]
        y = np.maximum(x, 0.0)
        return np.concatenate([(-x - g.C @ y + g.s + g.F @ p - g.b * xa) / g.tau1, (y - xa) / g.tau2])

    z, Z = g.z0(), [g.z0()]
    for k in range(ticks):
        z = solve_ivp(rhs, (0.0, DT), z, method="DOP853", rtol=1e-10, atol=1e-12, args=(phi[k],)).y[:, -1]
        Z.append(z)
    ref = held_rollout(g, DT, ticks, 0.002, phi[:ticks], exp.voltage_limit)
    ref_fine = held_rollout(g, DT, ticks, 0.001, phi[:ticks], exp.voltage_limit)
    ref_open = held_rollout(g, DT, ticks, 0.002, None, exp.voltage_limit)
    err, err_fine = np.abs(ref.z - np.array(Z)).max(), np.abs(ref_fine.z - np.array(Z)).max()
    # RK4 at 2 ms (measured 3.7e-4 on this run's angles) converging at its order (1 ms: 2.0e-5)
    assert err < 5e-4 and err_fine < err / 10.0
    assert np.abs(ref_open.z - np.array(Z)).max() > 1e-2


def test_float32_builds_agree_to_the_stated_tolerance(thesis, closed_loop):
    exp, src, exe64, exe32 = thesis
    head, V, z, _ = _trace(exe32, 4)
    assert "float32" in head
    traj = integrate(src.network, 11.0, dt=0.002, record_rate=1 / DT)
    err_open = np.abs(V - traj.voltage[0]).max()
    assert 1e-7 < err_open <= TOL32  # single precision: not the float64 result, close to it
    assert np.abs(z - traj.z[0]).max() <= TOL32
    exp_fb, phi, _, exe32_fb = closed_loop
    _, V, z, _ = _trace(exe32_fb, 4, ticks=TICKS - 1, angles=phi[:-1])
    ref = held_rollout(exp_fb.network, DT, TICKS - 1, 0.002, phi[:-1], exp_fb.voltage_limit)
    assert np.abs(V - ref.voltage[:-1]).max() <= TOL32
    assert np.abs(z - ref.z[:-1]).max() <= TOL32


def test_float32_default_export_and_its_float64_override(thesis, tmp_path):
    exp, src, exe64, _ = thesis
    write_c(src, tmp_path, float32=True)
    assert "#define MUBOT_CPG_FLOAT32" in (tmp_path / "mubot_cpg.h").read_text()
    head32, *_ = _trace(_build(tmp_path, "-Wdouble-promotion"), 4, ticks=3)
    assert "float32" in head32
    r64 = subprocess.run([str(_build(tmp_path, "-DMUBOT_CPG_FLOAT64", name="t64")), "40", "0.05"], capture_output=True, text=True)
    assert r64.stdout == subprocess.run([str(exe64), "40", "0.05"], capture_output=True, text=True).stdout
    bad = subprocess.run([CC, *FLAGS, "-DMUBOT_CPG_FLOAT32", "-DMUBOT_CPG_FLOAT64", "-c", "-o", str(tmp_path / "x.o"),
                          str(tmp_path / "mubot_cpg.c")], capture_output=True, text=True)
    assert bad.returncode != 0 and "at most one" in bad.stderr


def test_wave_preset_phase_bias_and_amplitude_mode(tmp_path):
    src = from_cpg("wave")
    write_c(src, tmp_path)
    exp = prepare(src)
    assert exp.n == 16  # 8 oscillator neurons + 8 interneurons
    text = (tmp_path / "mubot_cpg.h").read_text()
    assert "phase-bias interneurons: tau_q" in text and "amplitude mode: output gains" in text
    _, V, z, _ = _trace(_build(tmp_path), 4)
    traj = integrate(src.network, 11.0, dt=0.002, record_rate=1 / DT)
    assert np.abs(V - traj.voltage[0]).max() <= TOL64 and np.abs(z - traj.z[0]).max() <= TOL64
    assert np.abs(V[int(round(8.0 / DT)):]).max() == pytest.approx(7.5, abs=0.3)  # the amplitude mode's peak (20 Hz samples)


def test_a_stiff_network_is_exported_at_the_simulators_split_step(tmp_path):
    """The time loop splits a 2 ms step into parts while the CPG is stiff (h λ ≤ 0.5): a learned
    wave CPG with τ1 = 5 ms takes 2 parts, so its C code steps at 1 ms, and its trace is mubot's
    network integrated at 1 ms; Table 4-1's CPG keeps the 2 ms step."""
    stiff = from_cpg(load_cpg(Path(__file__).parent / "data" / "wave-trial1-seed41.toml"))
    assert prepare(stiff).step_s == 0.001 and prepare(from_cpg("thesis-table-4-1")).step_s == 0.002
    assert prepare(stiff, step_s=0.002).step_s == 0.002  # an explicit step is the caller's
    write_c(stiff, tmp_path)
    assert "integrator: RK4, step 0.001 s" in (tmp_path / "mubot_cpg.h").read_text()


def test_actuator_limit_clips_the_output(tmp_path):
    spec = cpg_from_dict(dict(load_cpg("thesis-table-2-2").to_table(), name="loud", gain_v=4.0))
    write_c(from_cpg(spec), tmp_path)
    _, V, _, _ = _trace(_build(tmp_path), 4, ticks=61)
    traj = integrate(spec.network, 3.0, dt=0.002, record_rate=1 / DT)
    assert np.abs(traj.voltage[0]).max() > 20.0  # O y goes past the limit ...
    assert np.abs(V).max() == 15.0  # ... the C clips it at exactly ±15 V
    assert np.abs(V - np.clip(traj.voltage[0], -15.0, 15.0)).max() <= TOL64


@pytest.mark.parametrize("dt, n", [(0.003, 2), (0.001, 1), (0.01, 5)])
def test_control_periods_that_are_not_whole_steps(thesis, dt, n):
    exp, _, exe, _ = thesis
    assert substeps(dt, 0.002) == n
    ticks = int(round(3.0 / dt))
    _, V, z, _ = _trace(exe, 4, ticks=ticks, dt=dt)
    ref = held_rollout(exp.network, dt, ticks, 0.002, voltage_limit=exp.voltage_limit)
    assert np.abs(z - ref.z[:-1]).max() <= TOL64 and np.abs(V - ref.voltage[:-1]).max() <= TOL64
    assert substeps(0.05 * (1 + 1e-12), 0.002) == 25 and substeps(0.05 * (1 - 1e-12), 0.002) == 25


ERRORS_C = r"""
#include <stdio.h>
#include "mubot_cpg.h"
int main(void)
{
    mubot_cpg cpg;
    mubot_real v[MUBOT_CPG_JOINTS], z_after_bad;
    volatile mubot_real zero = 0.0;
    int bad[4], ok, diverged;
    mubot_cpg_init(&cpg);
    bad[0] = mubot_cpg_step(&cpg, 0.0, NULL, v);
    bad[1] = mubot_cpg_step(&cpg, -0.05, NULL, v);
    bad[2] = mubot_cpg_step(&cpg, zero / zero, NULL, v);
    bad[3] = mubot_cpg_step(&cpg, 1e9, NULL, v);
    z_after_bad = cpg.z[0];
    ok = mubot_cpg_step(&cpg, 0.05, NULL, v);
    cpg.z[3] = 1e308;
    diverged = mubot_cpg_step(&cpg, 0.05, NULL, v);
    printf("%d %d %d %d %d %d %.17g %.17g %d\n", bad[0], bad[1], bad[2], bad[3], ok, diverged, (double)z_after_bad, (double)v[0],
           (int)sizeof(mubot_cpg));
    return 0;
}
"""


def test_step_error_codes(thesis, tmp_path):
    exp, src, _, _ = thesis
    write_c(src, tmp_path)
    (tmp_path / "errors.c").write_text(ERRORS_C)
    exe = tmp_path / "errors"
    subprocess.run([CC, *FLAGS, "-o", str(exe), str(tmp_path / "errors.c"), str(tmp_path / "mubot_cpg.c")], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert out[:4] == ["-1"] * 4  # MUBOT_CPG_BAD_DT: dt <= 0, NaN, more than 1e6 steps
    assert int(out[4]) >= 0 and out[5] == "-2"  # kinks, then MUBOT_CPG_DIVERGED
    assert float(out[6]) == 1.0 and float(out[7]) != 0.0  # the state was left alone by the bad calls; V was written
    assert int(out[8]) == 7 * 16 * 8  # no allocation: the state and its workspace are one struct


def test_driver_bad_input(thesis, tmp_path):
    exe = thesis[2]
    for args in ([], ["10"], ["x", "0.05"], ["10", "0"], ["10", "-1"], ["10", "0.05", str(tmp_path / "none.txt")]):
        assert subprocess.run([str(exe), *args], capture_output=True, text=True).returncode == 1
    short = tmp_path / "short.txt"
    short.write_text("# two rows for three ticks\n0.1 0.1 0.1 0.1\n0.1,0.1,0.1,0.1\n")
    r = subprocess.run([str(exe), "3", "0.05", str(short)], capture_output=True, text=True)
    assert r.returncode == 1 and "2 lines for 3 ticks" in r.stderr and len(r.stdout.splitlines()) == 3
    (tmp_path / "bad.txt").write_text("0.1 0.1 oops\n")
    assert subprocess.run([str(exe), "1", "0.05", str(tmp_path / "bad.txt")], capture_output=True, text=True).returncode == 1


def test_generated_files_say_where_they_came_from_and_are_reproducible(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_c(from_cpg("thesis-table-4-1"), a)
    write_c(from_cpg("thesis-table-4-1"), b)
    for name in ("mubot_cpg.h", "mubot_cpg.c", "mubot_cpg_trace.c"):
        text = (a / name).read_text()
        assert text == (b / name).read_text()
        assert f"by mubot {__version__}" in text and "'thesis-table-4-1'" in text and "a = 2.7" in text
    c = (a / "mubot_cpg.c").read_text()
    assert "#include <" not in c and "malloc" not in c  # dependency-free, no allocation
    assert "static const mubot_real C_VAL[24]" in c  # 8 mutual inhibitions + 4 links x 4 entries


def _args(**kw) -> argparse.Namespace:
    base = dict(source=None, c=None, which=None, robot=None, float32=False, overwrite=False, json=False)
    return argparse.Namespace(**{**base, **kw})


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A one-episode training run in the precomputed mode (the CPG solved ahead at 1 ms)."""
    d = tmp_path_factory.mktemp("runs") / "run"
    assert main(["train", "thesis-trial1", "--episodes", "1", "--set", "optimizer.rollouts=2", "--set", "sim.duration_s=3",
                 "--set", "mode=precomputed", "--out", str(d), "--quiet", "--json"]) == 0
    return d


def test_export_of_a_run_reproduces_its_voltages_csv(tiny_run, tmp_path, capsys):
    capsys.readouterr()
    out = tmp_path / "c"
    assert export_cmd.run(_args(source=str(tiny_run), c=str(out), which="best", json=True)) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["name"] == "thesis-trial1-best" and s["step_s"] == 0.001 and s["robot"] == "mubot-5"
    best = json.loads((tiny_run / "best.json").read_text())["parameters"]
    assert s["parameters"] == pytest.approx(best)
    header = (out / "mubot_cpg.h").read_text()
    assert "best = best rollout of the run" in header and f"b = {best['b']!r}" in header
    v_csv, rate = read_voltages_csv(tiny_run / "voltages.csv", 4)
    _, V, _, _ = _trace(_build(out), 4, ticks=v_csv.shape[0], dt=1 / rate)
    assert np.abs(V - v_csv).max() <= TOL64  # the robot replays best.json's voltages from the C
    learned = tmp_path / "learned"
    assert export_cmd.run(_args(source=str(tiny_run), c=str(learned))) == 0
    assert (learned / "mubot_cpg.c").read_text() != (out / "mubot_cpg.c").read_text()


def test_cli_copy_of_which_agrees():
    assert export_cmd.WHICH == WHICH


def test_cli_bad_inputs(tiny_run, tmp_path):
    bad = [
        (_args(source="thesis-table-4-1", c=str(tmp_path / "a"), which="best"), "--which: only with a run directory"),
        (_args(source=str(tiny_run), c=str(tmp_path / "b"), robot="mubot-9"), "--robot: not with a run directory"),
        (_args(source="no-such-cpg", c=str(tmp_path / "c")), "unknown preset"),
        (_args(source=str(tmp_path / "missing.toml"), c=str(tmp_path / "d")), "not found"),
        (_args(source="thesis-table-2-1", c=str(tmp_path / "e")), "no joint outputs"),
        (_args(source="wave", c=str(tmp_path / "f"), robot="no-such-robot"), "unknown preset"),
    ]
    for args, msg in bad:
        with pytest.raises(ConfigError, match=msg):
            export_cmd.run(args)
        assert not Path(args.c).exists()  # nothing written
    with pytest.raises(RunDirError):
        export_cmd.run(_args(source=str(tmp_path), c=str(tmp_path / "g")))  # a directory that is not a run
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not empty"):
        export_cmd.run(_args(source="wave", c=str(mine)))
    with pytest.raises(ConfigError, match="not written by mubot"):
        export_cmd.run(_args(source="wave", c=str(mine), overwrite=True))
    assert export_cmd.run(_args(source="wave", c=str(tmp_path / "h"))) == 0
    assert export_cmd.run(_args(source="thesis-table-4-1", c=str(tmp_path / "h"), overwrite=True)) == 0
    assert "'thesis-table-4-1'" in (tmp_path / "h" / "mubot_cpg.h").read_text()
    p = argparse.ArgumentParser()
    export_cmd.register(p)
    with pytest.raises(SystemExit):
        p.parse_args(["wave"])  # --c is required


def test_longer_robot_and_its_joint_count(tmp_path):
    src = resolve_source("thesis-table-4-1", robot="mubot-9")
    write_c(src, tmp_path)
    h = (tmp_path / "mubot_cpg.h").read_text()
    assert "#define MUBOT_CPG_JOINTS 8" in h and "#define MUBOT_CPG_NEURONS 16" in h
    per_module = cpg_from_dict(dict(load_cpg("thesis-table-4-1").to_table(), parameters={"b": [2.5, 2.5, 2.6, 2.5]},
                                     search={"layout": "per-module"}))
    with pytest.raises(ConfigError, match="per-module values"):
        write_c(per_module, tmp_path / "x", robot="mubot-9")


COUNTED_HPP = r"""
struct Ops { long add, mul, div, cmp; };
extern Ops ops;
struct R {  /* a double that counts the operations done on it */
    double v;
    R() : v(0) {}
    R(double x) : v(x) {}
    explicit operator long() const { return (long)v; }
    explicit operator double() const { return v; }
};
inline R operator+(R a, R b) { ops.add++; return R(a.v + b.v); }
inline R operator-(R a, R b) { ops.add++; return R(a.v - b.v); }
inline R operator*(R a, R b) { ops.mul++; return R(a.v * b.v); }
inline R operator/(R a, R b) { ops.div++; return R(a.v / b.v); }
inline R operator-(R a) { return R(-a.v); }
inline R &operator+=(R &a, R b) { ops.add++; a.v += b.v; return a; }
inline R &operator-=(R &a, R b) { ops.add++; a.v -= b.v; return a; }
inline bool operator>(R a, R b) { ops.cmp++; return a.v > b.v; }
inline bool operator<(R a, R b) { ops.cmp++; return a.v < b.v; }
inline bool operator<=(R a, R b) { ops.cmp++; return a.v <= b.v; }
inline bool operator==(R a, R b) { ops.cmp++; return a.v == b.v; }
#define float R
"""

COUNT_MAIN = r"""
#include <cstdio>
#include "counted.hpp"
#include "mubot_cpg.h"
Ops ops;
int main() {
    mubot_cpg cpg; mubot_real v[MUBOT_CPG_JOINTS];
    mubot_cpg_init(&cpg);
    for (int k = 0; k < 220; ++k) {
        Ops b = ops;
        int rc = mubot_cpg_step(&cpg, R(0.05), 0, v);
        std::printf("%d %ld %ld %ld %ld\n", rc, ops.add - b.add, ops.mul - b.mul, ops.div - b.div, ops.cmp - b.cmp);
    }
    return 0;
}
"""

#: the operations of one 50 ms step of thesis-table-4-1 on mubot-5 open loop (8 neurons, 25 RK4
#: steps), counted on the generated code: mean and largest over 11 s (docs/results.md, "The exported C")
README_COUNTS = {"mean": (9524, 7408, 1934, 4462), "max": (15499, 13232, 2438, 5966)}


@pytest.mark.skipif(CXX is None, reason="no C++ compiler: the operation count compiles the C as C++ with a counting type")
def test_operation_counts_per_step(tmp_path):
    write_c(from_cpg("thesis-table-4-1"), tmp_path)
    (tmp_path / "counted.hpp").write_text(COUNTED_HPP)
    (tmp_path / "count.cpp").write_text(COUNT_MAIN)
    exe = tmp_path / "count"
    subprocess.run([CXX, "-O1", "-x", "c++", "-DMUBOT_CPG_FLOAT32", "-include", str(tmp_path / "counted.hpp"), "-c",
                    "-o", str(tmp_path / "cpg.o"), str(tmp_path / "mubot_cpg.c")], check=True)
    subprocess.run([CXX, "-O1", "-DMUBOT_CPG_FLOAT32", "-I", str(tmp_path), "-o", str(exe), str(tmp_path / "count.cpp"),
                    str(tmp_path / "cpg.o")], check=True)
    a = np.loadtxt(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines())
    ops = a[:, 1:]
    assert ops.mean(axis=0) == pytest.approx(README_COUNTS["mean"], rel=0.005)
    assert ops.max(axis=0) == pytest.approx(README_COUNTS["max"], rel=0.005)
    # a period without kinks, counted from the code: 8 neurons, 16 states, 24 entries of C of which 12
    # are active (one neuron of each module is on), 8 of O of which 4 active; (add, mul, div, cmp)
    rhs = np.array([2 * 8 + 12 + 8, 8 + 12, 2 * 8, 24 + 8])  # one right-hand side
    rk4 = 4 * rhs + np.array([3 * 16 + 4 * 16, 1 + 3 * 16 + 3 * 16, 1, 0])  # + stages and the update
    substep = rk4 + np.array([0, 0, 1, 2 * 8 + 1])  # + the kink test
    period = 25 * substep + np.array([4 + 1 + 16, 4 + 1, 2, 8 + 8 + 3 + 16])  # + clip(O y), dt, finiteness
    assert period.tolist() == [6421, 4430, 1652, 3660]
    assert (a[:, 0] == 0).sum() > 20 and np.all(ops[a[:, 0] == 0] == period)
    assert np.all(ops[a[:, 0] > 0] > period)  # each kink costs more: a cut step, a bisection, a retry
