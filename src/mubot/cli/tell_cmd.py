"""``mubot tell``: the measured result of an asked parameter set."""

from __future__ import annotations

import argparse

from .common import emit


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run made by mubot learn init")
    p.add_argument("--reward", type=float, required=True, help="the measured reward of the set")
    p.add_argument("--speed", type=float, help="its measured forward speed (m/s), for the records")
    p.add_argument("--power", type=float, help="its measured power per actuator (W), for the records")
    p.add_argument("--id", help="the set, as mubot ask printed it (needed when more than one set is out)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..train.external import tell

    res = tell(args.run_dir, args.reward, speed=args.speed, power=args.power, ident=args.id)
    if args.json:
        emit(res, True)
    elif res.get("already"):
        print(f"mubot tell: {res['id']}: told already with these values; nothing changed")
    elif res["stepped"]:
        print(f"mubot tell: {res['id']}: episode {res['episode']} complete (mean reward {res['reward_mean']:.4g}, "
              f"best {res['best_reward']:.4g}); the optimiser stepped")
    else:
        print(f"mubot tell: {res['id']}: {res['told']} of {res['rollouts']} rewards of episode {res['episode']} told")
    return 0
