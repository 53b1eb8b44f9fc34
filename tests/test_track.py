"""Measuring the robot from video: calibration against a known camera, the tracker against the
simulator's own trajectory (marker-less and with markers), every bad input as one line with
nothing told, and the loop simulator → synthetic video → mubot track --tell → a mubot learn run."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from mubot.calibrate.measurements import read_measurements
from mubot.cli.main import main
from mubot.cpg import cpg_rollout, load_cpg
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate, sine
from mubot.sim.recording import body_heading
from mubot.track import open_video, read_calibration, sidecar, summary, track_video, write_tank_video
from mubot.track.calibration import from_checkerboard, from_corners, from_two_points
from mubot.track.metrics import tail_beat, tail_offset
from mubot.track.synthetic import BOARD, _background, background_sidecar, tank_scene
from mubot.train.rundir import read_json

SIZE = (320, 180)
DURATION = 3.0


def _rollout(cpg: str = "wave", duration: float = DURATION, **params):
    robot = load_robot("mubot-5")
    spec = load_cpg(cpg).resized(robot.n_joints)
    x = spec.space.defaults()
    for k, v in params.items():
        x[spec.space.names.index(k)] = v
    return cpg_rollout(robot, spec.space, x[None], SimConfig(duration=duration, record_rate=500.0)).recording


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    """A 3 s wave gait at 320x180, 30 fps, 5° tilt, blur and noise, and its rollout."""
    d = tmp_path_factory.mktemp("video")
    rec = _rollout()
    write_tank_video(rec, d / "tank.mp4", fps=30.0, size=SIZE, tilt_deg=5.0, noise=2.0, blur=0.8)
    return d / "tank.mp4", rec


def _truth(rec, window):
    m = rec.metrics(window)
    pts = rec.segment_points()[0]
    i0, i1 = rec.window_indices(window)
    centre = 0.5 * (pts[:, 1:] + pts[:, :-1]).mean(axis=1)
    f, p2p = tail_beat(rec.t[i0:i1 + 1], tail_offset(rec.t, centre, pts[:, -1], body_heading(rec.q[0]))[i0:i1 + 1])
    return {k: float(v[0]) for k, v in m.items()} | {"tail_beat_frequency_hz": f, "tail_peak_to_peak_m": p2p}


# --- calibration


def test_checkerboard_and_corner_homographies_recover_a_known_camera(tmp_path, capsys):
    """The camera of a synthetic scene (a pinhole model, 8° of tilt) is known in closed form: the
    board found by OpenCV and the four tank corners must give its inverse back."""
    pts = np.array([[[0.0, 0.0], [0.3, 0.05]]])
    scene = tank_scene(pts, (640, 360), tilt_deg=8.0)
    img = _background(scene)
    cv2.imwrite(str(tmp_path / "board.png"), img)
    assert main(["track", "--calibrate", str(tmp_path / "board.png"), "--checkerboard", f"{BOARD[0]},{BOARD[1]},{scene.square!r}",
                 "--calibration", str(tmp_path / "cal.toml"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["method"] == "checkerboard" and res["rms_px"] < 0.5
    cal = read_calibration(tmp_path / "cal.toml")
    x0, y0, x1, y1 = scene.tank
    world = np.array([[x, y] for x in np.linspace(x0, x1, 5) for y in np.linspace(y0, y1, 4)])
    px = scene.px(world)
    got = cal.to_world(px)
    # the board's frame: origin at its first inner corner, axes those of the tank
    origin = np.array(scene.board_origin) + scene.square
    err = np.abs(got - (world - origin)).max()
    assert err < 0.008 * (x1 - x0), err  # under 1 % of the tank anywhere in it, from a board on a strip along one side
    exact = from_corners(scene.px(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])), (x1 - x0, y1 - y0), scene.size)
    np.testing.assert_allclose(exact.to_world(px), world - [x0, y0], atol=1e-6 * (x1 - x0))  # exact up to float32 corners
    assert exact.metres_per_pixel(px[0]) == pytest.approx(np.sqrt(abs(np.linalg.det(_jacobian(scene, world[0])))), rel=1e-4)


def _jacobian(scene, xy):
    """d(pixel)/d(world) at xy by central differences, inverted: m per px along each axis."""
    h = 1e-6
    J = np.column_stack([(scene.px(xy + [h, 0]) - scene.px(xy - [h, 0]))[0] / (2 * h),
                         (scene.px(xy + [0, h]) - scene.px(xy - [0, h]))[0] / (2 * h)])
    return np.linalg.inv(J)


def test_two_points_and_mirrored_corners():
    cal = from_two_points((100, 200), (300, 200), 0.5, (640, 360))
    np.testing.assert_allclose(cal.to_world(np.array([[300.0, 100.0]])), [[0.5, 0.25]])  # y up
    with pytest.raises(Exception, match="mirrors the tank"):
        from_corners([(10, 10), (600, 10), (600, 300), (10, 300)], (1.0, 0.5), (640, 360))  # y down the image


# --- tracking against the simulator


@pytest.mark.parametrize("marker", [None, "red,green"])
def test_track_matches_the_simulation(video, marker, tmp_path, capsys, monkeypatch):
    """Marker-less (background subtraction) and with markers: speed within 2 %, final heading
    within 2°, tail beat within 0.1 Hz of the simulator's own trajectory."""
    path, rec = video
    monkeypatch.chdir(tmp_path)
    argv = ["track", str(path), "--json", "--quiet"] + (["--marker", marker] if marker else [])
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    truth = _truth(rec, (0.0, DURATION))
    assert got["mode"] == ("marker" if marker else "background") and got["window_s"] == [0.0, DURATION]
    assert got["mean_forward_speed_m_s"] == pytest.approx(truth["mean_forward_speed_m_s"], rel=0.02)
    assert abs(got["final_heading_deg"] - math.degrees(truth["final_heading_rad"])) < 2.0
    assert abs(got["tail_beat_frequency_hz"] - truth["tail_beat_frequency_hz"]) < 0.1
    assert got["body_length_m"] == pytest.approx(0.16, rel=0.05)  # blur spreads the ends
    rows = np.loadtxt(tmp_path / "track.csv", delimiter=",", skiprows=1)
    assert rows.shape == (91, 8) and rows[0, 1:4].tolist() == [0.0, 0.0, 0.0]  # the start frame, as a simulation's


def test_marker_less_without_an_empty_tank_uses_the_median_of_frames(tmp_path):
    """The best sine gait (0.37 m/s once under way) is away from its start for most of 6 s: the
    median of the frames is the empty tank."""
    rec = simulate(load_robot("mubot-5"), sine(15.0, 8.75, 1.31), SimConfig(duration=6.0, record_rate=500.0))
    write_tank_video(rec, tmp_path / "fast.mp4", fps=30.0, size=(480, 270), tilt_deg=5.0, noise=2.0)
    background_sidecar(tmp_path / "fast.mp4").unlink()
    tr = track_video(open_video(tmp_path / "fast.mp4"), read_calibration(sidecar(tmp_path / "fast.mp4")))
    got, truth = summary(tr, (-3.0, 0.0)), _truth(rec, (3.0, 6.0))
    assert got["mean_forward_speed_m_s"] == pytest.approx(truth["mean_forward_speed_m_s"], rel=0.02)


def test_measurements_rows_are_what_mubot_calibrate_reads(video, tmp_path, capsys, monkeypatch):
    path, rec = video
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert main(["track", str(path), "--window", "-2,0", "--measurements", "data/m.csv", "--gait", "cpg wave", "--quiet"]) == 0
    capsys.readouterr()
    rows = read_measurements(tmp_path / "data" / "m.csv")
    truth = _truth(rec, (1.0, DURATION))
    assert len(rows) == 2 and rows[0].kind == "cpg" and rows[0].args == ("wave",)
    assert rows[0].duration == pytest.approx(DURATION) and rows[0].window == pytest.approx((1.0, DURATION))
    assert rows[1].values["speed_m_s"] == pytest.approx(truth["mean_forward_speed_m_s"], rel=0.02)
    shutil.copy(path, tmp_path / "b.mp4")
    for suffix in (".calibration.toml", ".background.png"):
        shutil.copy(path.with_name(path.stem + suffix), tmp_path / ("b" + suffix))
    assert main(["track", str(path), "b.mp4", "--measurements", "data/m.csv", "--gait", "sine 10 3 0.8",
                 "--gait", "cpg wave", "--json"]) == 0  # several videos, one gait each
    out = json.loads(capsys.readouterr().out)
    assert [r["video"] for r in out["tracks"]] == [str(path), "b.mp4"] and (tmp_path / "b.track.csv").is_file()
    rows = read_measurements(tmp_path / "data" / "m.csv")
    assert [r.kind for r in rows] == ["cpg", "cpg", "sine", "cpg"] and rows[2].args == (10.0, 3.0, 0.8)
    assert rows[3].values["speed_m_s"] == pytest.approx(out["tracks"][1]["mean_forward_speed_m_s"], rel=1e-5)


# --- bad input: one line, exit 2, nothing written, nothing told


def _files(cwd: Path) -> dict:
    """Every file and its modification time (the run's lock is touched by any reader)."""
    return {str(p.relative_to(cwd)): p.stat().st_mtime_ns for p in cwd.rglob("*") if p.name != ".lock"}


def _one_line(argv, capsys, cwd: Path, message: str):
    before = _files(cwd)
    assert main(argv) == 2, argv
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err, err
    after = _files(cwd)
    assert after == before, f"{argv} changed {set(after.items()) ^ set(before.items())}"


def _leaving_video(src: Path, dst: Path) -> None:
    """The synthetic video cropped so that the swimming robot's head crosses the right edge."""
    info = open_video(src)
    cap = cv2.VideoCapture(str(src))
    cal = read_calibration(sidecar(src))
    ok, first = cap.read()
    blob_right = max(u for u, v in cal.to_image(np.array([[0.0, 0.0]])))  # the head tip at t = 0
    w = int(blob_right) + 6
    w -= w % 2
    out = cv2.VideoWriter(str(dst), cv2.VideoWriter_fourcc(*"mp4v"), info.fps, (w, info.size[1]))
    while ok:
        out.write(np.ascontiguousarray(first[:, :w]))
        ok, first = cap.read()
    out.release()
    from_two_points((0, 0), (100, 0), 0.1, (w, info.size[1])).write(sidecar(dst))
    empty = cv2.imread(str(background_sidecar(src)))
    cv2.imwrite(str(background_sidecar(dst)), np.ascontiguousarray(empty[:, :w]))


def test_every_bad_input_is_one_line_and_nothing_is_told(video, tmp_path, capsys, monkeypatch):
    path, _ = video
    monkeypatch.chdir(tmp_path)
    for suffix in (".calibration.toml", ".background.png", ".mp4"):
        shutil.copy(path.with_name(path.stem + suffix), tmp_path / ("tank" + suffix))
    (tmp_path / "text.mp4").write_text("not a video")
    shutil.copy(tmp_path / "tank.calibration.toml", tmp_path / "text.calibration.toml")
    (tmp_path / "empty.mp4").write_bytes(b"")
    small = from_two_points((0, 0), (100, 0), 0.1, (640, 360))
    small.write(tmp_path / "other.toml")
    _leaving_video(tmp_path / "tank.mp4", tmp_path / "leaving.mp4")
    run = tmp_path / "run"
    assert main(["learn", "init", "--out", str(run), "--set", "optimizer.rollouts=2", "--set", "sim.duration_s=3.0", "--json"]) == 0
    assert main(["ask", str(run), "--json"]) == 0
    capsys.readouterr()
    pending = (run / "pending.json").read_text()
    cases = [
        (["track", "text.mp4", "--tell", str(run)], "not a video OpenCV can read"),
        (["track", "empty.mp4", "--calibration", "other.toml"], "empty.mp4"),
        (["track", "missing.mp4"], "not found"),
        (["track", "tank.mp4", "--marker", "blue", "--tell", str(run)], "--marker: blue not found in frames 0-90"),
        (["track", "tank.mp4", "--marker", "purple"], "--marker: expected HEAD[,TAIL] colours"),
        (["track", "leaving.mp4", "--tell", str(run)], "the robot leaves the frame at t ="),
        (["track", "tank.mp4", "--calibration", "other.toml", "--tell", str(run)], "made for 640x360 images, the video is 320x180"),
        (["track", "--calibrate", "tank.mp4", "--checkerboard", "9,6,0.02", "--calibration", "c.toml"], "no board of 9x6"),
        (["track", "--calibrate", "tank.mp4", "--corners", "0,0,100,0,100,100,0,100", "--tank", "1,1", "--calibration", "c.toml"],
         "mirrors the tank"),
        (["track", "--calibrate", "tank.mp4", "--points", "5,5,5,5", "--distance", "1", "--calibration", "c.toml"], "px apart"),
        (["track", "tank.mp4", "--window", "-5,0", "--tell", str(run)], "does not fit in the 3 s video"),
        (["track", "tank.mp4", "--tell", str(tmp_path)], "config.toml"),
        (["track", "tank.mp4", "--tell", str(run), "--id", "1-7"], "1-7 is not a set of the open episode 1"),
        (["track", "tank.mp4", "--measurements", "m.csv", "--gait", "walk 3"], "--gait: expected 'sine"),
        (["animate", "wave", "--tank", "--out", "t.gif"], "--out: expected a .mp4 or .avi file"),
        (["animate", "wave", "--tilt", "5"], "--tilt: only with --tank"),
    ]
    for argv, message in cases:  # (--quiet: errors found while tracking come after the progress bar)
        _one_line(argv + (["--quiet"] if argv[0] == "track" and "--calibrate" not in argv else []), capsys, tmp_path, message)
    assert (run / "pending.json").read_text() == pending


# --- into the loop


def test_track_tell_drives_a_learn_run_like_the_true_rewards(tmp_path, capsys, monkeypatch):
    """Simulator → synthetic video → mubot track --tell on a mubot learn run (PGPE on the wave CPG,
    3 sets of a 3 s rollout): each told reward within 2 % of the simulated one, and the
    optimiser's step within 10 % of the one the true rewards give."""
    monkeypatch.chdir(tmp_path)
    sets = ["--set", "optimizer.name=pgpe", "--set", "optimizer.rollouts=3", "--set", "sim.duration_s=3.0", "--episodes", "1"]
    for d in ("video", "true"):
        assert main(["learn", "init", "wave-trial1", "--out", d, *sets, "--json"]) == 0
    capsys.readouterr()
    told, true = [], []
    for _ in range(3):
        assert main(["ask", "video", "--json"]) == 0
        asked = json.loads(capsys.readouterr().out)
        assert main(["ask", "true", "--json"]) == 0
        capsys.readouterr()
        assert main(["animate", asked["cpg_toml"], "--tank", "--duration", "3", "--size", "320x180", "--noise", "2",
                     "--blur", "0.8", "--out", "v.mp4", "--quiet"]) == 0
        capsys.readouterr()
        assert main(["simulate", "--cpg", asked["cpg_toml"], "--duration", "3", "--json", "--window", "0,3"]) == 0
        speed = json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"]
        # the head marker: a sampled gait may swim backwards, which the body alone cannot tell
        assert main(["track", "v.mp4", "--marker", "red", "--tell", "video", "--id", asked["id"], "--json", "--quiet"]) == 0
        res = json.loads(capsys.readouterr().out)
        told.append(res["reward"])
        true.append(10.0 * speed)
        assert main(["tell", "true", "--id", asked["id"], f"--reward={true[-1]!r}", "--json"]) == 0
        ref = json.loads(capsys.readouterr().out)
        assert abs(res["reward"] - true[-1]) < 0.02 * abs(true[-1]) + 0.005  # 2 %, or 0.5 mm/s for a gait that barely moves
    assert res["tell_stepped"] is True and ref["stepped"] is True
    mu0 = read_json(Path("video") / "meta.json")["initial"]["parameters"]
    step_video = np.array([res["tell_mean"][k] - mu0[k] for k in mu0])
    step_true = np.array([ref["mean"][k] - mu0[k] for k in mu0])
    assert np.linalg.norm(step_true) > 0 and np.linalg.norm(step_video - step_true) < 0.1 * np.linalg.norm(step_true)
    assert read_json(Path("video") / "checkpoint.json")["episodes_done"] == 1
