"""``mubot tune``: search training settings with Optuna; the best become a training TOML."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError, check_int
from .common import emit, writable_dir


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("tune", metavar="TUNE.toml", help="base training config, the space of settings, trials (see docs/cluster.md)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: trials in this process, with pruning (default); ray: trials as Ray tasks")
    p.add_argument("--address", default="", help="with --backend ray: the cluster (host:port or auto)")
    p.add_argument("--workers", type=int, default=1, help="trials at once (default 1: deterministic)")
    p.add_argument("--out", metavar="DIR", help="study directory (default tunes/NAME); rerun to continue it")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..cluster.ray_support import connect
    from ..cluster.study import check_out, run_tune
    from ..cluster.tune import load_tune

    tune = load_tune(args.tune)
    check_int(args.workers, "--workers", minimum=1, maximum=10_000)
    if args.address and args.backend != "ray":
        raise ConfigError("--address: only with --backend ray")
    out = Path(args.out or Path("tunes") / tune.name)
    writable_dir(out, "--out", empty=False)
    check_out(out, tune)
    if args.backend == "ray":  # joined now: an unreachable cluster is one line before any other output
        connect(args.address, num_cpus=args.workers, field="--backend ray")
    if not args.json:
        print(f"mubot tune: {tune.name}: {tune.trials} trials of {tune.base} ({', '.join(d.key for d in tune.space)}) "
              f"-> {out}", file=sys.stderr)

    def progress(number: int, outcome: str) -> None:
        if not args.json:
            print(f"mubot tune: trial {number}: {outcome}", file=sys.stderr, flush=True)

    try:
        res = run_tune(tune, out, backend=args.backend, workers=args.workers, address=args.address, progress=progress)
    except KeyboardInterrupt:
        sys.stderr.write(f"mubot tune: interrupted; the unfinished trial reruns when the same command continues the "
                         f"study in {out}\n")
        return 130
    if args.json:
        emit(res, True)
        return 0
    print(f"mubot tune: {res['completed']} of {res['trials']} trials completed ({res['pruned']} pruned) in "
          f"{res['wall_s']:.1f} s; best trial {res['best_trial']}: {tune.objective} = {res['best_value']:.6g}")
    for k, v in res["best_params"].items():
        print(f"  {k} = {v!r}  (importance {res['importance'].get(k, float('nan')):.2f})")
    print(f"  wrote {res['best_toml']} (mubot train {res['best_toml']}), {res['trials_csv']}, {res['figure']}")
    return 0
