"""Where a rollout-step's time goes, per compiled function, sampled by Linux ``perf``:
``python benchmarks/kernel_profile.py [held|cpg|sine|stops] [REPEATS]`` (needs ``perf``).

Numba's code is JIT-compiled, so ``perf`` sees only anonymous addresses; this script compiles the
kernels afresh (an empty ``NUMBA_CACHE_DIR``: code loaded from the cache keeps no LLVM module to
name its functions), runs B = 16 rollouts of 11 s of mubot-5 ``REPEATS`` times on one thread,
writes ``/tmp/perf-PID.map`` (each compiled function's address and size, from its library), and
prints each function's share of the samples in compiled code (``held`` includes its CPG's one solve,
the Matsuoka functions). A function Numba inlined
(``inline=True``) is counted in its caller; LLVM may inline small ones too.
"""

from __future__ import annotations

import gc
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

CASES = ("held", "cpg", "sine", "stops")


def _controller(case: str, B: int):
    from mubot.cpg import cpg_controller_from_spec
    from mubot.sim import sine

    spec = cpg_controller_from_spec("thesis-table-4-1", 4)[1]
    X = np.repeat(spec.space.defaults()[None], B, 0)
    if case == "held":
        return cpg_controller_from_spec("thesis-table-4-1", 4, X, mode="precomputed", duration=11.0)[0]
    if case == "cpg":
        return cpg_controller_from_spec("thesis-table-4-1", 4, X)[0]
    return sine(np.full(B, 2.0 if case == "sine" else 10.0), np.linspace(2.0, 4.0, B), 0.8)


def _write_map() -> int:
    """/tmp/perf-PID.map of every compiled function of this process (sizes: up to the next one)."""
    from numba.core.registry import CPUDispatcher

    entries, seen = set(), set()
    for obj in gc.get_objects():
        if not isinstance(obj, CPUDispatcher):
            continue
        for cres in obj.overloads.values():
            lib = cres.library
            if id(lib) in seen:
                continue
            seen.add(id(lib))
            for fn in lib._final_module.functions:
                if not fn.is_declaration:
                    addr = lib.get_pointer_to_function(fn.name)
                    if addr:
                        entries.add((addr, fn.name))
    rows = sorted(entries)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for i, (a, name) in enumerate(rows):
            size = min(rows[i + 1][0] - a if i + 1 < len(rows) else 4096, 1 << 20)
            if size > 0:
                fh.write(f"{a:x} {size:x} {name}\n")
    return len(rows)


def _child(case: str, repeats: int) -> None:
    from mubot.sim import SimConfig, simulate

    ctrl = _controller(case, 16)
    for _ in range(repeats):
        simulate("mubot-5", ctrl, SimConfig(duration=11.0, record_rate=10.0, threads=1), record="minimal")
    _write_map()


def _demangle(sym: str) -> str:
    if not sym.startswith("_ZN"):
        return sym
    rest, parts = sym[3:], []
    while rest and rest[0].isdigit():
        n = int(re.match(r"\d+", rest).group())
        d = len(str(n))
        parts.append(rest[d:d + n])
        rest = rest[d + n:]
    return ".".join(parts)


def main(argv: list[str]) -> int:
    if argv and argv[0] == "--child":
        _child(argv[1], int(argv[2]))
        return 0
    case = argv[0] if argv else "held"
    repeats = int(argv[1]) if len(argv) > 1 else 8
    if case not in CASES:
        print(f"case: expected one of {', '.join(CASES)}; got {case!r}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "perf.data")
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "cache"))
        subprocess.run(["perf", "record", "-q", "-o", data, sys.executable, __file__, "--child", case, str(repeats)],
                       check=True, env=env)
        report = subprocess.run(["perf", "report", "-i", data, "--stdio", "--sort", "sym"], check=True,
                                capture_output=True, text=True).stdout
    shares: dict[str, float] = {}
    for line in report.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+\[\.\]\s+(\S+)", line)
        if m and ("_ZN5mubot" in m.group(2) or "sincos" in m.group(2) or m.group(2) in ("__sin_fma", "__cos_fma")):
            name = _demangle(m.group(2))
            shares[name] = shares.get(name, 0.0) + float(m.group(1))
    total = sum(shares.values()) or 1.0
    print(f"# {case}: share of the samples in compiled code, per function")
    for name, p in sorted(shares.items(), key=lambda kv: -kv[1]):
        print(f"{100 * p / total:6.1f} %  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
