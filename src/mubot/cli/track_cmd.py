"""``mubot track``: measure the robot in a top-view video of the tank (OpenCV); calibrate a
camera (``--calibrate IMAGE``), tell the result to a run (``--tell``), add a measurements row."""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
from pathlib import Path

from ..errors import ConfigError, check_number
from .common import emit, parse_floats, writable_file


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("video", nargs="*", metavar="VIDEO", help="a top-view video of the tank (anything OpenCV reads); "
                   "several with --measurements, one --gait each")
    p.add_argument("--calibrate", metavar="IMAGE", help="make a calibration from an image (or a video's first frame) and "
                   "write it to --calibration, with --points and --distance, --corners and --tank, or --checkerboard")
    p.add_argument("--points", metavar="U1,V1,U2,V2", help="with --calibrate: two pixels a known --distance apart (a square camera)")
    p.add_argument("--distance", type=float, metavar="M", help="with --points: their distance in m")
    p.add_argument("--corners", metavar="U1,V1,…,U4,V4", help="with --calibrate: the tank's corners in px, counter-clockwise "
                   "seen from above from its origin, along x first")
    p.add_argument("--tank", metavar="W,H", help="with --corners: the tank's inner length and width in m")
    p.add_argument("--checkerboard", metavar="COLS,ROWS,SQUARE_M", help="with --calibrate: a printed board's inner corners and square (m)")
    p.add_argument("--calibration", metavar="FILE.toml", help="pixels to metres (default: STEM.calibration.toml beside the video)")
    p.add_argument("--background", metavar="IMAGE", help="the empty tank (default: STEM.background.png beside the video, "
                   "else the median of frames)")
    p.add_argument("--marker", metavar="HEAD[,TAIL]", help="follow coloured markers (red, orange, yellow, green, cyan, blue, "
                   "magenta); default: the body alone, by background subtraction")
    p.add_argument("--window", metavar="T0,T1", help="the metrics' window in s, from the end when both <= 0 (default -3,0: the final 3 s)")
    p.add_argument("--out", metavar="FILE.csv", help="the track, a row a frame (default track.csv; with several VIDEOs "
                   "STEM.track.csv beside each)")
    p.add_argument("--midline", action="store_true", help="add the body's midline points to --out")
    p.add_argument("--tell", metavar="RUN", help="tell the reward of the run's own definition to this mubot learn run")
    p.add_argument("--id", help="with --tell: the asked set (default: the oldest waiting)")
    p.add_argument("--power", type=float, metavar="W", help="with --tell: the measured mean power per actuator (W), "
                   "for rewards with power terms")
    p.add_argument("--measurements", metavar="OUT.csv", help="append the run's row to a measurements file of mubot calibrate")
    p.add_argument("--gait", metavar="COMMAND", action="append", help="with --measurements: what drove the robot ('sine A F LAG', "
                   "'voltages FILE.csv', 'cpg PRESET_OR_TOML')")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def _calibrate(args: argparse.Namespace) -> int:
    from ..track.calibration import from_checkerboard, from_corners, from_two_points
    from ..track.video import read_image

    if not args.calibration:
        raise ConfigError("--calibration: needed with --calibrate (the FILE.toml to write)")
    out = writable_file(args.calibration, "--calibration", (".toml",))
    given = [k for k in ("points", "corners", "checkerboard") if getattr(args, k)]
    if len(given) != 1:
        raise ConfigError("--calibrate: give one of --points (with --distance), --corners (with --tank) or --checkerboard")
    img = read_image(args.calibrate)
    size = (img.shape[1], img.shape[0])
    if args.points:
        if args.distance is None:
            raise ConfigError("--distance: needed with --points (their distance in m)")
        u1, v1, u2, v2 = parse_floats(args.points, "--points", 4)
        cal = from_two_points((u1, v1), (u2, v2), check_number(args.distance, "--distance", minimum=0.0, strict_min=True), size)
    elif args.corners:
        if not args.tank:
            raise ConfigError("--tank: needed with --corners (the tank's W,H in m)")
        cal = from_corners(parse_floats(args.corners, "--corners", 8), tuple(parse_floats(args.tank, "--tank", 2)), size)
    else:
        cols, rows, square = parse_floats(args.checkerboard, "--checkerboard", 3)
        if not (cols.is_integer() and rows.is_integer()):
            raise ConfigError(f"--checkerboard: COLS and ROWS are whole numbers of inner corners, got {args.checkerboard!r}")
        cal = from_checkerboard(img, int(cols), int(rows), square)
    cal.write(out)
    res = {"calibration": str(out), "method": cal.method, "image_size": list(cal.image_size), "rms_px": cal.rms_px,
           "mm_per_px_centre": 1000 * cal.metres_per_pixel((size[0] / 2, size[1] / 2))}
    if args.json:
        emit(res, True)
    else:
        print(f"mubot track: {cal.method} calibration of {size[0]}x{size[1]} images ({res['mm_per_px_centre']:.3g} mm/px at "
              f"the centre, RMS {cal.rms_px:.2g} px) -> {out}")
    return 0


def _window(text: str | None) -> tuple[float, float]:
    if not text:
        return (-3.0, 0.0)
    t0, t1 = parse_floats(text, "--window", 2)
    if not t0 < t1 or (t0 < 0 < t1):
        raise ConfigError(f"--window: expected T0 < T1, both >= 0 (s from the start) or both <= 0 (from the end), got {text!r}")
    return (t0, t1)


def _inputs(args: argparse.Namespace):
    """Everything a tracking needs, checked before reading a frame."""
    from ..track.calibration import read_calibration
    from ..track.segment import check_marker
    from ..track.synthetic import background_sidecar, sidecar
    from ..track.tracker import read_background
    from ..track.video import open_video

    if not args.video:
        raise ConfigError("VIDEO: missing (or give --calibrate IMAGE)")
    if not Path(args.video).is_file():
        raise ConfigError(f"VIDEO: file {args.video!r} not found")
    for opt in ("points", "distance", "corners", "tank", "checkerboard"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt}: only with --calibrate")
    writable_file(args.out, "--out", (".csv",))
    if bool(args.measurements) != bool(args.gait):
        raise ConfigError("--measurements and --gait: give both (the file and what drove the robot)")
    if args.measurements:
        writable_file(args.measurements, "--measurements", (".csv",))
    if args.id is not None and not args.tell:
        raise ConfigError("--id: only with --tell")
    if args.power is not None:
        if not args.tell:
            raise ConfigError("--power: only with --tell")
        check_number(args.power, "--power", minimum=0.0)
    window = _window(args.window)
    marker = check_marker(args.marker) if args.marker else (None, None)
    cal_path = args.calibration or sidecar(args.video)
    if not args.calibration and not Path(cal_path).is_file():
        raise ConfigError(f"--calibration: none given and no {Path(cal_path).name} beside the video; make one with "
                          "mubot track --calibrate IMAGE")
    cal = read_calibration(cal_path)
    bg_path = args.background or (background_sidecar(args.video) if background_sidecar(args.video).is_file() else None)
    background = read_background(bg_path) if bg_path else None
    info = open_video(args.video)
    cal.check_frame(info.size)
    if window[1] > info.duration + 1e-9 or -window[0] > info.duration + 1e-9:
        raise ConfigError(f"--window: {window[0]:g},{window[1]:g} does not fit in the {info.duration:g} s video")
    return info, cal, marker, window, background


def _tell(args: argparse.Namespace, cfg, track, summary: dict) -> dict:
    from ..rewards import absolute_window
    from ..track.metrics import track_metrics
    from ..track.reward import track_reward
    from ..train.external import tell

    duration = cfg.sim.duration
    reward = track_reward(track, cfg.reward, cfg.robot.n_joints, args.power)
    w = absolute_window(cfg.reward.window(duration), float(track.t[-1]))
    speed = float(track_metrics(track, w)["mean_forward_speed_m_s"][0])
    res = tell(args.tell, reward, speed=speed, power=args.power, ident=args.id)
    return {"reward": reward, "speed_m_s": speed, **{f"tell_{k}": v for k, v in res.items()}}


def _need_opencv() -> None:
    try:
        import cv2  # noqa: F401
    except ModuleNotFoundError:
        raise ConfigError("mubot track needs OpenCV: pip install 'mubot[video]'") from None


def run(args: argparse.Namespace) -> int:
    _need_opencv()
    if args.calibrate:
        return _calibrate(args)
    videos, gaits = list(args.video or []), list(args.gait or [])
    if len(videos) > 1:
        return _several(args, videos, gaits)
    if len(gaits) > 1:
        raise ConfigError(f"--gait: one per VIDEO, got {len(gaits)} for {len(videos)}")
    args.video, args.gait, args.out = (videos or [None])[0], (gaits or [None])[0], args.out or "track.csv"
    return _one(args, _inputs(args))


def _several(args: argparse.Namespace, videos: list[str], gaits: list[str]) -> int:
    """Several videos into one measurements file: every input checked before the first is tracked."""
    if not args.measurements or len(gaits) != len(videos):
        raise ConfigError(f"VIDEO: {len(videos)} videos need --measurements and one --gait each (got {len(gaits)})")
    for opt in ("tell", "out"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt}: with one VIDEO only (several write STEM.track.csv beside each)")
    jobs = []
    for v, g in zip(videos, gaits):
        ns = copy.copy(args)
        ns.video, ns.gait, ns.json, ns.quiet = v, g, True, True
        ns.out = str(Path(v).with_name(f"{Path(v).stem}.track.csv"))
        jobs.append((ns, _inputs(ns)))
    results = []
    for ns, prepared in jobs:
        with contextlib.redirect_stdout(io.StringIO()) as out:
            _one(ns, prepared)
        results.append(json.loads(out.getvalue()))
    res = {"measurements": str(args.measurements), "tracks": results}
    if args.json:
        emit(res, True)
    else:
        for r in results:
            print(f"mubot track: {r['video']}: {r['mean_forward_speed_m_s']:.4g} m/s -> {args.measurements}, {r['out']}")
    return 0


def _one(args: argparse.Namespace, prepared) -> int:
    """One video: track, summary, and what was asked of it (tell, a measurements row, track.csv)."""
    from ..track.io import append_measurement, gait_command, write_track_csv
    from ..track.metrics import SUMMARY_KEYS, summary
    from ..track.reward import external_run_config
    from ..track.tracker import track_video
    from .progress import Bar

    info, cal, marker, window, background = prepared
    cfg = external_run_config(args.tell, args.power) if args.tell else None
    if cfg is not None and abs(info.duration - cfg.sim.duration) > 1.5 / info.fps:
        raise ConfigError(f"VIDEO: {info.duration:.3f} s long, the run's rollouts last {cfg.sim.duration:g} s; trim the "
                          "video to the rollout")
    command = gait_command(args.gait, Path(args.measurements)) if args.gait else None
    bar = Bar("mubot track", not (args.json or args.quiet), " frames")
    track = track_video(info, cal, marker, background, progress=bar)
    res = {"video": str(info.path), **summary(track, window), "calibration": cal.method}
    if cfg is not None:
        res.update(_tell(args, cfg, track, res))
    if command is not None:
        res["measurements"] = str(append_measurement(args.measurements, command, res))
    res["out"] = str(write_track_csv(args.out, track, args.midline))
    if args.json:
        emit(res, True)
    else:
        print(f"mubot track: {info.path.name}, {res['frames']} frames at {info.fps:g} fps ({res['mode']}), "
              f"window {res['window_s'][0]:g}–{res['window_s'][1]:g} s")
        emit(res, False, [(k, res[k], u) for k, u in SUMMARY_KEYS])
        if cfg is not None:
            print(f"  told {args.tell} {res['tell_id']}: reward {res['reward']:.4g}")
        print(f"  wrote {res['out']}")
    return 0
