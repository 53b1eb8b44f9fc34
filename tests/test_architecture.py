"""The shape of the package: imports point down the layers drawn in the README, no library
module hides an import inside a function, no function grows past 80 lines, and the sources
stand alone (no reference to files outside the repository)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "mubot"
REPO = SRC.parents[1]

#: each room and the rooms it may import (besides itself); the base modules are open to all
BASE = {"errors", "plain", "presets", "numerics", "version", "outputs"}
LAYERS = {
    "base": set(),
    "robot": set(),
    "physics": {"robot"},
    "sim.controllers": set(),
    "sim": {"robot", "physics", "sim.controllers"},
    "cpg": {"robot", "physics", "sim", "sim.controllers"},
    "rewards": set(),
    "optim": set(),
    "train": {"robot", "physics", "sim", "sim.controllers", "cpg", "rewards", "optim"},
    "calibrate": {"robot", "physics", "sim", "sim.controllers", "cpg"},
    "report": {"robot", "physics", "sim", "sim.controllers", "cpg", "rewards", "optim", "train"},
    "control": {"robot", "physics", "sim", "sim.controllers", "cpg"},
    "track": {"robot", "physics", "sim", "sim.controllers", "cpg", "rewards", "optim", "train", "report", "calibrate"},
    "export": {"robot", "physics", "sim", "sim.controllers", "cpg", "train"},
    "envs": {"robot", "physics", "sim", "sim.controllers", "cpg", "rewards", "optim", "train", "report", "control"},
    "cluster": {"robot", "physics", "sim", "sim.controllers", "cpg", "rewards", "optim", "train", "report"},
    "cli": {"robot", "physics", "sim", "sim.controllers", "cpg", "rewards", "optim", "train", "report", "envs", "calibrate",
            "cluster", "control", "export", "track"},
    "top": {"envs"},
    "__main__": {"cli"},  # python -m mubot
}
#: functions allowed past 80 lines, with the measured reason (none today)
LONG_FUNCTIONS: dict[str, str] = {}


def _modules():
    for p in sorted(SRC.rglob("*.py")):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        yield p, name


def _room(module: str) -> str:
    parts = module.split(".")[1:]  # drop "mubot"
    if not parts:
        return "top"
    if parts[0] in BASE:
        return "base"
    if parts[:2] == ["sim", "controllers"]:
        return "sim.controllers"
    return parts[0]


def _imported(path: Path, module: str, tree: ast.AST) -> list[tuple[int, str]]:
    """(line, absolute module) of every mubot import in the file."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                names = [target] if node.module else [f"{target}.{a.name}" for a in node.names]
            else:
                names = [node.module or ""]
            out += [(node.lineno, n) for n in names if n.startswith("mubot")]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("mubot")]
    return out


def test_imports_point_down_the_layers():
    bad = []
    for path, module in _modules():
        room = _room(module)
        for line, target in _imported(path, module, ast.parse(path.read_text(encoding="utf-8"))):
            other = _room(target)
            if other in (room, "base") or other in LAYERS[room]:
                continue
            bad.append(f"{path.relative_to(REPO)}:{line}: {room} imports {target} ({other})")
    assert bad == []


#: the one deferred import outside the CLI, and why: importing the Numba time loop loads its
#: eagerly typed kernels (about 0.6 s), which a batch the lane kernel serves never runs
DEFERRED = {("src/mubot/sim/rollout.py", "_run")}


def test_library_modules_import_at_the_top():
    """Only the CLI defers imports (so ``mubot --help`` does not load the simulator), and
    :data:`DEFERRED`."""
    bad, deferred = [], set()
    for path, module in _modules():
        if _room(module) == "cli":
            continue
        for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                found = [n.lineno for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))]
                if found and (str(path.relative_to(REPO)), fn.name) in DEFERRED:
                    deferred.add((str(path.relative_to(REPO)), fn.name))
                    continue
                bad += [f"{path.relative_to(REPO)}:{line} in {fn.name}" for line in found]
    assert bad == []
    assert deferred == DEFERRED  # the exception is still needed, and still there


def test_no_function_over_80_lines():
    long = []
    for path, _ in _modules():
        for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) and fn.end_lineno - fn.lineno + 1 > 80:
                key = f"{path.relative_to(SRC)}:{fn.name}"
                if key not in LONG_FUNCTIONS:
                    long.append(f"{key} ({fn.end_lineno - fn.lineno + 1} lines)")
    assert long == []


@pytest.mark.parametrize("pattern", [r"\.\./shared", r"DESIGN\.md"])
def test_sources_refer_to_no_file_outside_the_repository(pattern):
    hits = []
    for p in [*SRC.rglob("*.py"), *SRC.rglob("*.toml"), *(REPO / "tests").rglob("*.py"), *(REPO / "benchmarks").rglob("*.py"),
              *(REPO / "docs").rglob("*.md"), REPO / "README.md"]:
        if p.resolve() == Path(__file__).resolve():
            continue
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(pattern, line):
                hits.append(f"{p.relative_to(REPO)}:{i}")
    assert hits == []


def test_docs_the_sources_point_at_exist():
    """Every ``docs/….md`` a docstring names is in the repository."""
    missing = set()
    for p in SRC.rglob("*.py"):
        for name in re.findall(r"docs/[\w.-]+\.md", p.read_text(encoding="utf-8")):
            if not (REPO / name).is_file():
                missing.add(name)
    assert missing == set()


def test_cli_help_loads_no_simulator():
    """``mubot --help`` stays fast: building the parser imports no compiled code."""
    import subprocess
    import sys

    code = ("import sys; from mubot.cli.main import build_parser; build_parser(); "
            "print(sorted(m for m in sys.modules if m.startswith(('mubot.sim', 'mubot.physics', 'numba'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"


def test_cli_copies_of_library_names_agree():
    from mubot.cli import cpg_cmd
    from mubot.cpg import COUPLINGS

    assert cpg_cmd.COUPLINGS == COUPLINGS
