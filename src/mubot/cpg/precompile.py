"""Compile every Numba kernel once, into the on-disk cache: ``python -m mubot.cpg.precompile``.

``pip install .`` runs this on the built package (``setup.py``), so the kernels' machine code
ships in the wheel beside their sources (Numba's in-tree cache, ``__pycache__/*.nbi|nbc``, keyed
on each source file's content hash, the Numba version and this CPU) and the first command after
the install loads it instead of compiling (~40 s of CPU). One signature per kernel serves every
command (a rollout's controller kind, robot and batch are values, not types), so a short
rollout of each kind below compiles them all: the time loop with a sine (the stops, the
compliant stops and the in-loop CPG are branches of the same compiled loop) and a CPG solved
alone (the precomputed mode). Each runs twice: on the Numba kernel (which serves what the lane
kernel does not, and everything where no C compiler is found), then on the lane kernel, which this
builds (``sim/lanes.c`` into the package's ``__pycache__``, :mod:`mubot.sim.lanes`).
"""

from __future__ import annotations

import os

from ..robot import load_robot
from ..sim import SimConfig, lanes, simulate
from .io import cpg_controller_from_spec

__all__ = ["compile_kernels"]


def compile_kernels() -> None:
    """Run one 0.1 s rollout of each compiled path on each kernel (the results are discarded)."""
    robot = load_robot("mubot-5")
    cfg = SimConfig(duration=0.1, record_rate=10.0, threads=1)
    before = os.environ.get(lanes.KERNEL_ENV)
    try:
        for kernel in ("numba", "auto"):
            os.environ[lanes.KERNEL_ENV] = kernel
            for mode in ("in-loop", "precomputed"):
                ctrl = cpg_controller_from_spec("thesis-table-4-1", robot.n_joints, mode=mode, duration=cfg.duration)[0]
                simulate(robot, ctrl, cfg, record="minimal")
    finally:
        if before is None:
            os.environ.pop(lanes.KERNEL_ENV, None)
        else:
            os.environ[lanes.KERNEL_ENV] = before


if __name__ == "__main__":
    compile_kernels()
