"""Compiled numerics shared by the physics, the controllers and the time loop: the compile
options every kernel uses, RK4's continuous extension, a small Cholesky solver, and the sin and
cos both kernels compute (:func:`sincos`).

Every kernel is compiled with :func:`jit`: cached on disk, NumPy's error model (a division by
zero gives inf, not an exception), and no fast-math at all: every a*b + c rounds twice, as the C lane
kernel (``sim/lanes.c``, built with ``-ffp-contract=off``) computes it, so the two agree to the bit
and on every CPU with or without FMA.
Kernels that allocate nothing also pass ``nrt=False``: no reference counting of their array
arguments (borrowed from the caller), which cost ~150 ns a call in atomic increments, more than
the kinematics themselves.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numba as nb

__all__ = ["FASTMATH", "KERNEL_MODULES", "jit", "rk4_dense_weights", "monotone_pieces", "first_sign_change", "cholesky",
           "cholesky_solve", "cholesky_back", "sincos", "SINCOS_MAX"]

FASTMATH = False
#: the modules with compiled code (relative to the package): Numba's disk cache is keyed on
#: each function's own file, so editing one of these must drop the cached code of all of them
#: (a caller compiled with an edited callee inlined would otherwise run stale)
KERNEL_MODULES = ("numerics.py", "physics/kernel.py", "physics/stops.py", "sim/kernel.py", "sim/controllers/dispatch.py",
                  "sim/controllers/schedule.py", "sim/controllers/sine.py", "sim/controllers/matsuoka.py")


def _drop_stale_caches() -> None:
    """Delete the package's cached compiled code when any kernel module's source changed since
    it was cached (a stamp of their hashes lives beside the cache). Best effort: a read-only
    install has no cache to go stale."""
    root = Path(__file__).resolve().parent
    try:
        digest = hashlib.sha256(b"".join((root / m).read_bytes() for m in KERNEL_MODULES)).hexdigest()
        stamp = root / "__pycache__" / "mubot-kernels.sha256"
        if stamp.is_file() and stamp.read_text() == digest:
            return
        dirs = [root] + ([Path(os.environ["NUMBA_CACHE_DIR"])] if os.environ.get("NUMBA_CACHE_DIR") else [])
        for d in dirs:
            for p in d.rglob("*.nb[ic]"):
                p.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass


_drop_stale_caches()


def jit(*signature, nrt: bool = False, nogil: bool = False, inline: bool = False):
    """``numba.njit`` with the project's options (see the module docstring). An explicit
    ``signature`` compiles one version whatever literal flags callers pass (Numba would
    otherwise compile a specialisation per literal True/False, each costing seconds).
    ``inline``: inlined into every caller at Numba's level, for small functions called per
    evaluation (a call passes each array as ~9 machine words: measured 3 % of a step)."""
    kw = dict(cache=True, error_model="numpy", fastmath=FASTMATH, nogil=nogil)
    if inline:
        kw["inline"] = "always"
    if not nrt:
        kw["_nrt"] = False
    return nb.njit(*signature, **kw)


@jit()
def rk4_dense_weights(frac):  # pragma: no cover - compiled
    """Weights b_i(θ) of classical RK4's continuous extension (order 3; Hairer, Nørsett & Wanner,
    Solving ODEs I, II.6): y(t + θh) = y + h (b1 k1 + b2 (k2 + k3) + b4 k4), equal to the
    step's end at θ = ``frac`` = 1."""
    t2 = frac * frac
    t3 = t2 * frac
    b1 = frac - 1.5 * t2 + (2.0 / 3.0) * t3
    b2 = t2 - (2.0 / 3.0) * t3
    b4 = -0.5 * t2 + (2.0 / 3.0) * t3
    return b1, b2, b4


@jit(inline=True)
def monotone_pieces(ca, cb, cc):  # pragma: no cover - compiled
    """Zeros in (0, 1) of the derivative ca + 2 cb θ + 3 cc θ² of the cubic θ (ca + θ (cb + θ cc)),
    ascending (2.0 where absent): the ends of its monotone pieces."""
    r1 = 2.0
    r2 = 2.0
    qa = 3.0 * cc
    qb = 2.0 * cb
    if abs(qa) > 1e-14 * (abs(qb) + abs(ca)):
        disc = qb * qb - 4.0 * qa * ca
        if disc >= 0.0:
            sq = math.sqrt(disc)
            qq = -0.5 * (qb + (sq if qb >= 0.0 else -sq))
            x1 = qq / qa
            x2 = ca / qq if qq != 0.0 else 2.0
            r1 = min(x1, x2)
            r2 = max(x1, x2)
    elif qb != 0.0:
        r1 = -ca / qb
    if not (0.0 < r1 < 1.0):
        r1 = r2
        r2 = 2.0
    if not (0.0 < r1 < 1.0):
        r1 = 2.0
    if not (0.0 < r2 < 1.0):
        r2 = 2.0
    return r1, r2


@jit()
def first_sign_change(c0, ca, cb, cc, s_min):  # pragma: no cover - compiled
    """Earliest θ ∈ (s_min, 1] at which the cubic c0 + θ (ca + θ (cb + θ cc)) changes sign
    (> 0 against ≤ 0), found monotone piece by piece and bisected (52 halvings; the value
    returned lies past the change); 2.0 if none."""
    r1, r2 = monotone_pieces(ca, cb, cc)
    a = 0.0
    va = c0
    for piece in range(3):
        b = r1 if piece == 0 else (r2 if piece == 1 else 1.0)
        if b > 1.0:
            b = 1.0
        if b < a:
            continue
        vb = c0 + b * (ca + b * (cb + b * cc))
        pa = va > 0.0
        if b > s_min and pa != (vb > 0.0):
            lo = max(a, s_min)
            if ((c0 + lo * (ca + lo * (cb + lo * cc))) > 0.0) == pa:
                hi = b
                for _ in range(52):
                    sm = 0.5 * (lo + hi)
                    if (c0 + sm * (ca + sm * (cb + sm * cc)) > 0.0) == pa:
                        lo = sm
                    else:
                        hi = sm
                return hi
        a = b
        va = vb
        if b >= 1.0:
            break
    return 2.0


@jit()
def cholesky(M):  # pragma: no cover - compiled
    """In place: the lower Cholesky factor below the diagonal of M (read from its upper
    triangle), 1/L_jj on the diagonal, so that solves need one division per column."""
    n = M.shape[0]
    for j in range(n):
        acc = M[j, j]
        for k in range(j):
            acc -= M[j, k] * M[j, k]
        inv = 1.0 / math.sqrt(acc)
        M[j, j] = inv
        for i in range(j + 1, n):
            acc = M[j, i]
            for k in range(j):
                acc -= M[i, k] * M[j, k]
            M[i, j] = acc * inv


@jit()
def cholesky_solve(M, b, x):  # pragma: no cover - compiled
    """x = M⁻¹ b with M as left by :func:`cholesky` (b and x may be the same array)."""
    n = M.shape[0]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= M[i, k] * x[k]
        x[i] = acc * M[i, i]
    cholesky_back(M, x)


@jit()
def cholesky_back(M, x):  # pragma: no cover - compiled
    """x ← L⁻ᵀ x in place, L the factor :func:`cholesky` left in M."""
    n = M.shape[0]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= M[k, i] * x[k]
        x[i] = acc * M[i, i]


#: |x| (rad) up to which :func:`sincos` reduces by Cody–Waite (k π/2 exact for |k| < 2²⁰);
#: beyond, and for inf and NaN, it returns the C library's sin and cos
SINCOS_MAX = 1.0e5
_INVPIO2 = 6.36619772367581382433e-01  # 2/π
_PIO2_1 = 1.57079632673412561417e+00  # the first 33 bits of π/2
_PIO2_2 = 6.07710050630396597660e-11  # the next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # π/2 − _PIO2_1 − _PIO2_2
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@jit(inline=True)
def sincos(x):  # pragma: no cover - compiled
    """(sin x, cos x), within about 1 ulp: fdlibm's reduction by π/2 (medium range, two iterations) and its
    kernels on [−π/4, π/4] (FreeBSD msun k_sin.c, k_cos.c). The same operations as the C lane
    kernel's vector version (``sim/lanes.c`` vsincos), so the two agree to the bit; the C
    library's sin and cos have no vector form that does (and cost ~3× this per lane)."""
    if not (abs(x) <= SINCOS_MAX):
        return math.sin(x), math.cos(x)
    fn = float(math.floor(x * _INVPIO2 + 0.5))
    t = x - fn * _PIO2_1  # exact
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)  # fdlibm's second iteration, always: y good to ~118 bits
    y = r - w
    yy = (r - y) - w
    z = y * y
    v = z * y
    p = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    sn = y - ((z * (0.5 * yy - v * p) - yy) - v * _S1)
    ww = z * z
    c = z * (_C1 + z * (_C2 + z * _C3)) + ww * ww * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    one_hz = 1.0 - hz
    cs = one_hz + (((1.0 - one_hz) - hz) + (z * c - y * yy))
    nq = fn - 4.0 * float(math.floor(fn * 0.25))
    if nq == 0.0:
        return sn, cs
    if nq == 1.0:
        return cs, -sn
    if nq == 2.0:
        return -sn, -cs
    return -cs, sn
