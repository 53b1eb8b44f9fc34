"""Video tracking against the simulator's own trajectory. Run: ``python benchmarks/run.py tracking``.

Three gaits on mubot-5, 11 s each: the travelling-wave CPG (preset ``wave``, straight), the
same with its steering (``wave-steer``, a turn of about 40°) and the thesis CPG's slow gait
(``thesis-table-4-1``, 5 mm/s). Each is written by ``mubot animate CPG --tank`` as a 1280x720,
30 fps MPEG-4 video seen by a camera tilted 5° from the vertical, with lens blur (σ = 1 px),
sensor noise (σ = 3 grey levels) and uneven light, once for each of 8 noise seeds, and read back
by ``mubot track VIDEO --json`` with no other argument (marker-less: the calibration is the
video's own checkerboard, the background its empty tank). Errors against the simulation over the
final 3 s: the mean forward speed (%), the final heading (deg), the tail-beat frequency (Hz) and
its peak-to-peak amplitude (%), the tail's truth taken from the simulated tail tip by the same
function (mubot.track.metrics.tail_beat); median, interquartile range and worst of the 8.
``--quick``: 640x360, 6 s, 2 seeds. Each (gait, seed)'s errors are cached under
``benchmarks/out/tracking/`` (delete it to rerun).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from mubot.cli.main import main
from mubot.cpg import cpg_rollout, load_cpg
from mubot.robot import load_robot
from mubot.sim import SimConfig
from mubot.sim.recording import body_heading
from mubot.track.metrics import tail_beat, tail_offset
from mubot.track.synthetic import write_tank_video

GAITS = (("straight wave gait", "wave"), ("turn", "wave-steer"), ("thesis CPG, slow gait", "thesis-table-4-1"))
SEEDS = tuple(range(8))
SETTINGS = {"fps": 30.0, "tilt_deg": 5.0, "blur": 1.0, "noise": 3.0}
CACHE = Path(__file__).resolve().parent / "out" / "tracking"
JOBS = 2  # processes (the videos are independent)


def _truth(rec) -> dict:
    T = float(rec.t[-1])
    w = (T - 3.0, T)
    m = rec.metrics(w)
    pts = rec.segment_points()[0]
    i0, i1 = rec.window_indices(w)
    centre = 0.5 * (pts[:, 1:] + pts[:, :-1]).mean(axis=1)
    f, p2p = tail_beat(rec.t[i0:i1 + 1], tail_offset(rec.t, centre, pts[:, -1], body_heading(rec.q[0]))[i0:i1 + 1])
    return {"speed": float(m["mean_forward_speed_m_s"][0]), "heading": math.degrees(float(m["final_heading_rad"][0])),
            "freq": f, "p2p": p2p}


def _track(video: Path) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["track", str(video), "--json", "--quiet", "--out", str(video.with_suffix(".csv"))]) == 0
    return json.loads(out.getvalue())


def _rollout(cpg: str, duration: float):
    robot = load_robot("mubot-5")
    spec = load_cpg(cpg).resized(robot.n_joints)
    return cpg_rollout(robot, spec.space, spec.space.defaults()[None], SimConfig(duration=duration, record_rate=500.0)).recording


def _one(cpg: str, duration: float, size: tuple[int, int], seed: int) -> dict:
    """The errors of one (gait, noise seed): the video written, tracked, compared; cached."""
    cached = CACHE / f"{cpg}-{size[0]}x{size[1]}-{duration:g}s-seed{seed}.json"
    if cached.is_file():
        return json.loads(cached.read_text())
    rec = _rollout(cpg, duration)
    truth = _truth(rec)
    with tempfile.TemporaryDirectory(prefix="mubot-tracking-") as tmp:
        video = Path(tmp) / f"{cpg}-{seed}.mp4"
        write_tank_video(rec, video, fps=SETTINGS["fps"], size=size, tilt_deg=SETTINGS["tilt_deg"], noise=SETTINGS["noise"],
                         blur=SETTINGS["blur"], seed=seed)
        got = _track(video)
    err = {"speed_pct": 100 * (got["mean_forward_speed_m_s"] / truth["speed"] - 1),
           "heading_deg": got["final_heading_deg"] - truth["heading"], "freq_hz": got["tail_beat_frequency_hz"] - truth["freq"],
           "p2p_pct": 100 * (got["tail_peak_to_peak_m"] / truth["p2p"] - 1)}
    CACHE.mkdir(parents=True, exist_ok=True)
    cached.write_text(json.dumps(err))
    return err


def run(quick: bool = False) -> list[dict]:
    size, duration, seeds = ((640, 360), 6.0, SEEDS[:2]) if quick else ((1280, 720), 11.0, SEEDS)
    tasks = [(cpg, duration, size, seed) for _, cpg in GAITS for seed in seeds]
    with ProcessPoolExecutor(max_workers=JOBS) as pool:
        errs = list(pool.map(_one, *zip(*tasks)))
    rows = []
    for k, (label, cpg) in enumerate(GAITS):
        rows.append({"gait": label, "cpg": cpg, "size": size, "duration": duration, "truth": _truth(_rollout(cpg, duration)),
                     "errors": errs[k * len(seeds):(k + 1) * len(seeds)]})
    return rows


def _stats(values) -> str:
    v = np.asarray(values)
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    worst = v[np.argmax(np.abs(v))]
    return f"{med:+.2f} ({q1:+.2f}…{q3:+.2f}; worst {worst:+.2f})"


def table(rows: list[dict]) -> str:
    r0 = rows[0]
    out = [f"{r0['size'][0]}x{r0['size'][1]}, {SETTINGS['fps']:g} fps, {r0['duration']:g} s, tilt {SETTINGS['tilt_deg']:g}°, "
           f"blur σ {SETTINGS['blur']:g} px, noise σ {SETTINGS['noise']:g}, {len(r0['errors'])} noise seeds: median (IQR; worst)", "",
           "| gait (CPG preset) | simulated speed, heading, tail beat | speed error % | final heading error ° | "
           "tail-beat frequency error Hz | tail peak-to-peak error % |", "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        t, e = r["truth"], r["errors"]
        out.append(f"| {r['gait']} (`{r['cpg']}`) | {t['speed']:.4f} m/s, {t['heading']:+.2f}°, {t['freq']:.2f} Hz, "
                   f"{1000 * t['p2p']:.1f} mm | " + " | ".join(_stats([x[k] for x in e])
                                                         for k in ("speed_pct", "heading_deg", "freq_hz", "p2p_pct")) + " |")
    return "\n".join(out)
