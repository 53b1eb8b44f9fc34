"""Compile every Numba kernel once, into the on-disk cache: ``python -m mubot.cpg.precompile``.

``pip install .`` runs this on the built package (``setup.py``), so the kernels' machine code
ships in the wheel beside their sources (Numba's in-tree cache, ``__pycache__/*.nbi|nbc``, keyed
on each source file's content hash, the Numba version and this CPU) and the first command after
the install loads it instead of compiling (~40 s of CPU). One signature per kernel serves every
command (a rollout's controller kind, robot and batch are values, not types), so a short
rollout of each kind below compiles them all: the time loop with a sine (the stops, the
compliant stops and the in-loop CPG are branches of the same compiled loop) and a CPG solved
alone (the precomputed mode).
"""

from __future__ import annotations

from ..robot import load_robot
from ..sim import SimConfig, simulate
from .io import cpg_controller_from_spec

__all__ = ["compile_kernels"]


def compile_kernels() -> None:
    """Run one 0.1 s rollout of each compiled path (the results are discarded)."""
    robot = load_robot("mubot-5")
    cfg = SimConfig(duration=0.1, record_rate=10.0, threads=1)
    for mode in ("in-loop", "precomputed"):
        ctrl = cpg_controller_from_spec("thesis-table-4-1", robot.n_joints, mode=mode, duration=cfg.duration)[0]
        simulate(robot, ctrl, cfg, record="minimal")


if __name__ == "__main__":
    compile_kernels()
