"""Event-driven reference integrator for the mubot chain with hard inelastic joint stops.

Self-contained: it uses only NumPy, SciPy and the readable NumPy equations of motion
(:mod:`mubot.physics.dynamics` on a :class:`~mubot.physics.model.Model`); none of mubot's
compiled kernels, and none of its event handling: the tests and the convergence benchmark hold
the time loop against it. One 11 s rollout takes minutes. The method:

* Between events the ODE is smooth and is integrated by SciPy's DOP853 (order 8, dense output
  of order 7) at a tight tolerance (rtol 1e-12, atol 1e-14, max_step 0.5 ms by default), one
  step at a time, so that every event is searched for on each step's dense output.
* Contact modes. Each joint is free or locked on its upper / lower stop (side ±1). A locked joint
  is held by a constraint torque λ_k: the equations are augmented with D_L q̈ = 0 (D_k = ∂φ_k/∂q,
  constant) and the KKT system [[M, −D_Lᵀ], [D_L, 0]] [q̈, λ] = [Q, 0] is solved with the NumPy
  mass matrix. μ_k = −side_k λ_k ≥ 0 while the stop pushes.
* Events (all located to ~1e-14 s by Brent's method on the dense output):
    impact    a free joint reaches a stop: the sign change of side·(φ_k − limit) between samples
              of the step (17 per step by default), or a graze: a local maximum of side·(φ_k − limit) found
              as a sign change of φ̇_k on the samples, at which the joint is past its limit;
    release   a locked joint's μ_k changes sign (checked at the step's midpoint and end);
    kink      a CPG neuron's x_i changes sign (y = max(0, x)), or an output O y crosses the
              actuator clip ±V_max (both are kinks of the right-hand side).
* Impact: an inelastic impulse q̇⁺ = q̇⁻ + M⁻¹ D_Cᵀ Λ over the candidate set C (joints already
  locked, the one arriving, and any free joint within 1e-12 rad of a stop at that moment), the linear complementarity problem (μ = −side Λ ≥ 0, separation
  rate b = −side φ̇⁺ ≥ 0, μ b = 0) solved exactly by enumerating the active sets (≤ 2^8).
* After every event the mode is decided by the acceleration-level LCP over the joints at a stop
  (within 1e-9 rad) with zero relative rate (|φ̇| < 1e-7 rad/s) (a stop only pushes; a joint it
  does not push may leave but not enter); at a release the releasing joint is left out of it.
  Both LCPs accept violations up to 1e-10 of their largest entry and, in degenerate ties, keep
  the largest active set (the joint stays on its stop).
* Known limits: a graze shorter than 1/16 of a DOP853 step whose φ̇ does not change sign
  between two samples, and a stop force that dips below zero and recovers between the midpoint
  and the end of a step, are not seen (both would need features far below the step size).
* Controller: a callable V(t) (e.g. a sine), or a Matsuoka CPG given as plain arrays
  (τ1 ẋ = −x − C y + s + F φ − b x', τ2 ẋ' = −x' + y, V = O y, y = max(0, x)) integrated with
  the body.

Usage::

    ref = Reference(build_model(load_robot("mubot-5")), voltage=sine_voltage(10, 3, 0.8, 4))
    out = ref.run(t_out=np.arange(0, 11.0001, 0.004))   # out.q, out.qd (T, N+2), out.z
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq

from . import dynamics as D

__all__ = ["Reference", "RefResult", "CPGArrays", "sine_voltage"]


def sine_voltage(amplitude: float, frequency: float, phase_lag: float, n_joints: int) -> Callable[[float], np.ndarray]:
    """V_k(t) = A sin(2π f t − k Δφ), k = 0 at the head (mubot's ``sine``)."""
    k = np.arange(n_joints)

    def V(t: float) -> np.ndarray:
        return amplitude * np.sin(2.0 * np.pi * frequency * t - k * phase_lag)

    return V


@dataclass
class CPGArrays:
    """A Matsuoka network as plain arrays (n neurons, n_j joints)."""

    tau1: np.ndarray  # (n,)
    tau2: np.ndarray  # (n,)
    b: np.ndarray  # (n,)
    s: np.ndarray  # (n,)
    C: np.ndarray  # (n, n) inhibition
    F: np.ndarray  # (n, n_j) joint-angle feedback
    O: np.ndarray  # (n_j, n) output gains (V)
    z0: np.ndarray  # (2n,) = (x, x')

    @property
    def n(self) -> int:
        return self.tau1.shape[0]


@dataclass
class RefResult:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    z: np.ndarray
    events: list = field(default_factory=list)  # (t, kind, joint/neuron)
    n_steps: int = 0
    n_rhs: int = 0


class Reference:
    """Event-driven integrator (see the module docstring)."""

    def __init__(self, p, voltage: Callable[[float], np.ndarray] | None = None, cpg: CPGArrays | None = None,
                 rtol: float = 1e-12, atol: float = 1e-14, max_step: float = 5e-4, stops: bool | None = None,
                 samples: int = 16):
        if (voltage is None) == (cpg is None):
            raise ValueError("give exactly one of voltage=, cpg=")
        self.p = p
        self.voltage = voltage
        self.cpg = cpg
        self.rtol, self.atol, self.max_step = rtol, atol, max_step
        self.stops = bool(np.any(np.asarray(p.stops) > 0)) if stops is None else stops
        self.samples = samples
        self.n = p.length.shape[0] + 2
        self.nj = self.n - 3
        self.nz = 0 if cpg is None else 2 * cpg.n
        Dm = np.zeros((self.nj, self.n))
        for k in range(self.nj):
            Dm[k, 2 + k] = -1.0
            Dm[k, 3 + k] = 1.0
        self.D = Dm
        self.lim = np.stack([p.lower, p.upper], axis=1)  # (nj, 2)
        self.n_rhs = 0
        self._memo_key = None
        self._memo_val = None

    # ------------------------------------------------------------------ right-hand side
    def _volts(self, t: float, z: np.ndarray) -> np.ndarray:
        if self.cpg is None:
            return np.asarray(self.voltage(t), dtype=float)
        x = z[: self.cpg.n]
        return self.cpg.O @ np.maximum(x, 0.0)

    def _split(self, y):
        n = self.n
        return y[:n], y[n : 2 * n], y[2 * n :]

    def _dynamics(self, t: float, y: np.ndarray, side: np.ndarray):
        """(ẏ, λ (nj,)) for the mode ``side``; λ_k = 0 on free joints."""
        key = (t, y.tobytes(), side.tobytes())
        if key == self._memo_key:
            return self._memo_val
        self.n_rhs += 1
        q, qd, z = self._split(y)
        V = self._volts(t, z)
        qdd_f, _ = D.accelerations(self.p, q, qd, V)
        lam = np.zeros(self.nj)
        L = np.nonzero(side)[0]
        if L.size:
            M = D.mass_matrix(self.p, q)
            DL = self.D[L]
            na = L.size
            K = np.zeros((self.n + na, self.n + na))
            K[: self.n, : self.n] = M
            K[: self.n, self.n :] = -DL.T
            K[self.n :, : self.n] = DL
            rhs = np.concatenate([M @ qdd_f, np.zeros(na)])
            sol = np.linalg.solve(K, rhs)
            qdd = sol[: self.n]
            lam[L] = sol[self.n :]
        else:
            qdd = qdd_f
        parts = [qd, qdd]
        if self.cpg is not None:
            c = self.cpg
            nn = c.n
            x, xa = z[:nn], z[nn:]
            yv = np.maximum(x, 0.0)
            phi = q[3:] - q[2:-1]
            xd = (-x - c.C @ yv + c.s + c.F @ phi - c.b * xa) / c.tau1
            xad = (yv - xa) / c.tau2
            parts += [xd, xad]
        out = (np.concatenate(parts), lam)
        self._memo_key, self._memo_val = key, out
        return out

    def mu(self, t, y, side):
        """Push of each locked joint's stop (≥ 0 while it pushes), 0 on free joints."""
        _, lam = self._dynamics(t, y, side)
        return -side * lam

    # ------------------------------------------------------------------ complementarity
    @staticmethod
    def _lcp(G: np.ndarray, a: np.ndarray, sg: np.ndarray):
        """Unilateral contacts on candidates C (all given): find the active set A ⊆ C and λ_A
        with G_AA λ_A = −a_A, μ = −sg λ ≥ 0 on A, b = −sg (a + G λ) ≥ 0 off A. Exact, by
        enumeration (largest sets first: in degenerate ties a joint stays on its stop). μ is
        compared as the rate it removes, μ_k G_kk, in the units of a and b.
        Returns (active mask, λ over C)."""
        m = a.shape[0]
        scale = max(1e-300, float(np.abs(a).max()) if m else 1.0)
        tol = 1e-10 * scale
        best = None
        for size in range(m, -1, -1):
            for A in itertools.combinations(range(m), size):
                A = list(A)
                lam = np.zeros(m)
                if A:
                    lam[A] = np.linalg.solve(G[np.ix_(A, A)], -a[A])
                mu = -sg * lam * np.diag(G)
                b = -sg * (a + G @ lam)
                mask = np.zeros(m, bool)
                mask[A] = True
                viol = max(float(np.max(-mu[mask], initial=-np.inf)), float(np.max(-b[~mask], initial=-np.inf)))
                if viol <= tol:
                    return mask, lam
                if best is None or viol < best[0]:
                    best = (viol, mask, lam)
        return best[1], best[2]  # pragma: no cover - a P-matrix LCP always has a solution

    def _gram(self, q: np.ndarray, C: np.ndarray):
        M = D.mass_matrix(self.p, q)
        DC = self.D[C]
        X = np.linalg.solve(M, DC.T)  # M⁻¹ D_Cᵀ
        return DC @ X, X

    def _impulse(self, q, qd, side, C):
        """Inelastic impact over candidates C (indices, side already set for them)."""
        G, X = self._gram(q, C)
        v = self.D[C] @ qd
        mask, lam = self._lcp(G, v, side[C])
        qd = qd + X @ lam
        return qd, mask

    def _decide_mode(self, t, q, qd, z, side, exclude: int = -1):
        """Acceleration-level LCP over the joints at a stop with (near) zero rate (but
        ``exclude``, a joint whose stop has just let go)."""
        phi = self.D @ q
        phid = self.D @ qd
        cand = []
        sg_c = []
        for k in range(self.nj):
            if k == exclude:
                continue
            for j, sgn in ((1, 1.0), (0, -1.0)):
                if abs(phi[k] - self.lim[k, j]) < 1e-9 and abs(phid[k]) < 1e-7:
                    cand.append(k)
                    sg_c.append(sgn)
                    break
        side = np.zeros(self.nj)
        if not cand:
            return side, q, qd
        C = np.array(cand)
        sgc = np.array(sg_c)
        # free accelerations
        y = np.concatenate([q, qd, z])
        ydot, _ = self._dynamics(t, y, side)
        a = self.D[C] @ ydot[self.n : 2 * self.n]
        G, _ = self._gram(q, C)
        mask, _ = self._lcp(G, a, sgc)
        side[C[mask]] = sgc[mask]
        q, qd = self._project(q, qd, side)
        return side, q, qd

    def _project(self, q, qd, side):
        """Locked joints exactly on their stop at zero relative rate (removes round-off)."""
        q = q.copy()
        qd = qd.copy()
        for k in np.nonzero(side)[0]:
            lim = self.lim[k, 1] if side[k] > 0 else self.lim[k, 0]
            d = lim - (q[3 + k] - q[2 + k])
            dv = -(qd[3 + k] - qd[2 + k])
            q[3 + k :] += d
            qd[3 + k :] += dv
        return q, qd

    # ------------------------------------------------------------------ events on one step
    @staticmethod
    def _root(f, a, b):
        return brentq(f, a, b, xtol=1e-15, rtol=1e-15, maxiter=200)

    def _sign_change(self, ts, vals, f, t_skip):
        """First root of f in (ts[0], ts[-1]] where the samples ``vals`` change sign; roots at or
        before ``t_skip`` (the event the segment starts from) are not events."""
        for j in range(1, ts.size):
            fa, fb = vals[j - 1], vals[j]
            if fa == 0.0 or (fa < 0.0) == (fb < 0.0) and fb != 0.0:
                continue
            if fb == 0.0:
                te = ts[j]
            else:
                te = self._root(f, ts[j - 1], ts[j])
            if te > t_skip:
                return te
        return None

    def _find_event(self, t0, t1, dense, side, y1, last):
        """Earliest event in (t0, t1]: (te, kind, index, extra) or None. ``last``: (t, kind,
        index) of the event the segment starts from (not found again)."""
        n, nj = self.n, self.nj
        ts = np.linspace(t0, t1, self.samples + 1)
        Y = dense(ts)  # (ny, S)
        Y[:, -1] = y1
        cands = []
        skip = lambda kind, i: last[0] + 1e-13 * max(1.0, abs(last[0])) if (last[1], last[2]) == (kind, i) else -np.inf  # noqa: E731
        if self.stops:
            phi = self.D @ Y[:n]
            phid = self.D @ Y[n : 2 * n]
            for k in range(nj):
                if side[k] != 0.0:
                    continue
                for j, sg in ((1, 1.0), (0, -1.0)):
                    lim = self.lim[k, j]
                    c = sg * (phi[k] - lim)
                    cd = sg * phid[k]
                    if c.max() < -1e-3:  # far from this stop all step
                        continue
                    f = lambda tt, k=k, lim=lim, sg=sg: sg * (self.D[k] @ dense(tt)[:n] - lim)  # noqa: E731
                    fd = lambda tt, k=k, sg=sg: sg * (self.D[k] @ dense(tt)[n : 2 * n])  # noqa: E731
                    for i in range(1, ts.size):
                        if c[i - 1] < 0.0 <= c[i]:
                            cands.append((self._root(f, ts[i - 1], ts[i]), "impact", k, sg))
                            break
                        if cd[i - 1] > 0.0 >= cd[i] and c[i - 1] < 0.0 and c[i] < 0.0:
                            # a local maximum inside the interval: does it reach the stop? (graze)
                            tm = self._root(fd, ts[i - 1], ts[i]) if cd[i] < 0.0 else ts[i]
                            if f(tm) >= 0.0:
                                cands.append((self._root(f, ts[i - 1], tm), "impact", k, sg))
                                break
                        if i == 1 and c[0] >= 0.0 and c[1] >= 0.0 and cd[1] > 0.0:
                            # on the stop at the start (round-off) and moving into it at the end
                            if cd[0] < 0.0:
                                tm = self._root(fd, ts[0], ts[1])
                                te = self._root(f, tm, ts[1]) if f(tm) < 0.0 else tm
                            else:
                                te = t0
                            cands.append((te, "impact", k, sg))
                            break
            L = np.nonzero(side)[0]
            if L.size:
                tt = None
                for tc in (0.5 * (t0 + t1), t1):
                    mu = self.mu(tc, y1 if tc == t1 else dense(tc), side)
                    if np.any(mu[L] < 0.0):
                        tt = tc
                        break
                if tt is not None:
                    for k in L:
                        g = lambda s_, k=k: self.mu(s_, dense(s_), side)[k]  # noqa: E731
                        ga = g(t0)
                        gb = g(tt)
                        if gb < 0.0 <= ga:
                            cands.append((self._root(g, t0, tt), "release", k, 0.0))
                        elif gb < 0.0:
                            cands.append((t0, "release", k, 0.0))
        if self.cpg is not None:
            nn = self.cpg.n
            X = Y[2 * n : 2 * n + nn]
            for i in range(nn):
                fx = lambda tt, i=i: dense(tt)[2 * n + i]  # noqa: E731
                te = self._sign_change(ts, X[i], fx, skip("kink", i))
                if te is not None:
                    cands.append((te, "kink", i, 0.0))
            # the actuator clip: O y = ±V_max is a kink of the right-hand side too
            Vs = self.cpg.O @ np.maximum(X, 0.0)
            for k in range(nj):
                vm = float(self.p.vmax[k])
                for sgn in (1.0, -1.0):
                    fv = lambda tt, k=k, sgn=sgn, vm=vm: sgn * (self.cpg.O[k] @ np.maximum(dense(tt)[2 * n : 2 * n + nn], 0.0)) - vm  # noqa: E731
                    te = self._sign_change(ts, sgn * Vs[k] - vm, fv, skip("clip", 2 * k + (sgn < 0)))
                    if te is not None:
                        cands.append((te, "clip", 2 * k + (sgn < 0), sgn))
        if not cands:
            return None
        return min(cands, key=lambda c: c[0])

    # ------------------------------------------------------------------ driver
    def run(self, t_out: np.ndarray, q0: np.ndarray | None = None, qd0: np.ndarray | None = None,
            z0: np.ndarray | None = None, max_events: int = 100000, verbose: bool = False) -> RefResult:
        n, nj = self.n, self.nj
        t_out = np.asarray(t_out, dtype=float)
        q = np.zeros(n) if q0 is None else np.array(q0, dtype=float)
        qd = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float)
        z = (np.zeros(0) if self.cpg is None else self.cpg.z0.astype(float)) if z0 is None else np.array(z0, dtype=float)
        T = t_out.size
        out_q = np.full((T, n), np.nan)
        out_qd = np.full((T, n), np.nan)
        out_z = np.full((T, max(self.nz, 0)), np.nan)
        t = float(t_out[0])
        t_end = float(t_out[-1])
        side = np.zeros(nj)
        if self.stops:
            side, q, qd = self._decide_mode(t, q, qd, z, side)
        last = (-np.inf, "", -1)
        io = 0
        while io < T and t_out[io] <= t:
            out_q[io], out_qd[io], out_z[io] = q, qd, z
            io += 1
        events = []
        n_steps = 0
        while t < t_end - 1e-15 and len(events) < max_events:
            y0 = np.concatenate([q, qd, z])
            side_c = side.copy()
            fun = lambda tt, yy: self._dynamics(tt, yy, side_c)[0]  # noqa: E731
            solver = DOP853(fun, t, y0, t_end, rtol=self.rtol, atol=self.atol, max_step=self.max_step)
            hit = None
            while solver.status == "running":
                t0 = solver.t
                msg = solver.step()
                n_steps += 1
                if solver.status == "failed":
                    raise RuntimeError(f"DOP853 failed at t = {t0}: {msg}")
                t1 = solver.t
                dense = solver.dense_output()
                hit = self._find_event(t0, t1, dense, side_c, solver.y.copy(), last)
                te = t1 if hit is None else hit[0]
                while io < T and t_out[io] <= te:
                    yy = solver.y if (hit is None and t_out[io] == t1) else dense(t_out[io])
                    out_q[io], out_qd[io], out_z[io] = yy[:n], yy[n : 2 * n], yy[2 * n :]
                    io += 1
                if hit is not None:
                    ye = dense(te)
                    break
            if hit is None:
                t = solver.t
                break
            te, kind, idx, extra = hit
            q, qd, z = ye[:n].copy(), ye[n : 2 * n].copy(), ye[2 * n :].copy()
            t = te
            events.append((te, kind, int(idx)))
            last = (te, kind, int(idx))
            if verbose:
                print(f"{te:.9f} {kind} {idx} {extra}")
            if kind == "impact":
                # put the joint on its stop; free joints that are on a stop at this moment (just
                # left it, or arriving too) are candidates of the same impulse problem
                side = side.copy()
                side[idx] = extra
                phi = self.D @ q
                for k in range(nj):
                    if side[k] == 0.0:
                        for j, sg in ((1, 1.0), (0, -1.0)):
                            if abs(phi[k] - self.lim[k, j]) < 1e-12:
                                side[k] = sg
                q, _ = self._project(q, qd, side)
                C = np.nonzero(side)[0]
                qd, _ = self._impulse(q, qd, side, C)
                side, q, qd = self._decide_mode(t, q, qd, z, np.zeros(nj))
            elif kind == "release":
                # μ_idx changes sign: it leaves; the others stay unless the problem frees them
                side, q, qd = self._decide_mode(t, q, qd, z, side, exclude=int(idx))
            elif kind == "kink":
                z[idx] = 0.0
            # "clip": nothing to change but to restart the integrator
        if io < T:
            raise RuntimeError(f"stopped at t = {t} before the last output time ({len(events)} events)")
        return RefResult(t_out, out_q, out_qd, out_z, events, n_steps, self.n_rhs)
