"""The controller kinds' contract: every entry of ``KINDS`` runs through each function of the
compiled dispatch (a kind whose branch is missing fails here, by name), owns its row layout
(``pack``), and, when built from numbers, runs from ``mubot simulate --controller``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mubot.cli.main import main
from mubot.cpg import cpg_controller_from_spec
from mubot.sim import SimConfig, simulate
from mubot.sim.controllers import KINDS, dispatch, matsuoka, schedule

NJ = 4


def _example(name: str):
    """A controller batch of one rollout of kind ``name``."""
    kind = KINDS[name]
    if kind.build is not None:
        return kind.build(*kind.example)
    if name == "schedule":
        return schedule(np.linspace(-3.0, 3.0, 5 * NJ).reshape(5, NJ), 20.0)
    if name == "matsuoka":
        return cpg_controller_from_spec("thesis-table-4-1", NJ)[0]
    raise AssertionError(f"controller kind {name!r}: give it numbers (Kind.numbers/build/example) or an example here")


def test_kinds_are_numbered_by_their_modules():
    codes = [k.code for k in KINDS.values()]
    assert sorted(codes) == list(range(len(KINDS))), "KIND: the next free integer, one per kind"
    for name, k in KINDS.items():
        assert k.module.__name__ == f"mubot.sim.controllers.{name}"
        assert callable(k.module.command) and callable(k.module.pack), name
        if k.build is not None:
            assert len(k.numbers) == len(k.example) > 0, name
            assert k.build(*k.example).kind == k.code


@pytest.mark.parametrize("name", list(KINDS))
def test_every_kind_has_its_branch_in_each_dispatch_function(name):
    kind, ctrl = KINDS[name], _example(name)
    row, z = ctrl.rows[0], ctrl.z0[0].copy()
    assert ctrl.kind == kind.code
    V = np.full(NJ, np.nan)
    dispatch.command.py_func(kind.code, row, z, 0.13, 3, 25, NJ, V)
    assert np.all(np.isfinite(V)), f"dispatch.command has no branch for {name}"
    stateful = hasattr(kind.module, "derivative")
    assert dispatch.has_state.py_func(kind.code) == stateful, f"dispatch.has_state for {name}"
    if stateful:
        zd = np.full(z.size, np.nan)
        dispatch.derivative.py_func(kind.code, row, z, np.zeros(NJ), zd)
        assert np.all(np.isfinite(zd)), f"dispatch.derivative has no branch for {name}"
    n_events = kind.module.max_events(row) if hasattr(kind.module, "max_events") else 0
    assert dispatch.max_events.py_func(kind.code, row) == n_events, f"dispatch.max_events for {name}"
    if hasattr(kind.module, "first_event"):
        # a long step (0.5 s) across which the state changes sign: an event of the state or of
        # the time inside it, the same through the dispatch
        z1, K = -z - 0.1, np.tile(-2.0 * z - 0.1, (4, 1))
        expect = kind.module.first_event(row, z, z1, K, 0.13, 0.5, 1e-6)
        assert dispatch.first_event.py_func(kind.code, row, z, z1, K, 0.13, 0.5, 1e-6) == expect, \
            f"dispatch.first_event has no branch for {name}"
        assert expect <= 1.0, f"{name}: no event found in a 0.5 s step across a sign change"
    else:
        assert dispatch.first_event.py_func(kind.code, row, z, z, np.zeros((4, z.size)), 0.13, 1e-3, 1e-6) == 2.0


def test_matsuoka_rows_are_read_and_written_by_its_module():
    rows = np.tile(_example("matsuoka").rows, (3, 1))
    s = matsuoka.inputs(rows)
    assert s.shape == (3, int(rows[0, 0]))
    new = matsuoka.with_inputs(rows, s * np.arange(1.0, 4.0)[:, None])
    np.testing.assert_array_equal(matsuoka.inputs(new), s * np.arange(1.0, 4.0)[:, None])
    other = np.ones(rows.shape[1], bool)
    other[matsuoka.layout(int(rows[0, 0]), NJ)["s"]] = False
    np.testing.assert_array_equal(new[:, other], rows[:, other])  # nothing else moved
    np.testing.assert_array_equal(matsuoka.with_inputs(rows, s), rows)


@pytest.mark.parametrize("name", [n for n, k in KINDS.items() if k.build is not None])
def test_every_kind_built_from_numbers_runs_from_the_cli(name, tmp_path, capsys):
    kind = KINDS[name]
    arg = f"{name}:" + ",".join(repr(v) for v in kind.example)
    assert main(["simulate", "--controller", arg, "--duration", "1", "--json", "--out", str(tmp_path / "o")]) == 0
    got = json.loads(capsys.readouterr().out)
    rec = simulate("mubot-5", kind.build(*kind.example), SimConfig(duration=1.0, record_rate=100.0))
    assert got["final_x_m"] == rec.metrics()["final_x_m"][0]
    assert f"--controller {arg}" in (tmp_path / "o" / "command.txt").read_text()


def test_an_unknown_controller_kind_is_one_line_listing_the_kinds(capsys):
    assert main(["simulate", "--controller", "no-such-kind:1,2,3"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--controller: expected KIND:V1,V2,... with KIND one of" in err
    assert all(f"{n}:{','.join(k.numbers)}" in err for n, k in KINDS.items() if k.build is not None)
