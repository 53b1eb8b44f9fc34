"""Hard, inelastic joint stops as constraints (compiled; thesis ch. 1: joints of ±9.7°).

A joint on its stop (``side`` = ±1 at the upper/lower stop) is held by a constraint torque pair;
a joint reaching its stop is stopped by an inelastic impulse. Both solve, with the Cholesky
factor of the mass matrix, small systems in the Gram matrix D M⁻¹ Dᵀ of the joint constraints
(D_k = ∂φ_k/∂q); with release allowed, the linear complementarity problem of unilateral stops
decides which stops keep pushing. See docs/physics.md, "Joint stops".
"""

from __future__ import annotations

import math

import numba as nb

from ..numerics import cholesky_back, jit

__all__ = ["lock_joints", "stop_scratch_rows", "SS_LAM"]


@jit()
def stop_scratch_rows(n_joints):  # pragma: no cover - compiled
    """Rows of the scratch array SS of :func:`lock_joints` (its width is N + 2)."""
    return 3 * n_joints + 4


# rows of the joint-stop scratch SS (shape (3 (N−1) + 4, N + 2)): λ per joint, the velocity
# (or acceleration) before the constraint, the active set, Σ λ_k Y_k, then Y_k = L⁻¹ D_kᵀ per
# joint (M = L Lᵀ), the Gram matrix Y_aᵀ Y_b = D_a M⁻¹ D_bᵀ, and the compact system.
SS_LAM, SS_V0, SS_ACT, SS_YSUM, SS_Y0 = 0, 1, 2, 3, 4


@jit()
def _solve_locked(SS, act, nj, A0, G0):  # pragma: no cover - compiled
    """λ on the joints with act_k ≠ 0: (D M⁻¹ Dᵀ)_LL λ = −D_L v0, into SS[SS_LAM] (0 elsewhere)."""
    na = 0
    for k in range(nj):
        SS[SS_LAM, k] = 0.0
        if act[k] != 0.0:
            na += 1
    if na == 0:
        return
    ia = 0
    for a in range(nj):
        if act[a] == 0.0:
            continue
        ib = 0
        for b in range(nj):
            if act[b] == 0.0:
                continue
            SS[A0 + ia, ib] = SS[G0 + a, b]
            ib += 1
        SS[A0 + ia, na] = -(SS[SS_V0, 3 + a] - SS[SS_V0, 2 + a])
        ia += 1
    for c in range(na):  # SPD: Gaussian elimination without pivoting
        piv = 1.0 / SS[A0 + c, c]
        for r in range(c + 1, na):
            f = SS[A0 + r, c] * piv
            for cc in range(c, na + 1):
                SS[A0 + r, cc] -= f * SS[A0 + c, cc]
    for c in range(na - 1, -1, -1):
        acc = SS[A0 + c, na]
        for cc in range(c + 1, na):
            acc -= SS[A0 + c, cc] * SS[A0 + cc, na]
        SS[A0 + c, na] = acc / SS[A0 + c, c]
    ia = 0
    for k in range(nj):
        if act[k] != 0.0:
            SS[SS_LAM, k] = SS[A0 + ia, na]
            ia += 1


@jit(inline=True)
def _add_stop_response(M, act, v, SS, n, nj):  # pragma: no cover - compiled
    """v += M⁻¹ Dᵀ λ = L⁻ᵀ Σ_k λ_k Y_k over the joints with act_k ≠ 0 (λ in SS[SS_LAM])."""
    ys = SS[SS_YSUM]
    for i in range(n):
        ys[i] = 0.0
    for k in range(nj):
        if act[k] == 0.0:
            continue
        lam = SS[SS_LAM, k]
        yk = SS[SS_Y0 + k]
        for i in range(2 + k, n):
            ys[i] += lam * yk[i]
    cholesky_back(M, ys)
    for i in range(n):
        v[i] += ys[i]


@jit(nb.void(nb.float64[:, ::1], nb.float64[::1], nb.float64[::1], nb.float64[:, ::1], nb.int64, nb.int64, nb.int64))
def _hold_locked_equality(M, side, v, SS, n, nj, na):  # pragma: no cover - compiled
    """The common case of :func:`lock_joints` (no release: the RK4 stages after the first): every
    locked joint held, D_L M⁻¹ D_Lᵀ λ = −D_L v, solved on compact rows. Expects the Y_k rows of
    the locked joints already filled by the caller."""
    G0 = SS_Y0 + nj
    A0 = G0 + nj
    ia = 0
    for a in range(nj):  # compact index list, rhs
        if side[a] != 0.0:
            SS[SS_ACT, ia] = a
            SS[A0 + ia, na] = -(v[3 + a] - v[2 + a])
            ia += 1
    for ia in range(na):  # Gram matrix of the compact Y rows: Cholesky in place, lower part
        ka = int(SS[SS_ACT, ia])
        for ib in range(ia + 1):
            kb = int(SS[SS_ACT, ib])
            acc = 0.0
            for i in range(2 + max(ka, kb), n):
                acc += SS[SS_Y0 + ka, i] * SS[SS_Y0 + kb, i]
            for c in range(ib):
                acc -= SS[A0 + ia, c] * SS[A0 + ib, c]
            if ib == ia:
                SS[A0 + ia, ia] = math.sqrt(acc)
            else:
                SS[A0 + ia, ib] = acc / SS[A0 + ib, ib]
    for ia in range(na):  # forward
        acc = SS[A0 + ia, na]
        for c in range(ia):
            acc -= SS[A0 + ia, c] * SS[A0 + c, na]
        SS[A0 + ia, na] = acc / SS[A0 + ia, ia]
    for ia in range(na - 1, -1, -1):  # backward: λ in column na
        acc = SS[A0 + ia, na]
        for c in range(ia + 1, na):
            acc -= SS[A0 + c, ia] * SS[A0 + c, na]
        SS[A0 + ia, na] = acc / SS[A0 + ia, ia]
    for k in range(nj):
        SS[SS_LAM, k] = 0.0
    for ia in range(na):
        SS[SS_LAM, int(SS[SS_ACT, ia])] = SS[A0 + ia, na]
    _add_stop_response(M, side, v, SS, n, nj)


@jit(inline=True)
def _constraint_rows(M, side, SS, n, nj):  # pragma: no cover - compiled
    """Y_k = L⁻¹ D_kᵀ (M = L Lᵀ) for each joint on a stop; the active set starts as all of them.
    Returns how many there are."""
    act = SS[SS_ACT]
    na = 0
    for k in range(nj):
        act[k] = side[k] * side[k]
        if side[k] == 0.0:
            continue
        na += 1
        # D_k is −1 at 2 + k, +1 at 3 + k, so rows above 2 + k stay zero
        yk = SS[SS_Y0 + k]
        for i in range(2 + k):
            yk[i] = 0.0
        for i in range(2 + k, n):
            acc = -1.0 if i == 2 + k else (1.0 if i == 3 + k else 0.0)
            for j in range(2 + k, i):
                acc -= M[i, j] * yk[j]
            yk[i] = acc * M[i, i]
    return na


@jit(inline=True)
def _gram(side, SS, n, nj, G0):  # pragma: no cover - compiled
    """The Gram matrix Y_aᵀ Y_b = D_a M⁻¹ D_bᵀ of the joints on a stop, into rows G0.."""
    for a in range(nj):
        if side[a] == 0.0:
            continue
        ya = SS[SS_Y0 + a]
        for b in range(a, nj):
            if side[b] == 0.0:
                continue
            yb = SS[SS_Y0 + b]
            acc = 0.0
            for i in range(2 + b, n):
                acc += ya[i] * yb[i]
            SS[G0 + a, b] = acc
            SS[G0 + b, a] = acc


@jit(inline=True)
def _rate_after(SS, act, nj, G0, k):  # pragma: no cover - compiled
    """φ̇_k (or φ̈_k) after the current stop response: D_k v0 + Σ_j λ_j D_k M⁻¹ D_jᵀ."""
    b = SS[SS_V0, 3 + k] - SS[SS_V0, 2 + k]
    for j in range(nj):
        if act[j] != 0.0:
            b += SS[SS_LAM, j] * SS[G0 + k, j]
    return b


@jit(inline=True)
def _worst_violation(side, SS, act, nj, G0):  # pragma: no cover - compiled
    """The joint of the worst complementarity violation, or −1: a pulling stop (μ < 0) or a
    free joint driven into its stop (b < 0)."""
    worst = 0.0
    kw = -1
    scale = 0.0
    for k in range(nj):
        if side[k] != 0.0:
            scale = max(scale, abs(SS[SS_V0, 3 + k] - SS[SS_V0, 2 + k]))
    tol = 1e-12 * scale
    for k in range(nj):
        if side[k] == 0.0 or act[k] == 2.0:  # 2: held by the stick rule
            continue
        if act[k] != 0.0:
            mu = -side[k] * SS[SS_LAM, k] * SS[G0 + k, k]  # as the rate it removes
            if mu < -tol and mu < worst:
                worst = mu
                kw = k
        else:
            b = -side[k] * _rate_after(SS, act, nj, G0, k)
            if b < -tol and b < worst:
                worst = b
                kw = k
    return kw


@jit(inline=True)
def _slow_separation(side, SS, act, nj, G0, stick):  # pragma: no cover - compiled
    """A free joint leaving its stop slower than ``stick`` (rad/s), or −1."""
    for k in range(nj):
        if side[k] == 0.0 or act[k] != 0.0:
            continue
        if -side[k] * _rate_after(SS, act, nj, G0, k) < stick:
            return k
    return -1


# Explicit signature: one compiled version whatever literal flags the callers pass.
@jit(nb.void(nb.float64[:, ::1], nb.float64[::1], nb.float64[::1], nb.float64[:, ::1], nb.int64, nb.float64))
def lock_joints(M, side, v, SS, release, stick):  # pragma: no cover - compiled
    """Constrain the joints on their stops (``side`` ±1: at the upper/lower stop, 0: free).

    With M holding its :func:`~mubot.numerics.cholesky` factor, adds M⁻¹ Dᵀ λ to ``v``: for
    ``v`` = q̈ this is the stop torque that holds a joint, for ``v`` = q̇ the inelastic impact
    impulse. Both are internal torque pairs, so body + fluid momentum is conserved.

    Without ``release`` every locked joint gets φ̇_k (or φ̈_k) = 0. With it, λ solves the linear
    complementarity problem of unilateral stops: a stop only pushes (μ_k = −side_k λ_k ≥ 0), a
    joint it does not push may move away from its stop but not into it (b_k = −side_k D_k v ≥ 0),
    and μ_k b_k = 0. The active set is found by pivoting on the worst violation from all-locked
    (exact for these small, well-conditioned systems). With ``stick`` > 0 (impacts), a joint
    that would leave its stop slower than ``stick`` (rad/s) stays on it: resting contact, which
    the acceleration-level problem of the next step decides; releasing it would let it fall
    straight back and impact again without the clock advancing. Joints left free get side_k = 0;
    λ_k is left in SS[SS_LAM, k]."""
    n = v.shape[0]
    nj = n - 3
    G0 = SS_Y0 + nj
    A0 = G0 + nj
    na = _constraint_rows(M, side, SS, n, nj)
    if na == 0:
        return
    if not release:
        _hold_locked_equality(M, side, v, SS, n, nj, na)
        return
    act = SS[SS_ACT]
    for i in range(n):
        SS[SS_V0, i] = v[i]
    _gram(side, SS, n, nj, G0)
    for _ in range(4 * nj + 4):
        _solve_locked(SS, act, nj, A0, G0)
        kw = _worst_violation(side, SS, act, nj, G0)
        if kw < 0 and stick > 0.0:
            kw = _slow_separation(side, SS, act, nj, G0, stick)
            if kw >= 0:  # slow separations stay in contact
                act[kw] = 2.0
                continue
        if kw < 0:
            break
        act[kw] = 1.0 - act[kw]
    for k in range(nj):
        if act[k] == 0.0:
            side[k] = 0.0
    _add_stop_response(M, act, v, SS, n, nj)
