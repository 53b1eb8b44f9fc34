"""``mubot ask``: the next parameter set to run on the robot, as files it can use."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import emit

#: the files of a set in asks/ID/ (an asks/ID/ of mubot 0.2.0 has no marker file)
FILES = ("cpg.toml", "c", "voltages.csv")


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run made by mubot learn init")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _files(d: Path, res: dict) -> dict[str, str]:
    """asks/ID/: the set as a CPG TOML, as the firmware export's C module, and its 20 Hz voltages
    (the CPG alone, open loop), written whole (a killed ask leaves no half of them)."""
    import numpy as np

    from ..cpg import integrate, load_cpg, write_cpg_toml
    from ..export.c import write_c
    from ..export.sources import from_cpg
    from ..outputs import atomic_dir
    from ..sim.io import write_voltages_csv
    from ..train.loop import _learned_parameters

    cfg = res["cfg"]
    out = d / "asks" / res["id"]
    with atomic_dir(out, overwrite=True, field="asks", ours=FILES) as tmp:
        toml = write_cpg_toml(tmp / "cpg.toml", cfg.cpg, name=f"{cfg.name}-{res['id']}", description=f"mubot ask {res['id']}",
                              parameters=_learned_parameters(cfg, res["vector"]))
        write_c(from_cpg(load_cpg(toml), cfg.robot, step_s=cfg.sim.dt), tmp / "c")  # the run's step, split as mubot splits it
        net = cfg.space.network(res["vector"])
        traj = integrate(net, cfg.sim.duration, dt=min(cfg.sim.dt, 1e-3), record_rate=cfg.control_rate)
        lim = cfg.robot.joints[0].actuator.voltage_limit
        write_voltages_csv(tmp / "voltages.csv", np.clip(traj.voltage[0, :-1], -lim, lim), cfg.control_rate,
                           [f"mubot ask {res['id']}: the CPG alone (open loop, no joint feedback) at {cfg.control_rate:g} Hz",
                            "with joint-angle feedback run the C module or cpg.toml in the loop instead"])
    return {"cpg_toml": str(out / "cpg.toml"), "c": str(out / "c"), "voltages_csv": str(out / "voltages.csv")}


def _deliver(d: Path, as_json: bool):
    """The set's files, then its output, flushed: the set is handed out only once both are done."""
    def deliver(res: dict) -> None:
        out = {k: v for k, v in res.items() if k not in ("cfg", "vector")}
        files = _files(d, res)
        out.update(files)
        if as_json:
            emit(out, True)
        else:
            again = "; a replicate: the incumbent measured again" if out["replicate"] else ""
            print(f"mubot ask: {out['id']} (episode {out['episode']}, rollout {out['rollout'] + 1} of {out['rollouts']}{again})")
            for k, v in out["parameters"].items():
                print(f"  {k} = {v!r}")
            print(f"  files: {files['cpg_toml']}, {files['c']}/, {files['voltages_csv']}")
            print(f"  then: mubot tell {d} --id {out['id']} --reward R [--speed V --power P]")
        sys.stdout.flush()
    return deliver


def run(args: argparse.Namespace) -> int:
    from ..train.external import ask

    d = Path(args.run_dir)
    ask(d, deliver=_deliver(d, args.json))
    return 0
