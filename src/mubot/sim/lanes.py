"""The lane kernel (``lanes.c``): the compiled time loop for four rollouts at once, in SIMD lanes.

Bit for bit the numbers of the Numba kernel (:mod:`mubot.sim.kernel`), about three times faster
per rollout-step: the right-hand side, sin and cos and the joints held on their stops run on
vectors of four doubles, the per-rollout parts (events, impacts, a stop problem that pivots) on
their lane (see the C file's header). It serves the controller kinds without a state
(``schedule``, ``sine``) on bodies without compliant stops, and the precomputed mode's CPG
networks (:func:`integrate_network`); :func:`mubot.sim.rollout` sends the rest to the Numba kernel.

The C is compiled with the C compiler on the machine (``cc``, or ``$CC``): ``pip install .``
builds it into the package (setup.py); otherwise it is built on first use into the package's
``__pycache__`` (or ``~/.cache/mubot`` where that is read-only), keyed on the source, the flags
and this CPU, so another CPU never loads a build that uses instructions it lacks. Without a
compiler the Numba kernel runs everything. ``MUBOT_KERNEL=numba`` forces the Numba kernel;
``MUBOT_KERNEL=lanes`` makes an unavailable lane kernel an error instead of a fallback.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..physics.model import row
from .controllers import SCHEDULE, SINE

__all__ = ["FIELDS", "WIDTH", "available", "build", "integrate_network", "library", "rollout_batch", "serves", "KERNEL_ENV"]

SOURCE = Path(__file__).with_name("lanes.c")
#: the packed-table rows the C kernel reads, in the order of its enum F_*
FIELDS = ("length", "mass", "mvv", "mvw", "mww", "ma_cranial", "ma_caudal", "depth0", "depth_slope", "drag_k", "friction_k",
          "form_fwd", "form_bwd", "lower", "upper", "inv_resistance", "k0", "k2", "vmax", "emf", "stops", "resistance",
          "stiffness", "damping", "stop_k", "stop_c")
#: -ffp-contract=off: no fused multiply-add, as the Numba kernels (bit-identical lanes);
#: -march=native: the vector width this CPU has (the build is keyed on the CPU)
FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-fPIC", "-shared")
KERNEL_ENV = "MUBOT_KERNEL"
KERNEL_CHOICES = ("auto", "numba", "lanes")
#: rollouts per group (the C kernel's NL)
WIDTH = 4
#: the most segments the C kernel's fixed per-joint arrays hold (64 joints)
MAX_SEGMENTS = 65
_F_KS = row("stop_k")
_FI = np.array([row(f) for f in FIELDS], dtype=np.intc)

_lib: ctypes.CDLL | None = None
_tried = False


def _cpu() -> str:
    """What identifies this CPU's instruction set: the model name and flags of /proc/cpuinfo."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() + platform.machine()
    keep = [ln for ln in text.splitlines() if ln.startswith(("model name", "flags"))]
    return "\n".join(sorted(set(keep)))


def _key() -> str:
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join(FLAGS).encode())
    h.update(_cpu().encode())
    return h.hexdigest()[:16]


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def build(out: Path) -> Path:
    """Compile lanes.c into ``out`` (written whole, then moved into place: processes that build
    at once never load a half-written library). Raises RuntimeError without a compiler or on an
    error."""
    cc = _compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc) on PATH")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".so.tmp")
    os.close(fd)
    try:
        try:
            run = subprocess.run([cc, *FLAGS, "-o", tmp, str(SOURCE), "-lm"], capture_output=True, text=True)
        except OSError as e:
            raise RuntimeError(f"{cc}: {e.strerror}") from None
        if run.returncode != 0:
            raise RuntimeError(f"{cc} failed: {run.stderr.strip()[-400:]}")
        os.replace(tmp, out)
        for stale in out.parent.glob("lanes-*.so"):  # builds of an older source (a loaded one may be unlinked)
            if stale != out:
                stale.unlink(missing_ok=True)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def _candidates() -> list[Path]:
    name = f"lanes-{_key()}.so"
    return [SOURCE.parent / "__pycache__" / name, Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "mubot" / name]


def _load() -> ctypes.CDLL | None:
    for path in _candidates():
        if path.is_file():
            return ctypes.CDLL(str(path))
    for path in _candidates():
        try:
            return ctypes.CDLL(str(build(path)))
        except (OSError, RuntimeError):
            continue
    return None


def _choice() -> str:
    choice = os.environ.get(KERNEL_ENV, "auto") or "auto"
    if choice not in KERNEL_CHOICES:
        raise ConfigError(f"{KERNEL_ENV}: expected one of {', '.join(KERNEL_CHOICES)}; got {choice!r}")
    return choice


def library() -> ctypes.CDLL | None:
    """The loaded lane kernel (built on first use if needed), or None where it cannot be built
    or ``MUBOT_KERNEL=numba``."""
    global _lib, _tried
    if _choice() == "numba":
        return None
    if not _tried:
        _tried = True
        _lib = _load()
        if _lib is not None:
            f = _lib.mubot_lanes_rollouts
            f.restype = ctypes.c_int
            f.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_int,
                          ctypes.c_void_p, ctypes.c_int, ctypes.c_long, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                          *[ctypes.c_void_p] * 8, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                          *[ctypes.c_void_p] * 5]
            g = _lib.mubot_lanes_networks
            g.restype = ctypes.c_int
            g.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                          ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
            assert _lib.mubot_lanes_width() == WIDTH
    if _lib is None and _choice() == "lanes":
        raise ConfigError(f"{KERNEL_ENV}=lanes: the lane kernel could not be built (needs a C compiler: cc)")
    return _lib


def available() -> bool:
    """Whether the lane kernel is built and chosen (``MUBOT_KERNEL`` not ``numba``)."""
    return library() is not None


def serves(kind: int, models: np.ndarray, n_state: int) -> bool:
    """Whether the lane kernel runs this batch: a controller kind without a state (schedule,
    sine), 2 to :data:`MAX_SEGMENTS` segments and no compliant stop in any rollout's model table
    ``models`` (B, rows, N)."""
    return (kind in (SCHEDULE, SINE) and n_state == 0 and 2 <= models.shape[2] <= MAX_SEGMENTS
            and not np.any(models[:, _F_KS, :] > 0.0) and available())


def _ptr(a: np.ndarray, dtype) -> int:
    if a.dtype != dtype or not a.flags.c_contiguous or not a.flags.writeable:
        raise ValueError(f"lane kernel: expected a writeable C-contiguous {np.dtype(dtype).name} array, got {a.dtype} "
                         f"{'C' if a.flags.c_contiguous else 'strided'}")
    return a.ctypes.data


def rollout_batch(models: np.ndarray, kind: int, rows: np.ndarray, steps_per_cmd: int, dt: float, n_rec: int,
                  steps_per_rec: int, st, rec) -> None:
    """Integrate every rollout of the batch in place: :func:`mubot.sim.kernel.rollout_batch`'s
    arguments and results (its numbers to the bit), in groups of :data:`WIDTH` rollouts."""
    lib = library()
    if lib is None:
        raise ConfigError(f"{KERNEL_ENV}: the lane kernel is not available")
    B, nrow, N = models.shape
    f8 = np.float64
    args = [_FI.ctypes.data, B, N, nrow, _ptr(models, f8), int(kind), _ptr(rows, f8), rows.shape[1], int(steps_per_cmd),
            float(dt), int(n_rec), int(steps_per_rec), _ptr(st.q, f8), _ptr(st.qd, f8), _ptr(st.energy, f8),
            _ptr(st.lock, f8), _ptr(st.max_abs_joint_angle, f8), _ptr(st.step, np.int64), _ptr(st.diverged, np.bool_),
            _ptr(st.t_diverged, f8), rec.q.shape[1], _ptr(rec.q, f8), _ptr(rec.energy, f8), int(rec.full),
            *(_ptr(a, f8) for a in (rec.qd, rec.command, rec.voltage, rec.current, rec.torque))]
    code = lib.mubot_lanes_rollouts(*args)
    if code != 0:
        raise MemoryError("lane kernel: out of memory") if code == 1 else ValueError(f"lane kernel: {N} segments not supported")


def integrate_network(rows: np.ndarray, z0: np.ndarray, dt: float, n_rec: int, steps_per_rec: int, out_z: np.ndarray,
                      out_v: np.ndarray) -> None:
    """Matsuoka networks alone: :func:`mubot.sim.controllers.matsuoka.integrate_network`'s
    arguments and results (its numbers to the bit), in groups of :data:`WIDTH` networks of one size."""
    lib = library()
    if lib is None:
        raise ConfigError(f"{KERNEL_ENV}: the lane kernel is not available")
    f8 = np.float64
    z0 = np.ascontiguousarray(z0, dtype=f8)
    rows = np.ascontiguousarray(rows, dtype=f8)
    if lib.mubot_lanes_networks(rows.shape[0], rows.ctypes.data, rows.shape[1], z0.ctypes.data, z0.shape[1], float(dt),
                                int(n_rec), int(steps_per_rec), _ptr(out_z, f8), _ptr(out_v, f8)) != 0:
        raise MemoryError("lane kernel: out of memory")
