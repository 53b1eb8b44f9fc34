"""Compiled right-hand side of the swimming chain, for one rollout (Numba, float64).

The equations are those of :mod:`mubot.physics.dynamics` (the readable reference, used by the
tests as a second implementation): body twists of each segment, its constant body + added-mass
inertia, the Euler–Poincaré (planar Kirchhoff) bias terms, Lighthill end terms, exact resistive
drag and skin friction, the voice coil, and an unrolled Cholesky solve of the (N + 2)² mass
matrix. Everything is written as scalar loops over segments on preallocated scratch so that the
time loop allocates nothing: on one core, one evaluation of the 5-segment robot costs a few
hundred nanoseconds (``benchmarks/``), where XLA's batched small-matrix code measured several
times slower on this kind of CPU.

``P`` is the packed model table (:meth:`mubot.physics.model.Model.packed`): row ``F_X`` holds the
model field named in its definition below, per segment (per joint in the first N − 1 columns).
"""

from __future__ import annotations

import math

import numpy as np

from ..numerics import cholesky, cholesky_solve, jit, sincos
from .model import row

__all__ = ["accel", "coil", "passive_torque", "kinematics", "mass_matrix", "scratch", "NW"]

F_L, F_MASS, F_MVV, F_MVW, F_MWW = row("length"), row("mass"), row("mvv"), row("mvw"), row("mww")
F_MA0, F_MAL, F_H0, F_HK = row("ma_cranial"), row("ma_caudal"), row("depth0"), row("depth_slope")
F_KD, F_KF, F_FFWD, F_FBWD = row("drag_k"), row("friction_k"), row("form_fwd"), row("form_bwd")
F_LO, F_UP, F_INVR, F_K0, F_K2 = row("lower"), row("upper"), row("inv_resistance"), row("k0"), row("k2")
F_VMAX, F_EMF, F_STOPS, F_RES = row("vmax"), row("emf"), row("stops"), row("resistance")
F_KJ, F_CJ, F_KS, F_CS = row("stiffness"), row("damping"), row("stop_k"), row("stop_c")
_THIRD = 1.0 / 3.0

# scratch rows of W (shape (NW, N + 2))
W_C, W_S, W_U, W_V, W_BU, W_BV, W_FU, W_FV, W_FW, W_Q = range(10)
W_T, W_C2, W_S2, W_A1, W_A2, W_A3 = range(10, 16)  # suffix sums of mass_matrix
NW = 16


def scratch(n_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Work arrays for :func:`accel`: W (NW, N+2), M (N+2, N+2)."""
    n = n_segments + 2
    return np.zeros((NW, n)), np.zeros((n, n))


@jit()
def kinematics(P, q, qd, W):  # pragma: no cover - compiled
    """Segment cos/sin, twists (u, v) and the q̈-free parts of their rates, into rows of W."""
    N = q.shape[0] - 2
    pdx = qd[0]
    pdy = qd[1]
    bx = 0.0
    by = 0.0
    for i in range(N):
        om = qd[2 + i]
        si, ci = sincos(q[2 + i])
        W[W_C, i] = ci
        W[W_S, i] = si
        ui = ci * pdx + si * pdy
        vi = -si * pdx + ci * pdy
        W[W_U, i] = ui
        W[W_V, i] = vi
        W[W_BU, i] = om * vi + ci * bx + si * by
        W[W_BV, i] = -om * ui - si * bx + ci * by
        lw = P[F_L, i] * om
        pdx += lw * si
        pdy -= lw * ci
        bx += lw * om * ci
        by += lw * om * si


@jit()
def mass_matrix(P, W, M):  # pragma: no cover - compiled
    """Upper triangle of the mass matrix into M (after :func:`kinematics`), in O(N²).

    M = Σ_i G_iᵀ M_i G_i with G_i's rows made of sin/cos(θ_i − θ_j); product-to-sum identities
    turn the sums over distal segments i into suffix sums of (m ± m_vv) cos 2θ_i, sin 2θ_i, …,
    so no Jacobian is formed (the NumPy reference :func:`mubot.physics.dynamics.mass_matrix`
    builds it and the tests compare the two)."""
    N = M.shape[0] - 2
    tt = 0.0  # Σ_{i>k} (m + m_vv)
    cc = 0.0  # Σ_{i>k} (m_vv − m) cos 2θ_i
    ss = 0.0  # Σ_{i>k} (m_vv − m) sin 2θ_i
    a1 = 0.0  # Σ_{i>k} (m − m_vv) s_i c_i
    a2 = 0.0  # Σ_{i>k} (m c_i² + m_vv s_i²)
    a3 = 0.0  # Σ_{i>k} (m s_i² + m_vv c_i²)
    for k in range(N - 1, -1, -1):
        W[W_T, k] = tt
        W[W_C2, k] = cc
        W[W_S2, k] = ss
        W[W_A1, k] = a1
        W[W_A2, k] = a2
        W[W_A3, k] = a3
        m = P[F_MASS, k]
        v = P[F_MVV, k]
        ck = W[W_C, k]
        sk = W[W_S, k]
        tt += m + v
        cc += (v - m) * (ck * ck - sk * sk)
        ss += (v - m) * 2.0 * sk * ck
        a1 += (m - v) * sk * ck
        a2 += m * ck * ck + v * sk * sk
        a3 += m * sk * sk + v * ck * ck
    M[0, 0] = a2
    M[0, 1] = a1
    M[1, 1] = a3
    for j in range(N):
        cj = W[W_C, j]
        sj = W[W_S, j]
        lj = P[F_L, j]
        mvw = P[F_MVW, j]
        M[0, 2 + j] = -lj * (W[W_A1, j] * cj - W[W_A2, j] * sj) - mvw * sj
        M[1, 2 + j] = -lj * (W[W_A3, j] * cj - W[W_A1, j] * sj) + mvw * cj
        for k in range(j, N):
            ck = W[W_C, k]
            sk = W[W_S, k]
            lk = P[F_L, k]
            cm = cj * ck + sj * sk  # cos(θ_j − θ_k)
            cp = cj * ck - sj * sk  # cos(θ_j + θ_k)
            sp = sj * ck + cj * sk  # sin(θ_j + θ_k)
            val = 0.5 * lj * lk * (cm * W[W_T, k] + cp * W[W_C2, k] + sp * W[W_S2, k])
            if k > j:
                val -= P[F_MVW, k] * lj * cm
            else:
                val += P[F_MWW, j]
            M[2 + j, 2 + k] = val


@jit(inline=True)
def coil(P, k, phi, phid, V):  # pragma: no cover - compiled
    """Voice coil of joint k (eq. 4.7–4.8) at angle ``phi`` (rad), rate ``phid`` (rad/s) under
    the command ``V`` (V): (applied voltage after the ±limit clip, current A, torque N m)."""
    vmax = P[F_VMAX, k]
    vk = V
    if vk > vmax:
        vk = vmax
    elif vk < -vmax:
        vk = -vmax
    K = P[F_K0, k] + P[F_K2, k] * phi * phi
    I = (vk - P[F_EMF, k] * phid * K) * P[F_INVR, k]
    return vk, I, K * I


@jit(inline=True)
def passive_torque(P, k, phi, phid):  # pragma: no cover - compiled
    """Torque (N m) of joint k's passive spring and damper, −k φ − c φ̇, and of its compliant
    stop: past the limit a spring and damper that push the joint back and never pull."""
    t = -P[F_KJ, k] * phi - P[F_CJ, k] * phid
    ks = P[F_KS, k]
    if ks > 0.0:
        up = P[F_UP, k]
        lo = P[F_LO, k]
        if phi > up:
            ts = -ks * (phi - up) - P[F_CS, k] * phid
            if ts < 0.0:
                t += ts
        elif phi < lo:
            ts = ks * (lo - phi) - P[F_CS, k] * phid
            if ts > 0.0:
                t += ts
    return t


@jit(inline=True)
def segment_wrenches(P, qd, W):  # pragma: no cover - compiled
    """Per segment, in its own frame about p_i: the fluid wrench minus the inertial bias
    (Euler–Poincaré terms), into rows W_FU, W_FV, W_FW (after :func:`kinematics`)."""
    N = qd.shape[0] - 2
    for i in range(N):
        ui = W[W_U, i]
        vi = W[W_V, i]
        om = qd[2 + i]
        li = P[F_L, i]
        m = P[F_MASS, i]
        mvv = P[F_MVV, i]
        mvw = P[F_MVW, i]
        pu = m * ui
        pv = mvv * vi + mvw * om
        bwu = m * W[W_BU, i] - om * pv
        bwv = mvv * W[W_BV, i] + om * pu
        bww = mvw * W[W_BV, i] + ui * pv - vi * pu
        fu = -(P[F_KF, i] + (P[F_FFWD, i] if ui > 0.0 else P[F_FBWD, i])) * abs(ui) * ui
        # exact lateral drag: ∫ H|w|w ds, ∫ s H|w|w ds (see dynamics.lateral_drag)
        h0 = P[F_H0, i]
        hk = P[F_HK, i]
        omsafe = om if abs(om) > 1e-12 else 1e-12
        ss = vi / omsafe
        if ss < 0.0:
            ss = 0.0
        elif ss > li:
            ss = li
        c0 = vi * vi * h0
        c1 = vi * vi * hk - 2.0 * vi * om * h0
        c2 = om * om * h0 - 2.0 * vi * om * hk
        c3 = om * om * hk
        # antiderivatives of w²H and s w²H (multiplications by constants: divisions are slow)
        a1 = 0.5 * c1
        a2 = _THIRD * c2
        a3 = 0.25 * c3
        b0 = 0.5 * c0
        b1 = _THIRD * c1
        b2 = 0.25 * c2
        b3 = 0.2 * c3
        f0s = ss * (c0 + ss * (a1 + ss * (a2 + ss * a3)))
        f0l = li * (c0 + li * (a1 + li * (a2 + li * a3)))
        f1s = ss * ss * (b0 + ss * (b1 + ss * (b2 + ss * b3)))
        f1l = li * li * (b0 + li * (b1 + li * (b2 + li * b3)))
        wl = vi - om * li
        sg0 = 1.0 if vi > 0.0 else (-1.0 if vi < 0.0 else 0.0)
        sgl = 1.0 if wl > 0.0 else (-1.0 if wl < 0.0 else 0.0)
        i0 = sg0 * f0s + sgl * (f0l - f0s)
        i1 = sg0 * f1s + sgl * (f1l - f1s)
        kd = P[F_KD, i]
        fv = -kd * i0
        fw = kd * i1
        # Lighthill end terms (eq. 4.1–4.3)
        mal = P[F_MAL, i]
        ma0 = P[F_MA0, i]
        fu += 0.5 * mal * wl * wl - 0.5 * ma0 * vi * vi
        ft = -mal * ui * wl
        fv += ft + ma0 * ui * vi
        fw -= li * ft
        W[W_FU, i] = fu - bwu
        W[W_FV, i] = fv - bwv
        W[W_FW, i] = fw - bww


@jit()
def accel(P, q, qd, V, qdd, cur, W, M):  # pragma: no cover - compiled
    """q̈ (into ``qdd``) and coil currents (into ``cur``) for one state under the joint commands
    ``V`` (V); M is left holding the Cholesky factor of the mass matrix."""
    N = q.shape[0] - 2
    kinematics(P, q, qd, W)
    mass_matrix(P, W, M)
    segment_wrenches(P, qd, W)
    # generalised forces Q = Σ G_iᵀ W_i: world-frame forces and their suffix sums
    fx = 0.0
    fy = 0.0
    for i in range(N - 1, -1, -1):
        ci = W[W_C, i]
        si = W[W_S, i]
        W[W_Q, 2 + i] = -P[F_L, i] * (ci * fy - si * fx) + W[W_FW, i]
        fx += ci * W[W_FU, i] - si * W[W_FV, i]
        fy += si * W[W_FU, i] + ci * W[W_FV, i]
    W[W_Q, 0] = fx
    W[W_Q, 1] = fy
    for k in range(N - 1):
        phi = q[3 + k] - q[2 + k]
        phid = qd[3 + k] - qd[2 + k]
        _, I, t = coil(P, k, phi, phid, V[k])
        cur[k] = I
        t += passive_torque(P, k, phi, phid)
        W[W_Q, 3 + k] += t
        W[W_Q, 2 + k] -= t
    cholesky(M)
    cholesky_solve(M, W[W_Q], qdd)
