"""``mubot train``: learn CPG parameters with PGPE (thesis ch. 5)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import ConfigError
from .common import emit, writable_dir


def register(p: argparse.ArgumentParser) -> None:
    from ..presets import PresetDir  # not the trainer: --help must not load the simulator

    p.add_argument("config", nargs="?", default=None, metavar="PRESET_OR_TOML",
                   help=f"training preset ({', '.join(PresetDir('mubot.train', 'config').names())}) or TOML file "
                        "(default thesis-trial1)")
    p.add_argument("--out", metavar="DIR", help="run directory (default runs/NAME, numbered if taken)")
    p.add_argument("--episodes", type=int, help="episodes in total (with --resume: continue up to this many)")
    p.add_argument("--seed", type=int, help="random seed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a setting, e.g. optimizer.alpha_mu=0.2, sim.duration_s=5 (repeatable)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint, in place")
    p.add_argument("--json", action="store_true", help="print the final summary as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


class _Progress:
    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.last = 0.0

    def __call__(self, p: dict) -> None:
        if not self.enabled:
            return
        n, N = p["episode"], p["episodes"]
        width = 24
        fill = int(width * n / N)
        line = (f"episode {n:>4}/{N}  reward {p['reward_mean']:+.4g} ± {p['reward_std']:.3g}  "
                f"best {p['best_speed_m_s']:.4f} m/s  [{'#' * fill}{'.' * (width - fill)}]  {p['elapsed_s']:.1f} s")
        if self.tty:
            sys.stderr.write("\r" + line + ("\n" if n == N else ""))
            sys.stderr.flush()
        elif n == N or n == 1 or time.monotonic() - self.last > 2.0:
            sys.stderr.write(line + "\n")
            self.last = time.monotonic()


def _default_out(name: str) -> Path:
    base = Path("runs") / name
    if not base.exists() or not any(base.iterdir()):
        return base
    k = 2
    while (Path("runs") / f"{name}-{k}").exists():
        k += 1
    return Path("runs") / f"{name}-{k}"


def run(args: argparse.Namespace) -> int:
    import tomllib

    from ..train.config import apply_overrides, load_train_config, resolve
    from ..train.loop import Interrupted, train
    from ..train.rundir import check_run_dir

    if args.resume:
        if args.config or args.out or args.seed is not None or args.set:
            raise ConfigError("--resume: continues a run as configured; give only --episodes (and --json/--quiet)")
        run_dir = check_run_dir(args.resume, require=("config.toml",))
        writable_dir(run_dir, "--resume", empty=False)
        written = tomllib.loads((run_dir / "config.toml").read_text(encoding="utf-8"))
        data = {**written, **({"episodes": args.episodes} if args.episodes is not None else {})}
        cfg = resolve(data)
        done = 0
        if (run_dir / "checkpoint.json").is_file():
            from ..train.identity import check_identity
            from ..train.runfiles import checked_checkpoint, checked_state
            from ..train.rundir import read_json, read_metrics

            where = f"{run_dir}/checkpoint.json"
            ck = checked_checkpoint(read_json(run_dir / "checkpoint.json"), where, cfg.design.dim)
            check_identity(ck, cfg, where, written=written)  # a changed setting refused before any output
            checked_state(cfg, ck, where)
            done = ck["episodes_done"]
            read_metrics(run_dir)  # an empty or damaged log refused before any output
        if cfg.episodes < done:
            raise ConfigError(f"--episodes: the run already has {done} episodes; ask for at least that many")
        resume = True
    else:
        data = load_train_config(args.config or "thesis-trial1")
        if args.episodes is not None:
            data["episodes"] = args.episodes
        if args.seed is not None:
            data["seed"] = args.seed
        data = apply_overrides(data, args.set, field="--set")
        cfg = resolve(data)
        run_dir = Path(args.out) if args.out else _default_out(cfg.name)
        writable_dir(run_dir, "--out", hint=f" (use --resume {run_dir} to continue it)")
        resume = False
    if not args.json and not args.quiet:
        print(f"mubot train: {cfg.name}: {cfg.episodes} episodes x {cfg.optimizer.popsize} rollouts x "
              f"{cfg.sim.duration:g} s on {cfg.robot.name} -> {run_dir}", file=sys.stderr)
    if cfg.backend.kind != "local":  # rollouts over Ray actors: the cluster room wires them in
        from ..cluster import train
    try:
        summary = train(cfg, run_dir, resume=resume, progress=_Progress(not args.quiet))
    except Interrupted as exc:
        sys.stderr.write(f"\nmubot train: {exc}\n")
        return 130
    if summary.get("answer", "final mean") != "final mean":  # said whatever the output, as the flags below
        sys.stderr.write(f"mubot train: note: the answer is the {summary['answer']}: the final mean moved more than "
                         f"verification.tolerance at dt/4 (final.json's answer block)\n")
    if summary.get("verification"):  # a flag of the end-of-run verification, said whatever the output
        sys.stderr.write(f"mubot train: warning: the learned gait is {summary['verification']}\n")
    if args.json:
        emit(summary, True)
        return 0
    rows = [("episodes", summary["episodes"], ""), ("rollouts", summary["rollouts"], ""),
            ("wall_time_s", summary["wall_time_s"], "s"), ("initial_speed_m_s", summary["initial_speed_m_s"], "m/s"),
            ("final_speed_m_s", summary["final_speed_m_s"], "m/s"), ("improvement", summary["improvement"], "x"),
            ("best_speed_m_s", summary["best_speed_m_s"], "m/s"),
            ("final_power_per_actuator_w", summary["final_power_per_actuator_w"], "W"),
            ("final_lateral_speed_m_s", summary["final_lateral_speed_m_s"], "m/s"),
            ("final_speed_dt4_m_s", summary["final_speed_dt4_m_s"], "m/s"), ("dt_sensitive", summary["dt_sensitive"], ""),
            ("start_sensitive", summary["start_sensitive"], ""), ("run_dir", summary["run_dir"], "")]
    emit(summary, False, rows)
    return 0
