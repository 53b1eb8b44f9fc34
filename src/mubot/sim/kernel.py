"""The compiled time loop: fixed-step RK4 of body + controller, many rollouts at once.

Rollouts are independent and run in parallel over CPU threads (the compiled loop releases the
GIL); each runs exactly the same scalar code whatever the batch size or thread count, so a
batch is bit-identical to the same rollouts run one by one.

One step integrates y = (q, q̇, z, E): body coordinates, controller state, and each actuator's
Joule energy (dE/dt = I²R, so mean power is exact to integrator accuracy). The controller is
reached only through :mod:`mubot.sim.controllers.dispatch`. A rollout whose state stops being
finite or whose rates pass ``MAX_RATE`` keeps its last valid state, is flagged diverged with the
time it happened, and stops integrating; a bad rollout never spreads NaN.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..numerics import cholesky, cholesky_solve, first_sign_change, jit, monotone_pieces, rk4_dense_weights
from ..physics.kernel import F_CS, F_KS, F_LO, F_RES, F_STOPS, F_UP, F_VMAX, NW, accel, coil, kinematics, mass_matrix
from ..physics.stops import SS_LAM, lock_joints, stop_scratch_rows
from .controllers import dispatch

__all__ = ["MAX_RATE", "rollout_batch"]

#: rates (m/s, rad/s) past which a rollout is declared diverged
MAX_RATE = 1.0e3

# rows of the per-rollout scratch S
R_QS, R_QDS, R_ZS = 0, 1, 2  # stage state
R_K1Q, R_K1V, R_K1Z, R_K1E = 3, 7, 11, 15  # stage derivatives k1..k4: rows R_K1x + 0..3
R_V, R_CUR, R_PHI = 19, 20, 21
R_Q1, R_QD1, R_Z1, R_E1 = 22, 23, 24, 25  # end of the step being tried
R_MU1, R_MU4 = 26, 27  # push of each locked joint's stop at the first and last stage
R_VS1 = 28  # the joint commands of stages 1..4: rows R_VS1 + 0..3
R_ZT, R_VT, R_G = 32, 33, 34  # controller state, commands and clip margins at a θ of the tried step
R_GA, R_GB = 35, 36  # the clip margins at the ends of a sampled interval
R_ZK1 = 37  # stage derivatives of the controller alone (rows R_ZK1 + 0..3), its stage state, joint angles
R_ZST, R_PHS = 41, 42
NS = 43
#: samples of a step's continuous extension on which a command's crossing of the actuator's
#: clip is looked for (between them, by bisection)
CLIP_SAMPLES = 8
#: |V| within this share of the clip at a stage: the step is searched for a crossing (a graze
#: that rises above the clip between two stages)
CLIP_NEAR = 0.02
#: most stop events (impacts) resolved inside one step before falling back to projection
MAX_EVENTS_PER_JOINT = 4
#: after an impact, joints leaving their stop slower than this (rad/s) stay in resting contact
STICK_RATE = 1.0e-6
#: a free joint's excursion past its stop (rad) below which a step's continuous extension does
#: not count as an impact: round-off of a joint that has just left its stop at rest
PEN_TOL = 1.0e-12
#: the deepest first dip (rad) of a joint freed at rest that counts as the error of the continuous
#: extension rather than an impact (it scales as dt⁶: ~1e-9 rad at 2 ms)
DIP_TOL = 1.0e-6

_A1 = nb.float64[::1]
_A2 = nb.float64[:, ::1]
_I = nb.int64
_F = nb.float64


@jit(inline=True)
def _deriv(P, kind, row, steps_per_cmd, t, step, q, qd, z, lock, release, S, r, W, M, SS):  # pragma: no cover
    """Stage derivative r (0..3) of (q, q̇, z, E) into the rows R_K1x + r of S."""
    nj = q.shape[0] - 3
    V = S[R_VS1 + r]
    cur = S[R_CUR]
    qdd = S[R_K1V + r, : q.shape[0]]  # exact length: lock_joints sizes itself from it
    dispatch.command(kind, row, z, t, step, steps_per_cmd, nj, V)
    accel(P, q, qd, V, qdd, cur, W, M)
    for k in range(nj):
        if lock[k] != 0.0:
            lock_joints(M, lock, qdd, SS, release, 0.0)
            break
    if r == 0 or r == 3:
        mu = S[R_MU1 if r == 0 else R_MU4]
        for k in range(nj):
            mu[k] = -lock[k] * SS[SS_LAM, k] if lock[k] != 0.0 else 0.0
    ed = S[R_K1E + r]
    for k in range(nj):
        ed[k] = cur[k] * cur[k] * P[F_RES, k]
    kq = S[R_K1Q + r]
    for i in range(q.shape[0]):
        kq[i] = qd[i]
    if dispatch.has_state(kind):
        phi = S[R_PHI]
        for k in range(nj):
            phi[k] = q[3 + k] - q[2 + k]
        dispatch.derivative(kind, row, z, phi, S[R_K1Z + r])


@jit(nb.boolean(_A2, _I, _A1, _I, _F, _I, _F, _A1, _A1, _A1, _A1, _A1, _I, _A2, _A2, _A2, _A2))
def _rk4(P, kind, row, steps_per_cmd, t, step, h, q, qd, z, e, lock, release, S, W, M, SS):  # pragma: no cover
    """One RK4 step of length h from (q, q̇, z, e) into rows R_Q1.. of S; the joints in ``lock``
    stay on their stops (with ``release``, freed at the first stage if their stop force would
    pull). Returns False if the result is not finite or its rates exceed MAX_RATE."""
    n = q.shape[0]
    nz = z.shape[0]
    nj = n - 3
    # rows of S are as wide as the widest state (the controller's): the stage state gets exact lengths
    qs = S[R_QS, :n]
    qds = S[R_QDS, :n]
    zs = S[R_ZS, :nz]
    _deriv(P, kind, row, steps_per_cmd, t, step, q, qd, z, lock, release, S, 0, W, M, SS)
    for r in range(1, 4):
        c = 0.5 * h if r < 3 else h
        for i in range(n):
            qs[i] = q[i] + c * S[R_K1Q + r - 1, i]
            qds[i] = qd[i] + c * S[R_K1V + r - 1, i]
        for i in range(nz):
            zs[i] = z[i] + c * S[R_K1Z + r - 1, i]
        _deriv(P, kind, row, steps_per_cmd, t + c, step, qs, qds, zs, lock, 0, S, r, W, M, SS)
    w = h / 6.0
    ok = True
    for i in range(n):
        a = q[i] + w * (S[R_K1Q, i] + 2.0 * S[R_K1Q + 1, i] + 2.0 * S[R_K1Q + 2, i] + S[R_K1Q + 3, i])
        b = qd[i] + w * (S[R_K1V, i] + 2.0 * S[R_K1V + 1, i] + 2.0 * S[R_K1V + 2, i] + S[R_K1V + 3, i])
        if not (abs(b) < MAX_RATE) or not math.isfinite(a):
            ok = False
        S[R_Q1, i] = a
        S[R_QD1, i] = b
    for i in range(nz):
        c = z[i] + w * (S[R_K1Z, i] + 2.0 * S[R_K1Z + 1, i] + 2.0 * S[R_K1Z + 2, i] + S[R_K1Z + 3, i])
        if not math.isfinite(c):
            ok = False
        S[R_Z1, i] = c
    for k in range(nj):
        S[R_E1, k] = e[k] + w * (S[R_K1E, k] + 2.0 * S[R_K1E + 1, k] + 2.0 * S[R_K1E + 2, k] + S[R_K1E + 3, k])
    return ok


@jit()
def _advance_controller(kind, row, z, S, h, frac, q):  # pragma: no cover - compiled
    """The controller state to t + θh (θ = ``frac``) by a fresh RK4 step of its own equations,
    with the joint angles it feeds back taken from the body's continuous extension (``q``: the
    body at the start of the tried step).

    The extension is only third order and its error grows as (hλ)⁴ with the controller's
    fastest rate λ: a Matsuoka neuron of τ = 5 ms has λ ≈ 500 s⁻¹, so at every event the
    extension put an error of ~1e-4 into the CPG's state at 2 ms (and 2e-5 at 0.5 ms: the
    coupled loop converged no faster than first order). A step of the network alone costs a
    fraction of a body evaluation."""
    nz = z.shape[0]
    nj = q.shape[0] - 3
    zs = S[R_ZST, :nz]
    phi = S[R_PHS]
    hf = frac * h
    for r in range(4):
        c = 0.0 if r == 0 else (0.5 * hf if r < 3 else hf)
        b1, b2, b4 = rk4_dense_weights(c / h)
        for k in range(nj):
            a0 = 2 + k
            a1 = 3 + k
            d0 = b1 * S[R_K1Q, a0] + b2 * (S[R_K1Q + 1, a0] + S[R_K1Q + 2, a0]) + b4 * S[R_K1Q + 3, a0]
            d1 = b1 * S[R_K1Q, a1] + b2 * (S[R_K1Q + 1, a1] + S[R_K1Q + 2, a1]) + b4 * S[R_K1Q + 3, a1]
            phi[k] = q[a1] - q[a0] + h * (d1 - d0)
        for i in range(nz):
            zs[i] = z[i] if r == 0 else z[i] + c * S[R_ZK1 + r - 1, i]
        dispatch.derivative(kind, row, zs, phi, S[R_ZK1 + r])
    w = hf / 6.0
    for i in range(nz):
        z[i] += w * (S[R_ZK1, i] + 2.0 * S[R_ZK1 + 1, i] + 2.0 * S[R_ZK1 + 2, i] + S[R_ZK1 + 3, i])


@jit()
def _advance_dense(kind, row, S, q, qd, z, e, h, frac):  # pragma: no cover - compiled
    """Move the state to t + θh on the tried step's continuous extension: an event inside a step
    costs no extra evaluation of the body, at the integrator's own order of accuracy; a
    controller with a state of its own takes a fresh step of its own equations instead
    (:func:`_advance_controller`)."""
    if dispatch.has_state(kind):
        _advance_controller(kind, row, z, S, h, frac, q)
    b1, b2, b4 = rk4_dense_weights(frac)
    for i in range(q.shape[0]):
        q[i] += h * (b1 * S[R_K1Q, i] + b2 * (S[R_K1Q + 1, i] + S[R_K1Q + 2, i]) + b4 * S[R_K1Q + 3, i])
        qd[i] += h * (b1 * S[R_K1V, i] + b2 * (S[R_K1V + 1, i] + S[R_K1V + 2, i]) + b4 * S[R_K1V + 3, i])
    for k in range(e.shape[0]):
        e[k] += h * (b1 * S[R_K1E, k] + b2 * (S[R_K1E + 1, k] + S[R_K1E + 2, k]) + b4 * S[R_K1E + 3, k])


@jit(inline=True)
def _cubic_root_up(c0, a, b, c, lo_s, hi_s):  # pragma: no cover - compiled
    """Root of g(s) = c0 + s (a + s (b + s c)) on [lo_s, hi_s], where g increases from < 0 to > 0."""
    for _ in range(52):
        sm = 0.5 * (lo_s + hi_s)
        if c0 + sm * (a + sm * (b + sm * c)) >= 0.0:
            hi_s = sm
        else:
            lo_s = sm
    return hi_s


@jit(inline=True)
def _joint_cubic(S, r0, h, k):  # pragma: no cover - compiled
    """(ca, cb, cc) of joint k's increment θ (ca + θ (cb + θ cc)) over the tried step of length h,
    on the continuous extension of the quantity whose stage derivatives are rows r0..r0+3 of S
    (R_K1Q: the angle φ_k; R_K1V: its rate), from the weights of rk4_dense_weights."""
    d1 = h * (S[r0, 3 + k] - S[r0, 2 + k])
    d23 = h * (S[r0 + 1, 3 + k] - S[r0 + 1, 2 + k] + S[r0 + 2, 3 + k] - S[r0 + 2, 2 + k])
    d4 = h * (S[r0 + 3, 3 + k] - S[r0 + 3, 2 + k])
    return d1, -1.5 * d1 + d23 - 0.5 * d4, (2.0 / 3.0) * (d1 - d23 + d4)


@jit()
def _first_crossing(P, q, S, h, lock):  # pragma: no cover - compiled
    """Earliest fraction θ ∈ [0, 1] of the tried step at which a free joint with stops reaches
    one, on the step's continuous extension; 2.0 if none. The joint index goes to S[R_PHI, 0].

    φ_k(θ) on the extension is a cubic in θ. It is split at the zeros of its derivative into
    monotone pieces, and the first piece that rises to more than PEN_TOL past a limit holds the
    event: so a joint that grazes its stop and comes back inside the same step is found too, not
    only one that ends the step past its range. An excursion of less than PEN_TOL (round-off of a
    joint that has just left its stop at rest) is not an event."""
    nj = q.shape[0] - 3
    best = 2.0
    for k in range(nj):
        if lock[k] != 0.0 or P[F_STOPS, k] == 0.0:
            continue
        p0 = q[3 + k] - q[2 + k]
        ca, cb, cc = _joint_cubic(S, R_K1Q, h, k)  # φ(θ) − p0 = θ (ca + θ (cb + θ cc))
        reach = abs(ca) + abs(cb) + abs(cc)
        up = P[F_UP, k]
        lo = P[F_LO, k]
        if p0 + reach < up - PEN_TOL and p0 - reach > lo + PEN_TOL:
            continue  # cannot reach either stop in this step
        r1, r2 = monotone_pieces(ca, cb, cc)
        for side in range(2):
            sg = 1.0 if side == 0 else -1.0
            lim = up if side == 0 else lo
            g0 = sg * (p0 - lim)
            ga_ = sg * ca
            gb_ = sg * cb
            gc_ = sg * cc
            # on the stop at rest at the start: the joint has just been freed (its acceleration
            # leaves the stop); a first dip into the stop that turns back inside the step is the
            # error of the extension (its curvature at θ = 0 is only first-order accurate), not
            # an impact
            at_rest = g0 >= -PEN_TOL and abs(ga_) <= PEN_TOL
            a = 0.0
            va = g0
            for piece in range(3):
                b = r1 if piece == 0 else (r2 if piece == 1 else 1.0)
                if b > 1.0:
                    b = 1.0
                if b < a:
                    continue
                vb = g0 + b * (ga_ + b * (gb_ + b * gc_))
                if vb > va and vb > PEN_TOL and not (piece == 0 and at_rest and b < 1.0 and vb <= DIP_TOL):
                    s = a if va >= 0.0 else _cubic_root_up(g0, ga_, gb_, gc_, a, b)
                    if s < best:
                        best = s
                        S[R_PHI, 0] = k
                    break
                a = b
                va = vb
                if b >= 1.0:
                    break
    return best


@jit()
def _first_compliant(P, q, qd, S, h, s_min):  # pragma: no cover - compiled
    """Earliest fraction θ ∈ (s_min, 1] of the tried step at which a compliant stop's torque has a
    jump or a kink: the joint enters or leaves the stop (the damper's torque −c φ̇ sets in at
    once), or, inside it, the spring and damper's torque changes sign (the stop never pulls:
    it is clipped at zero); 2.0 if none.

    Unlocated, these made a compliant stop first order: −38 % of the speed at 2 ms
    (docs/physics.md, "Time step"). φ and φ̇ are cubics in θ on the continuous extension, so
    each condition is a cubic's sign change."""
    best = 2.0
    for k in range(q.shape[0] - 3):
        ks = P[F_KS, k]
        if ks <= 0.0:
            continue
        cs = P[F_CS, k]
        p0 = q[3 + k] - q[2 + k]
        v0 = qd[3 + k] - qd[2 + k]
        pa, pb, pc = _joint_cubic(S, R_K1Q, h, k)
        va, vb, vc = _joint_cubic(S, R_K1V, h, k)
        reach = abs(pa) + abs(pb) + abs(pc)
        up = P[F_UP, k]
        lo = P[F_LO, k]
        if p0 + reach < up and p0 - reach > lo:
            continue  # neither stop within reach of this step
        for side in range(2):
            sg = 1.0 if side == 0 else -1.0
            lim = up if side == 0 else lo
            # entry or exit: sg (φ − lim) changes sign
            s = first_sign_change(sg * (p0 - lim), sg * pa, sg * pb, sg * pc, s_min)
            if s < best:
                best = s
            # inside: the torque sg (−k (φ − lim)) − c φ̇ ... as sg τ = −k sg (φ − lim) − c sg φ̇
            c0 = -ks * sg * (p0 - lim) - cs * sg * v0
            ca = -ks * sg * pa - cs * sg * va
            cb = -ks * sg * pb - cs * sg * vb
            cc = -ks * sg * pc - cs * sg * vc
            s0 = s_min
            for _ in range(3):
                s = first_sign_change(c0, ca, cb, cc, s0)
                if s >= best:
                    break
                if sg * (p0 + s * (pa + s * (pb + s * pc)) - lim) > 0.0:
                    best = s
                    break
                s0 = s
    return best


@jit()
def _first_release(S, lock):  # pragma: no cover - compiled
    """Earliest fraction s of the tried step at which a locked joint's stop stops pushing
    (μ_k linear between the first and the last stage); 2.0 if none. Joint index → S[R_PHI, 1]."""
    best = 2.0
    for k in range(lock.shape[0]):
        if lock[k] == 0.0:
            continue
        m1 = S[R_MU1, k]
        m4 = S[R_MU4, k]
        if m4 < 0.0 and m1 > 0.0:
            sk = m1 / (m1 - m4)
            if sk < best:
                best = sk
                S[R_PHI, 1] = k
    return best


@jit(inline=True)
def _clip_margins(P, kind, row, steps_per_cmd, t, step, z, S, h, frac, nj):  # pragma: no cover - compiled
    """|V_k| − V_max,k of the commands at θ = ``frac`` of the tried step (the controller state on
    its continuous extension) into S[R_G]."""
    nz = z.shape[0]
    zt = S[R_ZT, :nz]
    b1, b2, b4 = rk4_dense_weights(frac)
    for i in range(nz):
        zt[i] = z[i] + h * (b1 * S[R_K1Z, i] + b2 * (S[R_K1Z + 1, i] + S[R_K1Z + 2, i]) + b4 * S[R_K1Z + 3, i])
    V = S[R_VT]
    dispatch.command(kind, row, zt, t + frac * h, step, steps_per_cmd, nj, V)
    for k in range(nj):
        S[R_G, k] = abs(V[k]) - P[F_VMAX, k]


@jit()
def _first_clip(P, kind, row, steps_per_cmd, t, step, z, S, h, s_min, nj):  # pragma: no cover - compiled
    """Earliest fraction θ ∈ (s_min, 1] of the tried step at which a joint's command crosses its
    actuator's clip ±V_max (into or out of it); 2.0 if none. The joint index goes to S[R_PHI, 2].

    The clip is a kink of the body's right-hand side (the applied voltage stops following the
    command), across which RK4 is only second order: unlocated, it was the largest error of a
    step under a clipped command (docs/physics.md, "Time step"). A step is searched when its
    stage commands straddle the clip or come within CLIP_NEAR of it; the commands are sampled on
    the continuous extension and the first sign change of |V| − V_max is bisected."""
    if not dispatch.continuous_command(kind):
        return 2.0
    near = False
    for k in range(nj):
        vmax = P[F_VMAX, k]
        g1 = abs(S[R_VS1, k]) - vmax
        g2 = abs(S[R_VS1 + 1, k]) - vmax
        g3 = abs(S[R_VS1 + 2, k]) - vmax
        g4 = abs(S[R_VS1 + 3, k]) - vmax
        lo = min(min(g1, g2), min(g3, g4))
        hi = max(max(g1, g2), max(g3, g4))
        if (lo <= 0.0 <= hi) or min(abs(lo), abs(hi)) < CLIP_NEAR * vmax:
            near = True
            break
    if not near:
        return 2.0
    _clip_margins(P, kind, row, steps_per_cmd, t, step, z, S, h, 0.0, nj)
    for k in range(nj):
        S[R_GB, k] = S[R_G, k]
    for i in range(1, CLIP_SAMPLES + 1):
        a = (i - 1) / CLIP_SAMPLES
        b = i / CLIP_SAMPLES
        _clip_margins(P, kind, row, steps_per_cmd, t, step, z, S, h, b, nj)
        for k in range(nj):
            S[R_GA, k] = S[R_GB, k]
            S[R_GB, k] = S[R_G, k]
        best = 2.0
        for k in range(nj):
            pos_a = S[R_GA, k] > 0.0
            if pos_a == (S[R_GB, k] > 0.0):
                continue
            lo_s = a
            hi_s = b
            for _ in range(36):
                sm = 0.5 * (lo_s + hi_s)
                _clip_margins(P, kind, row, steps_per_cmd, t, step, z, S, h, sm, nj)
                if (S[R_G, k] > 0.0) == pos_a:
                    lo_s = sm
                else:
                    hi_s = sm
            if s_min < hi_s < best:
                best = hi_s
                S[R_PHI, 2] = k
        if best <= 1.0:
            return best
    return 2.0


@jit()
def _take_tried(S, q, qd, z, e):  # pragma: no cover - compiled
    """Accept the tried step: the state becomes the end of it (rows R_Q1.. of S)."""
    for i in range(q.shape[0]):
        q[i] = S[R_Q1, i]
        qd[i] = S[R_QD1, i]
    for i in range(z.shape[0]):
        z[i] = S[R_Z1, i]
    for k in range(e.shape[0]):
        e[k] = S[R_E1, k]


@jit()
def _impact(P, q, qd, k, lock, W, M, SS):  # pragma: no cover - compiled
    """Joint k reaches its stop: put it exactly on the stop and stop it with an inelastic impulse
    (the joints already on their stops stay there unless the impulse frees them)."""
    n = q.shape[0]
    phi = q[3 + k] - q[2 + k]
    up = P[F_UP, k]
    lo = P[F_LO, k]
    lim = up if phi > 0.5 * (up + lo) else lo
    d = lim - phi
    for j in range(3 + k, n):
        q[j] += d
    lock[k] = 1.0 if lim == up else -1.0
    # free joints that are on a stop at this moment (one that has just left it at rest, or
    # arrives at once) take part in the same impulse problem: the LCP frees those it would pull
    for j in range(n - 3):
        if lock[j] != 0.0 or P[F_STOPS, j] == 0.0:
            continue
        pj = q[3 + j] - q[2 + j]
        if pj >= P[F_UP, j] - PEN_TOL:
            lock[j] = 1.0
            lj = P[F_UP, j]
        elif pj <= P[F_LO, j] + PEN_TOL:
            lock[j] = -1.0
            lj = P[F_LO, j]
        else:
            continue
        dj = lj - pj
        for i in range(3 + j, n):
            q[i] += dj
    kinematics(P, q, qd, W)
    mass_matrix(P, W, M)
    cholesky(M)
    lock_joints(M, lock, qd, SS, 1, STICK_RATE)


@jit()
def _hold_locked(P, q, qd, lock):  # pragma: no cover - compiled
    """Remove round-off drift of the joints on their stops: φ_k on the stop, φ̇_k = 0."""
    n = q.shape[0]
    for k in range(n - 3):
        if lock[k] == 0.0:
            continue
        lim = P[F_UP, k] if lock[k] > 0.0 else P[F_LO, k]
        d = lim - (q[3 + k] - q[2 + k])
        dv = -(qd[3 + k] - qd[2 + k])
        for j in range(3 + k, n):
            q[j] += d
            qd[j] += dv


@jit()
def _project_overshoots(P, q, qd, lock, W, M, SS):  # pragma: no cover - compiled
    """Too many events in one step: resolve every remaining overshoot as an impact in place."""
    for k in range(q.shape[0] - 3):
        p_ = q[3 + k] - q[2 + k]
        if lock[k] == 0.0 and P[F_STOPS, k] != 0.0 and (p_ > P[F_UP, k] or p_ < P[F_LO, k]):
            _impact(P, q, qd, k, lock, W, M, SS)


@jit(inline=True)
def _substep(P, kind, row, steps_per_cmd, t, h, step, max_events, stops, compliant, q, qd, z, e, lock, S, Wk, M, SS):  # pragma: no cover
    """A step of ``h`` from time ``t`` (within physics step ``step``); returns the time of
    divergence, or −1.

    The step is tried whole; if a free joint reaches a stop inside it (also one that grazes its
    stop and comes back within the step), the state moves to that moment (on the step's
    continuous extension), the impact is resolved, and the rest of the step integrated from
    there, the stops that no longer push letting go at its first stage; if a locked joint's stop
    stops pushing inside the step (its force changes sign between the first and last stage), the
    step is cut there and the joint freed; at a kink of the controller's right-hand side the step
    is integrated afresh up to it. All keep the error of the events at the order of the
    integrator's, not of the step."""
    h_left = h
    events = 0
    release = 1
    while True:
        if not _rk4(P, kind, row, steps_per_cmd, t, step, h_left, q, qd, z, e, lock, release, S, Wk, M, SS):
            return t + h_left
        s_hit = 2.0
        s_rel = 2.0
        if stops:
            s_hit = _first_crossing(P, q, S, h_left, lock)
            s_rel = _first_release(S, lock)
        s_kink = dispatch.first_event(kind, row, z, S[R_Z1], S[R_K1Z : R_K1Z + 4], t, h_left, 1e-9 / h_left)
        s_clip = _first_clip(P, kind, row, steps_per_cmd, t, step, z, S, h_left, 1e-9 / h_left, q.shape[0] - 3)
        if s_clip < s_kink:
            s_kink = s_clip
        if compliant:
            s_comp = _first_compliant(P, q, qd, S, h_left, 1e-9 / h_left)
            if s_comp < s_kink:
                s_kink = s_comp
        if s_kink < s_hit and s_kink < s_rel and s_kink <= 1.0 and events < max_events:
            # RK4 across a kink (of the controller's right-hand side, or the clip of a command) is
            # only second order: integrate up to it afresh, go on from it
            h1 = s_kink * h_left
            if not _rk4(P, kind, row, steps_per_cmd, t, step, h1, q, qd, z, e, lock, release, S, Wk, M, SS):
                return t + h1
            _take_tried(S, q, qd, z, e)
            release = 1
        elif s_rel < s_hit and s_rel <= 1.0 and events < max_events:
            # a stop lets go inside the step: move to that moment, free the joint
            h1 = s_rel * h_left
            _advance_dense(kind, row, S, q, qd, z, e, h_left, s_rel)
            lock[int(S[R_PHI, 1])] = 0.0
            release = 1
        elif s_hit <= 1.0 and events < max_events:
            # a free joint reaches its stop: move to that moment, resolve the impact
            h1 = s_hit * h_left
            _advance_dense(kind, row, S, q, qd, z, e, h_left, s_hit)
            _impact(P, q, qd, int(S[R_PHI, 0]), lock, Wk, M, SS)
            # the rest of the step starts with the acceleration-level problem (stage 1 of the
            # next try): a joint the stop no longer pushes leaves at once, also after an impact
            # at the very start of the sub-step
            release = 1
        else:
            _take_tried(S, q, qd, z, e)
            if s_hit <= 1.0:
                _project_overshoots(P, q, qd, lock, Wk, M, SS)
            return -1.0
        events += 1
        t += h1
        h_left -= h1
        if h_left <= 1e-12 * h:
            return -1.0


@jit(inline=True)
def _step(P, kind, row, steps_per_cmd, dt, step, max_events, stops, compliant, n_sub, n_ctl, q, qd, z, e, lock, S, Wk, M, SS):  # pragma: no cover
    """One physics step of ``dt`` from step ``step``; returns the time of divergence, or −1.
    The step is taken as ``n_ctl`` equal parts (:func:`controller_substeps`), or ``n_sub`` while
    a compliant stop is within reach if more (:func:`compliant_substeps`). After each part the
    joints on their stops lose their round-off drift (:func:`_hold_locked`), so a step of dt in
    two parts is the same arithmetic as two steps of dt/2."""
    t = step * dt
    parts = n_ctl
    if n_sub > parts and _near_compliant(P, q, qd, dt):
        parts = n_sub
    if parts > 1:
        h = dt / parts
        for j in range(parts):
            t_div = _substep(P, kind, row, steps_per_cmd, t + j * h, h, step, max_events, stops, compliant, q, qd, z, e,
                             lock, S, Wk, M, SS)
            if t_div >= 0.0:
                return t_div
            if stops:
                _hold_locked(P, q, qd, lock)
        return -1.0
    t_div = _substep(P, kind, row, steps_per_cmd, t, dt, step, max_events, stops, compliant, q, qd, z, e, lock, S, Wk, M, SS)
    if t_div < 0.0 and stops:
        _hold_locked(P, q, qd, lock)
    return t_div


@jit(inline=True)
def _near_compliant(P, q, qd, dt):  # pragma: no cover - compiled
    """Whether some compliant stop is, or may be reached, within a step of ``dt``."""
    for k in range(q.shape[0] - 3):
        if P[F_KS, k] <= 0.0:
            continue
        p_ = q[3 + k] - q[2 + k]
        m = 2.0 * dt * abs(qd[3 + k] - qd[2 + k]) + 1e-3
        if p_ > P[F_UP, k] - m or p_ < P[F_LO, k] + m:
            return True
    return False


#: the largest h λ of a compliant stop's own dynamics (its damping rate c g plus its natural
#: frequency √(k g), g = D M⁻¹ Dᵀ of the joint) the step may take inside it: RK4 is accurate there
COMPLIANT_H_LAMBDA = 0.5


@jit()
def compliant_substeps(P, q, qd, dt, S, Wk, M):  # pragma: no cover - compiled
    """Parts a step of ``dt`` is split into while a compliant stop acts. The stop's damper on a
    light joint is stiff: with g = D M⁻¹ Dᵀ of the joint in the free chain (3.3e5–4.2e5 on
    mubot-5), the default stop's rate c g + √(k g) is 1,100–1,360 s⁻¹, h λ ≈ 2.7 at 2 ms (−7 %
    of the speed of a fast gait, docs/physics.md "Time step"); evaluated at the initial pose."""
    n = q.shape[0]
    lam = 0.0
    kinematics(P, q, qd, Wk)
    mass_matrix(P, Wk, M)
    cholesky(M)
    x = S[R_QS, :n]
    for k in range(n - 3):
        if P[F_KS, k] <= 0.0:
            continue
        for i in range(n):
            x[i] = 0.0
        x[2 + k] = -1.0
        x[3 + k] = 1.0
        cholesky_solve(M, x, x)
        g = x[3 + k] - x[2 + k]
        lk = P[F_CS, k] * g + math.sqrt(P[F_KS, k] * g)
        if lk > lam:
            lam = lk
    return max(1, int(math.ceil(dt * lam / COMPLIANT_H_LAMBDA)))


#: the largest h λ of the controller's own fastest mode (:func:`dispatch.fastest_rate`) the step
#: may take: a wave CPG with τ1 = 5 ms and a = 1.36 (λ ≈ 470 s⁻¹) at 2 ms, h λ ≈ 0.94, lands a
#: learned gait in another basin (0.306 m/s against 0.365 at 1 ms, h λ ≈ 0.47)
CONTROLLER_H_LAMBDA = 0.5


@jit()
def parts_for_rate(dt, rate):  # pragma: no cover - compiled
    """Parts a step of ``dt`` (s) is split into so that h λ ≤ CONTROLLER_H_LAMBDA for a mode of
    ``rate`` (1/s); also what the C export steps a network at (``export.c.split_parts``)."""
    return max(1, int(math.ceil(dt * rate / CONTROLLER_H_LAMBDA - 1e-9)))


@jit(inline=True)
def controller_substeps(kind, row, dt):  # pragma: no cover - compiled
    """Parts every step of ``dt`` is split into for the controller's fastest mode (1 for the
    thesis's CPGs at 2 ms: τ1 ≈ 28 ms)."""
    return parts_for_rate(dt, dispatch.fastest_rate(kind, row))


@jit()
def _record(P, kind, row, steps_per_cmd, dt, step, q, qd, z, e, S, rec, b, r):  # pragma: no cover - compiled
    """Record time r of rollout b: the pose and energies, and with full records the rest."""
    n = q.shape[0]
    nj = n - 3
    for i in range(n):
        rec.q[b, r, i] = q[i]
    for k in range(nj):
        rec.energy[b, r, k] = e[k]
    if rec.qd.shape[1] == 0:
        return
    for i in range(n):
        rec.qd[b, r, i] = qd[i]
    for i in range(z.shape[0]):
        rec.z[b, r, i] = z[i]
    V = S[R_V]
    dispatch.command(kind, row, z, step * dt, step, steps_per_cmd, nj, V)
    for k in range(nj):
        rec.command[b, r, k] = V[k]
        vk, I, tau = coil(P, k, q[3 + k] - q[2 + k], qd[3 + k] - qd[2 + k], V[k])
        rec.voltage[b, r, k] = vk
        rec.current[b, r, k] = I
        rec.torque[b, r, k] = tau


@jit(nrt=True)
def _rollout_b(b, models, kind, rows, steps_per_cmd, dt, n_rec, steps_per_rec, st, rec):  # pragma: no cover - compiled
    """Integrate rollout b of the batch in place: ``n_rec`` times ``steps_per_rec`` steps, with a
    record before the first and after each group (records 0..n_rec). ``models[b]`` is its packed
    model table (rollouts may differ in their physics, not in their number of segments)."""
    P = models[b]
    n = st.q.shape[1]
    nz = st.z.shape[1]
    nj = n - 3
    S = np.zeros((NS, max(n, nz, 1)))
    Wk = np.zeros((NW, n))
    M = np.zeros((n, n))
    SS = np.zeros((stop_scratch_rows(nj), n))
    # The state is integrated in private copies: rows of the shared (B, n) arrays sit on the same
    # cache lines, and threads writing them every step would serialise on false sharing.
    q = st.q[b].copy()
    qd = st.qd[b].copy()
    z = st.z[b].copy()
    e = st.energy[b].copy()
    lock = st.lock[b].copy()
    maxphi = st.max_abs_joint_angle[b].copy()
    row = rows[b].copy()
    step = st.step[b]
    stops = False
    compliant = False
    for k in range(nj):
        if P[F_STOPS, k] != 0.0:
            stops = True
        if P[F_KS, k] > 0.0:
            compliant = True
    n_sub = compliant_substeps(P, q, qd, dt, S, Wk, M) if compliant else 1
    n_ctl = controller_substeps(kind, row, dt)
    # each joint's command may enter and leave its clip within a step, and a compliant stop have
    # its entry, exit and the sign changes of its torque
    max_events = MAX_EVENTS_PER_JOINT * nj + dispatch.max_events(kind, row) + 2 * nj + (4 * nj if compliant else 0)
    t_div = st.t_diverged[b] if st.diverged[b] else -1.0  # a rollout diverged in an earlier call stays frozen
    for r in range(n_rec + 1):
        if r > 0 and t_div < 0.0:
            for _ in range(steps_per_rec):
                t_div = _step(P, kind, row, steps_per_cmd, dt, step, max_events, stops, compliant, n_sub, n_ctl, q, qd, z, e, lock, S, Wk, M, SS)
                if t_div >= 0.0:
                    break
                for k in range(nj):
                    p_ = abs(q[3 + k] - q[2 + k])
                    if p_ > maxphi[k]:
                        maxphi[k] = p_
                step += 1
        _record(P, kind, row, steps_per_cmd, dt, step, q, qd, z, e, S, rec, b, r)
    st.q[b] = q
    st.qd[b] = qd
    st.z[b] = z
    st.energy[b] = e
    st.lock[b] = lock
    st.max_abs_joint_angle[b] = maxphi
    st.step[b] = step
    if t_div >= 0.0:
        st.diverged[b] = True
        st.t_diverged[b] = t_div


# nogil: the batch is split over Python threads (mubot.sim.rollout), each running this on its
# share of the rollouts; cheaper to compile than a Numba parallel loop, and the thread count is
# the caller's choice per call.
@jit(nrt=True, nogil=True)
def rollout_batch(models, kind, rows, steps_per_cmd, dt, n_rec, steps_per_rec, st, rec):  # pragma: no cover - compiled
    """Integrate every rollout of the batch in place (arguments: see rollout.advance)."""
    for b in range(rows.shape[0]):
        _rollout_b(b, models, kind, rows, steps_per_cmd, dt, n_rec, steps_per_rec, st, rec)
