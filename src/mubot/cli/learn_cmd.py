"""``mubot learn init``: a run whose rewards come from outside (the robot): mubot ask / mubot tell;
``mubot learn status RUN``: where it stands, and whether to stop."""

from __future__ import annotations

import argparse

from .common import emit, writable_dir


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("init", "status"), help="init: create the run directory; status: where a run stands")
    p.add_argument("config", nargs="?", default=None, metavar="PRESET_OR_TOML|RUN",
                   help="init: training preset or TOML (its optimizer, CPG, robot; default thesis-trial1); status: the run")
    p.add_argument("--out", metavar="DIR", help="init: the run directory to create")
    p.add_argument("--until-share", type=float, metavar="S",
                   help="status: stop once the incumbent's predicted share of the model's optimum reaches S (BO)")
    p.add_argument("--episodes", type=int, help="episodes (batches of told rewards) in total")
    p.add_argument("--seed", type=int, help="random seed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a setting (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..errors import ConfigError

    if args.action == "status":
        if args.config is None or args.out or args.episodes is not None or args.seed is not None or args.set:
            raise ConfigError("mubot learn status: give the run directory only (and --until-share, --json)")
        return _status(args)
    if args.out is None:
        raise ConfigError("--out: mubot learn init needs the run directory to create")
    if args.until_share is not None:
        raise ConfigError("--until-share: belongs to mubot learn status")
    return _init(args)


def _status(args: argparse.Namespace) -> int:
    from ..train.learn_status import learn_status

    res = learn_status(args.config, args.until_share)
    if args.json:
        emit(res, True)
        return 0
    print(f"mubot learn status: {res['run_dir']}: {res['optimizer']}, {res['rollouts_used']} of {res['rollouts_budget']} rollouts, "
          f"episode {res['episodes_done']} of {res['episodes']} done")
    for k, v in res["incumbent"].items():
        print(f"  {k} = {v!r} (spread {res['incumbent_spread'][k]:.3g})")
    if "incumbent_mean" in res:
        print(f"  predicted reward {res['incumbent_mean']:.4g} +- {res['incumbent_std']:.2g}; the model's optimum "
              f"{res['predicted_optimum']:.4g} (share {res['share']:.1%}); expected improvement of the next rollout "
              f"{res['expected_improvement']:.3g}")
        n = res["rollouts_to_share"]
        print(f"  to a share of {res['target_share']:g}: " + ("reached" if n == 0 else "no improvement expected" if n is None
                                                          else f"about {n} more rollouts at that expected improvement (optimistic)"))
    print("  stop: " + ("; ".join(res["stop_reasons"]) if res["stop"] else "no"))
    return 0


def _init(args: argparse.Namespace) -> int:
    from ..train.config import apply_overrides, load_train_config, resolve
    from ..train.external import init_external

    data = load_train_config(args.config or "thesis-trial1")
    if args.episodes is not None:
        data["episodes"] = args.episodes
    if args.seed is not None:
        data["seed"] = args.seed
    cfg = resolve(apply_overrides(data, args.set, field="--set"))
    writable_dir(args.out, "--out")
    d = init_external(cfg, args.out)
    res = {"run_dir": str(d), "name": cfg.name, "optimizer": cfg.optimizer_name, "rollouts_per_episode": cfg.optimizer.popsize,
           "episodes": cfg.episodes, "parameters": cfg.space.names}
    if args.json:
        emit(res, True)
    else:
        print(f"mubot learn: {d}: {cfg.optimizer_name}, {cfg.episodes} episodes x {cfg.optimizer.popsize} rollouts; "
              f"next: mubot ask {d}")
    return 0
