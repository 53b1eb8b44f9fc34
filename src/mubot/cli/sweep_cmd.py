"""``mubot sweep``: many trainings over axes of settings, on a local process pool or Ray."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError, check_int
from .common import emit, writable_dir
from .progress import Bar


#: sweeps of more runs than this need --yes (a typo in an axis can ask for days of training)
LARGE = 1000


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", metavar="SWEEP.toml", help="base training config, axes of settings, seeds (see docs/cluster.md)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool on this machine (default); ray: one Ray task per run")
    p.add_argument("--address", default="", help="with --backend ray: the cluster (host:port or auto; default: a local Ray)")
    p.add_argument("--workers", type=int, help="runs at once (default: the CPU count; with ray, the local Ray's CPUs)")
    p.add_argument("--out", metavar="DIR", help="sweep directory (default sweeps/NAME)")
    p.add_argument("--resume", action="store_true", help="finish the sweep in --out: skip finished runs, resume the others")
    p.add_argument("--yes", action="store_true", help=f"run a sweep of more than {LARGE} runs")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def run(args: argparse.Namespace) -> int:
    from ..cluster import load_sweep, run_sweep
    from ..cluster.runner import check_resume
    from ..cluster.ray_support import connect

    sweep = load_sweep(args.sweep)
    if args.workers is not None:
        check_int(args.workers, "--workers", minimum=1, maximum=100_000)
    if args.address and args.backend != "ray":
        raise ConfigError("--address: only with --backend ray")
    if args.backend == "ray":  # joined now: an unreachable cluster is one line before any other output
        connect(args.address, num_cpus=args.workers, field="--backend ray")
    out = Path(args.out or Path("sweeps") / sweep.name)
    if args.resume:
        check_resume(out, sweep)
        writable_dir(out, "--out", empty=False)
    else:
        writable_dir(out, "--out", hint=" (pass --resume to finish that sweep)")
    if sweep.size > LARGE and not args.yes:
        raise ConfigError(f"sweep: {sweep.size} runs; pass --yes to run more than {LARGE}")
    show = not (args.json or args.quiet)
    # every point validated before anything is written (a large sweep shows it going)
    n = len(sweep.points(progress=Bar("mubot sweep: checking", show, " runs")))
    if show:
        print(f"mubot sweep: {sweep.name}: {n} runs on {args.backend} -> {out}", file=sys.stderr)
    try:
        res = run_sweep(sweep, out, backend=args.backend, workers=args.workers, address=args.address,
                        resume=args.resume, progress=Bar("mubot sweep", not (args.json or args.quiet), " runs", delay=0.0))
    except KeyboardInterrupt:
        sys.stderr.write(f"\nmubot sweep: interrupted; finish with: mubot sweep {args.sweep} --resume --out {out}\n")
        return 130
    if args.json:
        emit(res, True)
    else:
        print(f"mubot sweep: {res['runs']} runs ({res['ran']} run now, {res['skipped']} already finished) in "
              f"{res['wall_s']:.1f} s -> {res['summary_csv']}, {res['report']}")
    return 0
