"""mubot.cpg.precompile, which ``pip install .`` runs (setup.py) so that the wheel ships the
kernels' machine code: after it, the commands compile nothing (one signature per kernel serves
them all), which is what lets the first command after an install load the cache instead."""

from __future__ import annotations

from numba.core import event

from mubot.cli.main import main
from mubot.cpg.precompile import compile_kernels


def test_after_precompile_commands_compile_nothing(tmp_path, capsys):
    compile_kernels()
    with event.install_recorder("numba:compile") as rec:
        for i, preset in enumerate(("thesis-trial1", "thesis-trial1-in-loop", "codesign-trial1")):
            assert main(["train", preset, "--episodes", "1", "--quiet", "--json", "--out", str(tmp_path / str(i)),
                         "--set", "optimizer.rollouts=2", "--set", "sim.duration_s=4"]) == 0
        assert main(["simulate", "--sine", "10,3,0.8", "--duration", "0.2", "--json"]) == 0
    capsys.readouterr()
    compiled = sorted({e.data["dispatcher"].py_func.__qualname__ for e in rec.buffer if e.is_start})
    assert compiled == []
