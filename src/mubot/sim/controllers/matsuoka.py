"""``matsuoka``: a Matsuoka network integrated with the body, its joint angles available as
feedback (thesis eq. 2.1 and 2.2 both compile to this form; :mod:`mubot.cpg` builds the rows).

A network of n neurons with state x, adaptation x' and output y = max(0, x):

    τ1,i ẋ_i = −x_i − Σ_j C_ij y_j + s_i + Σ_k F_ik φ_k − b_i x'_i
    τ2,i ẋ'_i = −x'_i + y_i

C is the connection matrix, positive for inhibition (negative entries excite); F feeds the joint
angles φ_k back into the inputs (closed loop; zero for the thesis). The joint commands are
V = r(t) O y (V), r the soft start: with a ramp of T_r > 0 s, r(t) = 6s⁵ − 15s⁴ + 10s³ for
s = t/T_r < 1, then 1 (C², so RK4 keeps its order through it; T_r = 0: r ≡ 1, the thesis's
switch-on). State z = (x_1..x_n, x'_1..x'_n).

Row layout: ``(n, n_joints)`` then the blocks of :func:`offsets` — τ1, τ2 (``tau1``, ``tau2``:
eq. 2.2's names, those of a CPG file, end to end), b, s (per neuron), C (n×n, row-major),
F (n×n_joints), O (n_joints×n), the ramp T_r (s, one value). The layout is this module's alone:
:func:`pack` writes a row, :func:`inputs` reads the tonic inputs s of rows, :func:`with_inputs`
replaces them (what steering and the environments change each step) and :func:`with_ramp` sets
the soft start.
"""

from __future__ import annotations

import math

import numpy as np

from ...numerics import jit, rk4_dense_weights

__all__ = ["KIND", "BLOCKS", "offsets", "layout", "row_length", "pack", "inputs", "with_inputs", "with_ramp",
           "derivative", "command", "ramp", "first_kink", "first_event", "max_events", "fastest_rate",
           "integrate_network"]

KIND = 2
#: the blocks of a row, in the order of :func:`offsets`
BLOCKS = ("tau1", "tau2", "b", "s", "C", "F", "O", "ramp")


@jit()
def offsets(n, nj):  # pragma: no cover - compiled
    """Start of each block of a row (in the order of BLOCKS), then the row's length."""
    o_tr = 2  # row[0] = n neurons, row[1] = n joints
    o_ta = o_tr + n
    o_b = o_ta + n
    o_s = o_b + n
    o_c = o_s + n
    o_f = o_c + n * n
    o_o = o_f + n * nj
    o_r = o_o + nj * n
    return o_tr, o_ta, o_b, o_s, o_c, o_f, o_o, o_r, o_r + 1


def layout(n: int, n_joints: int) -> dict[str, slice]:
    """Slices of a row for n neurons and ``n_joints`` outputs, by block name."""
    o = offsets.py_func(n, n_joints)  # the Python function: no compiled code loaded for a layout
    return {name: slice(o[i], o[i + 1]) for i, name in enumerate(BLOCKS)}


def row_length(n: int, n_joints: int) -> int:
    return int(offsets.py_func(n, n_joints)[-1])


def pack(tau1: np.ndarray, tau2: np.ndarray, b: np.ndarray, s: np.ndarray, C: np.ndarray,
         F: np.ndarray | None = None, O: np.ndarray | None = None) -> np.ndarray:
    """The row of a network of n neurons: τ1, τ2 (s), b, s (n each), C (n×n), feedback F
    (n×n_joints, V of input per rad; None: none) and output O (n_joints×n, V per unit of y; None:
    no joints)."""
    n = int(np.shape(tau1)[0])
    nj = 0 if O is None else int(np.shape(O)[0])
    row = np.zeros(row_length(n, nj))
    row[0] = n
    row[1] = nj
    lay = layout(n, nj)
    row[lay["tau1"]] = tau1
    row[lay["tau2"]] = tau2
    row[lay["b"]] = b
    row[lay["s"]] = s
    row[lay["C"]] = np.asarray(C, dtype=float).ravel()
    if nj:
        row[lay["F"]] = (np.zeros((n, nj)) if F is None else np.asarray(F, dtype=float)).ravel()
        row[lay["O"]] = np.asarray(O, dtype=float).ravel()
    return row


def _s(rows: np.ndarray) -> slice:
    n, nj = int(rows[0, 0]), int(rows[0, 1])
    if np.any(rows[:, 0] != n) or np.any(rows[:, 1] != nj):
        raise ValueError("matsuoka rows: every row of a batch must have the same neurons and joints")
    return layout(n, nj)["s"]


def inputs(rows: np.ndarray) -> np.ndarray:
    """The tonic inputs s (B, n) of rows (B, ·) of one network size (a copy)."""
    rows = np.atleast_2d(rows)
    return rows[:, _s(rows)].copy()


def with_inputs(rows: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Rows (B, ·) with their tonic inputs replaced by ``s`` ((B, n), or (n,) for all), a new array."""
    out = np.array(np.atleast_2d(rows), dtype=float)
    out[:, _s(out)] = s
    return out


def with_ramp(rows: np.ndarray, ramp_s: float | np.ndarray) -> np.ndarray:
    """Rows (B, ·) with the soft start's ramp T_r set to ``ramp_s`` (s; 0: none), a new array."""
    out = np.array(np.atleast_2d(rows), dtype=float)
    _s(out)  # one network size
    out[:, layout(int(out[0, 0]), int(out[0, 1]))["ramp"]] = np.reshape(ramp_s, (-1, 1)) if np.ndim(ramp_s) else ramp_s
    return out


@jit()
def derivative(row, z, phi, zd):  # pragma: no cover - compiled
    """ż for z = (x, x') into ``zd``; ``phi`` the joint angles (rad) for the feedback F."""
    n = int(row[0])
    nj = int(row[1])
    o_tr, o_ta, o_b, o_s, o_c, o_f, _, _, _ = offsets(n, nj)
    # zero weights skipped (a branch of a fixed pattern: predicted), y_j = max(0, x_j) taken
    # without a branch on the state (mispredicted each time a neuron switches): a silent neuron's
    # term adds an exact zero, so the sums are those that skip it
    for i in range(n):
        acc = row[o_s + i] - z[i] - row[o_b + i] * z[n + i]
        for j in range(n):
            c = row[o_c + i * n + j]
            if c != 0.0:
                xj = z[j]
                acc -= c * (xj if xj > 0.0 else 0.0)
        for k in range(nj):
            f = row[o_f + i * nj + k]
            if f != 0.0:
                acc += f * phi[k]
        zd[i] = acc / row[o_tr + i]
        xi = z[i]
        yi = xi if xi > 0.0 else 0.0
        zd[n + i] = (yi - z[n + i]) / row[o_ta + i]


@jit()
def command(row, z, V):  # pragma: no cover - compiled
    """Joint commands V = O y (V)."""
    n = int(row[0])
    nj = int(row[1])
    o_o = offsets(n, nj)[6]
    for k in range(nj):
        acc = 0.0
        for j in range(n):  # as in derivative
            g = row[o_o + k * n + j]
            if g != 0.0:
                xj = z[j]
                acc += g * (xj if xj > 0.0 else 0.0)
        V[k] = acc


@jit()
def ramp(row, t, V):  # pragma: no cover - compiled
    """The soft start: V scaled by r(t) (module docstring) while t < T_r (s); nothing after, or
    when T_r = 0."""
    n = int(row[0])
    nj = int(row[1])
    T = row[offsets(n, nj)[7]]
    if T > 0.0 and t < T:
        s = t / T if t > 0.0 else 0.0
        r = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        for k in range(nj):
            V[k] *= r


@jit()
def max_events(row):  # pragma: no cover - compiled
    """Kinks one step may be cut at: each neuron's output switching on and off."""
    return 2 * int(row[0])


#: squarings of the Jacobian in :func:`fastest_rate`: ‖J^k‖^(1/k) with k = 2⁶ bounds the spectral
#: radius from above, by at most cond(eigenvectors)^(1/64) (a few per cent for these networks)
RATE_SQUARINGS = 6


@jit(nrt=True)
def fastest_rate(row):  # pragma: no cover - compiled
    """An upper bound (1/s) on the magnitude of the fastest eigenvalue of the network's right-hand
    side: the larger of 1/min τ1 (every neuron silent) and the spectral radius of the Jacobian
    with every neuron active (eq. 2.2 linear: there the inhibition C adds to the self-decay, the
    fastest mode of a half-centre is (1 + a)/τ1), by Gelfand's ‖J^k‖^(1/k) with k = 64 (no
    LAPACK in the compiled loop). The feedback F couples to the body and is left out."""
    n = int(row[0])
    nj = int(row[1])
    o_tr, o_ta, o_b, _, o_c, _, _, _, _ = offsets(n, nj)
    m = 2 * n
    J = np.zeros((m, m))
    J2 = np.zeros((m, m))
    lam = 0.0
    for i in range(n):
        t1 = row[o_tr + i]
        t2 = row[o_ta + i]
        for j in range(n):
            J[i, j] = -row[o_c + i * n + j] / t1
        J[i, i] -= 1.0 / t1
        J[i, n + i] = -row[o_b + i] / t1
        J[n + i, i] = 1.0 / t2
        J[n + i, n + i] = -1.0 / t2
        lam = max(lam, 1.0 / t1, 1.0 / t2)
    # ‖J^(2^s)‖ kept as a scale 2^log2s times a normalised matrix, so nothing overflows
    log_norm = 0.0
    for s in range(RATE_SQUARINGS + 1):
        nrm = 0.0
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += abs(J[i, j])
            nrm = max(nrm, acc)
        if nrm == 0.0:
            return lam
        if s == RATE_SQUARINGS:
            log_norm += math.log(nrm)
            break
        for i in range(m):
            for j in range(m):
                J[i, j] /= nrm
        log_norm = 2.0 * (log_norm + math.log(nrm))
        for i in range(m):
            for j in range(m):
                acc = 0.0
                for k in range(m):
                    acc += J[i, k] * J[k, j]
                J2[i, j] = acc
        J, J2 = J2, J
    return max(lam, math.exp(log_norm / 2.0 ** RATE_SQUARINGS))


@jit()
def first_kink(row, z, z1, K, h, s_min):  # pragma: no cover - compiled
    """Earliest fraction θ of a step from z to z1 at which some x_i changes sign, on RK4's
    continuous extension (stage derivatives K[0..3]); 2.0 if none or if closer to the start than
    ``s_min``. At such a kink of y = max(0, x) RK4 is only second order, so the integrators cut
    their step there."""
    best = 2.0
    for i in range(int(row[0])):
        x0 = z[i]
        if (x0 > 0.0) == (z1[i] > 0.0):
            continue
        d1 = h * K[0, i]
        d23 = h * (K[1, i] + K[2, i])
        d4 = h * K[3, i]
        pos0 = x0 > 0.0
        lo_s = 0.0
        hi_s = 1.0
        for _ in range(40):
            sm = 0.5 * (lo_s + hi_s)
            b1, b2, b4 = rk4_dense_weights(sm)
            if ((x0 + b1 * d1 + b2 * d23 + b4 * d4) > 0.0) == pos0:
                lo_s = sm
            else:
                hi_s = sm
        if s_min < hi_s < best:
            best = hi_s
    return best


@jit(inline=True)
def first_event(row, z, z1, K, t, h, s_min):  # pragma: no cover - compiled
    """The dispatch's event of this kind in a step from time ``t`` (s): its first kink (the
    network's right-hand side does not depend on t)."""
    return first_kink(row, z, z1, K, h, s_min)


@jit()
def _network_step(row, z, phi, h, K, out):  # pragma: no cover - compiled
    """One RK4 step of the network alone into ``out``; stage derivatives left in K[0..3]."""
    m = z.shape[0]
    zs = K[4]
    derivative(row, z, phi, K[0])
    for r in range(1, 4):
        c = 0.5 * h if r < 3 else h
        for i in range(m):
            zs[i] = z[i] + c * K[r - 1, i]
        derivative(row, zs, phi, K[r])
    for i in range(m):
        out[i] = z[i] + h / 6.0 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])


@jit(nrt=True, nogil=True)
def integrate_network(rows, z0, dt, n_rec, steps_per_rec, out_z, out_v):  # pragma: no cover - compiled
    """The networks alone (no body, φ = 0), RK4 with steps cut at the kinks of max(0, x):
    records z and V at t = 0 and every ``steps_per_rec`` steps into out_z (B, n_rec+1, 2n) and
    out_v (B, n_rec+1, n_joints)."""
    B = rows.shape[0]
    m = z0.shape[1]
    for b in range(B):
        row = rows[b]
        n = int(row[0])
        nj = int(row[1])
        z = z0[b].copy()
        z1 = z.copy()
        K = np.zeros((5, m))
        phi = np.zeros(max(nj, 1))
        for r in range(n_rec + 1):
            if r > 0:
                for _ in range(steps_per_rec):
                    h_left = dt
                    for _ev in range(2 * n + 1):
                        _network_step(row, z, phi, h_left, K, z1)
                        s = first_kink(row, z, z1, K, h_left, 1e-9 / h_left)
                        if s > 1.0 or _ev == 2 * n:
                            for i in range(m):
                                z[i] = z1[i]
                            break
                        h1 = s * h_left
                        _network_step(row, z, phi, h1, K, z1)
                        for i in range(m):
                            z[i] = z1[i]
                        h_left -= h1
            for i in range(m):
                out_z[b, r, i] = z[i]
            command(row, z, out_v[b, r])
