"""Issue 25 part 2's lane probe: ``python benchmarks/lanes_probe.py`` (CPU time of this process,
best of 5; needs gcc for the C rows).

The right-hand side's hottest part (mubot-5's mass matrix, its Cholesky factor and the solve;
about 35 % of a thesis-trial1 step, docs/results.md) for L rollouts at once, ns per rollout:
the scalar Numba kernels called once per rollout; the same in Numba over a lane-minor layout
(arrays (..., L), branch-free inner loops over the lanes, L a compile-time constant); and in C
(gcc -O3 -march=native), scalar and with 4 lanes as GCC vector types (AVX2). Each lane result
is compared with the scalar one (largest relative difference).
"""

import ctypes
import math
import subprocess
import tempfile
import time
from pathlib import Path

import numba as nb
import numpy as np

from mubot.numerics import cholesky, cholesky_solve, FASTMATH
from mubot.physics.kernel import (kinematics, mass_matrix, scratch, F_MASS, F_MVV, F_MVW, F_MWW, F_L,
                                  W_C, W_S, W_T, W_C2, W_S2, W_A1, W_A2, W_A3, NW, W_Q)
from mubot.physics.model import build_model
from mubot.robot import load_robot

kw = dict(error_model="numpy", fastmath=FASTMATH, _nrt=False)

def make(L):
    @nb.njit(**kw)
    def mm_lanes(P, W, M, T):
        N = M.shape[0] - 2
        tt = T[0]; cc = T[1]; ss = T[2]; a1 = T[3]; a2 = T[4]; a3 = T[5]
        for l in range(L):
            tt[l] = 0.0; cc[l] = 0.0; ss[l] = 0.0; a1[l] = 0.0; a2[l] = 0.0; a3[l] = 0.0
        for k in range(N - 1, -1, -1):
            m = P[F_MASS, k]; v = P[F_MVV, k]
            for l in range(L):
                W[W_T, k, l] = tt[l]; W[W_C2, k, l] = cc[l]; W[W_S2, k, l] = ss[l]
                W[W_A1, k, l] = a1[l]; W[W_A2, k, l] = a2[l]; W[W_A3, k, l] = a3[l]
                ck = W[W_C, k, l]; sk = W[W_S, k, l]
                tt[l] += m + v
                cc[l] += (v - m) * (ck * ck - sk * sk)
                ss[l] += (v - m) * 2.0 * sk * ck
                a1[l] += (m - v) * sk * ck
                a2[l] += m * ck * ck + v * sk * sk
                a3[l] += m * sk * sk + v * ck * ck
        for l in range(L):
            M[0, 0, l] = a2[l]; M[0, 1, l] = a1[l]; M[1, 1, l] = a3[l]
        for j in range(N):
            lj = P[F_L, j]; mvw = P[F_MVW, j]
            for l in range(L):
                cj = W[W_C, j, l]; sj = W[W_S, j, l]
                M[0, 2 + j, l] = -lj * (W[W_A1, j, l] * cj - W[W_A2, j, l] * sj) - mvw * sj
                M[1, 2 + j, l] = -lj * (W[W_A3, j, l] * cj - W[W_A1, j, l] * sj) + mvw * cj
            for k in range(j, N):
                lk = P[F_L, k]
                extra = P[F_MWW, j] if k == j else 0.0
                mk = P[F_MVW, k] * lj if k > j else 0.0
                for l in range(L):
                    cj = W[W_C, j, l]; sj = W[W_S, j, l]; ck = W[W_C, k, l]; sk = W[W_S, k, l]
                    cm = cj * ck + sj * sk
                    cp = cj * ck - sj * sk
                    sp = sj * ck + cj * sk
                    val = 0.5 * lj * lk * (cm * W[W_T, k, l] + cp * W[W_C2, k, l] + sp * W[W_S2, k, l])
                    M[2 + j, 2 + k, l] = val - mk * cm + extra

    @nb.njit(**kw)
    def chol_lanes(M, T):
        n = M.shape[0]
        acc = T[6]; inv = T[7]
        for j in range(n):
            for l in range(L):
                acc[l] = M[j, j, l]
            for k in range(j):
                for l in range(L):
                    acc[l] -= M[j, k, l] * M[j, k, l]
            for l in range(L):
                inv[l] = 1.0 / math.sqrt(acc[l])
                M[j, j, l] = inv[l]
            for i in range(j + 1, n):
                for l in range(L):
                    acc[l] = M[j, i, l]
                for k in range(j):
                    for l in range(L):
                        acc[l] -= M[i, k, l] * M[j, k, l]
                for l in range(L):
                    M[i, j, l] = acc[l] * inv[l]

    @nb.njit(**kw)
    def solve_lanes(M, b, x, T):
        n = M.shape[0]
        acc = T[6]
        for i in range(n):
            for l in range(L):
                acc[l] = b[i, l]
            for k in range(i):
                for l in range(L):
                    acc[l] -= M[i, k, l] * x[k, l]
            for l in range(L):
                x[i, l] = acc[l] * M[i, i, l]
        for i in range(n - 1, -1, -1):
            for l in range(L):
                acc[l] = x[i, l]
            for k in range(i + 1, n):
                for l in range(L):
                    acc[l] -= M[k, i, l] * x[k, l]
            for l in range(L):
                x[i, l] = acc[l] * M[i, i, l]

    @nb.njit(**kw)
    def loop_lanes(reps, P, W, M, b, x, T):
        s = 0.0
        for r in range(reps):
            W[W_C, 0, 0] += 1e-15
            mm_lanes(P, W, M, T); chol_lanes(M, T); solve_lanes(M, b, x, T)
            s += x[0, 0]
        return s
    return loop_lanes

@nb.njit(**kw)
def loop_scalar(reps, P, Ws, Ms, bs, xs):
    s = 0.0
    L = Ws.shape[0]
    for r in range(reps):
        Ws[0, W_C, 0] += 1e-15
        for l in range(L):
            mass_matrix(P, Ws[l], Ms[l]); cholesky(Ms[l]); cholesky_solve(Ms[l], bs[l], xs[l])
        s += xs[0, 0]
    return s

def main() -> None:
    P = np.ascontiguousarray(build_model(load_robot("mubot-5")).packed())
    N = P.shape[1]; n = N + 2
    rng = np.random.default_rng(0)
    for L in (4, 8):
        Ws = np.zeros((L, NW, N)); Ms = np.zeros((L, n, n)); bs = rng.standard_normal((L, n)); xs = np.zeros((L, n))
        for l in range(L):
            q = np.concatenate([[0.0, 0.0], 0.3 * rng.standard_normal(N)]); qd = rng.standard_normal(n)
            kinematics(P, q, qd, Ws[l])
        WL = np.ascontiguousarray(np.moveaxis(Ws, 0, -1)); ML = np.zeros((n, n, L)); bL = np.ascontiguousarray(bs.T); xL = np.zeros((n, L)); TL = np.zeros((8, L))
        lanes = make(L)
        loop_scalar(1, P, Ws, Ms, bs, xs); lanes(1, P, WL, ML, bL, xL, TL)
        Ws[0, W_C, 0] -= 1e-15; WL[W_C, 0, 0] -= 1e-15
        loop_scalar(1, P, Ws, Ms, bs, xs); lanes(1, P, WL, ML, bL, xL, TL)
        rel = np.max(np.abs(xL.T - xs) / np.maximum(np.abs(xs), 1e-300))
        reps = 200_000
        best = {}
        for _ in range(5):
            for name, f, args in (("scalar", loop_scalar, (P, Ws, Ms, bs, xs)), ("lanes", lanes, (P, WL, ML, bL, xL, TL))):
                t0 = time.process_time(); f(reps, *args); dt = time.process_time() - t0
                best[name] = min(best.get(name, 1e9), dt / reps / L * 1e9)
        print(f"L={L}: scalar {best['scalar']:.0f} ns/rollout, lanes {best['lanes']:.0f} ns/rollout, "
              f"gain {best['scalar']/best['lanes']:.2f}x, max rel diff {rel:.1e}", flush=True)


C_SOURCE = r"""
/* mass matrix + Cholesky + solve of mubot-5 (n = 7), scalar per rollout vs 4 lanes (GCC vectors). */
#include <math.h>
#include <string.h>
#define NSEG 5
#define NN (NSEG + 2)
typedef double v4 __attribute__((vector_size(32)));
/* P rows: mass, mvv, mvw, mww, L ; cs: cos/sin per segment */
static void mm_s(const double *m, const double *mv, const double *mvw, const double *mww, const double *len,
                 const double *c, const double *s, double M[NN][NN]) {
    double T[NSEG], C2[NSEG], S2[NSEG], A1[NSEG], A2[NSEG], A3[NSEG];
    double tt = 0, cc = 0, ss = 0, a1 = 0, a2 = 0, a3 = 0;
    for (int k = NSEG - 1; k >= 0; k--) {
        T[k] = tt; C2[k] = cc; S2[k] = ss; A1[k] = a1; A2[k] = a2; A3[k] = a3;
        double mk = m[k], v = mv[k], ck = c[k], sk = s[k];
        tt += mk + v; cc += (v - mk) * (ck * ck - sk * sk); ss += (v - mk) * 2.0 * sk * ck;
        a1 += (mk - v) * sk * ck; a2 += mk * ck * ck + v * sk * sk; a3 += mk * sk * sk + v * ck * ck;
    }
    M[0][0] = a2; M[0][1] = a1; M[1][1] = a3;
    for (int j = 0; j < NSEG; j++) {
        double cj = c[j], sj = s[j], lj = len[j];
        M[0][2 + j] = -lj * (A1[j] * cj - A2[j] * sj) - mvw[j] * sj;
        M[1][2 + j] = -lj * (A3[j] * cj - A1[j] * sj) + mvw[j] * cj;
        for (int k = j; k < NSEG; k++) {
            double ck = c[k], sk = s[k], cm = cj * ck + sj * sk, cp = cj * ck - sj * sk, sp = sj * ck + cj * sk;
            double val = 0.5 * lj * len[k] * (cm * T[k] + cp * C2[k] + sp * S2[k]);
            if (k > j) val -= mvw[k] * lj * cm; else val += mww[j];
            M[2 + j][2 + k] = val;
        }
    }
}
static void chol_solve_s(double M[NN][NN], const double *b, double *x) {
    for (int j = 0; j < NN; j++) {
        double acc = M[j][j];
        for (int k = 0; k < j; k++) acc -= M[j][k] * M[j][k];
        double inv = 1.0 / sqrt(acc); M[j][j] = inv;
        for (int i = j + 1; i < NN; i++) { acc = M[j][i]; for (int k = 0; k < j; k++) acc -= M[i][k] * M[j][k]; M[i][j] = acc * inv; }
    }
    for (int i = 0; i < NN; i++) { double acc = b[i]; for (int k = 0; k < i; k++) acc -= M[i][k] * x[k]; x[i] = acc * M[i][i]; }
    for (int i = NN - 1; i >= 0; i--) { double acc = x[i]; for (int k = i + 1; k < NN; k++) acc -= M[k][i] * x[k]; x[i] = acc * M[i][i]; }
}
static void mm_v(const double *m, const double *mv, const double *mvw, const double *mww, const double *len,
                 const v4 *c, const v4 *s, v4 M[NN][NN]) {
    v4 T[NSEG], C2[NSEG], S2[NSEG], A1[NSEG], A2[NSEG], A3[NSEG];
    v4 tt = {0}, cc = {0}, ss = {0}, a1 = {0}, a2 = {0}, a3 = {0};
    for (int k = NSEG - 1; k >= 0; k--) {
        T[k] = tt; C2[k] = cc; S2[k] = ss; A1[k] = a1; A2[k] = a2; A3[k] = a3;
        double mk = m[k], v = mv[k]; v4 ck = c[k], sk = s[k];
        tt += mk + v; cc += (v - mk) * (ck * ck - sk * sk); ss += (v - mk) * 2.0 * sk * ck;
        a1 += (mk - v) * sk * ck; a2 += mk * ck * ck + v * sk * sk; a3 += mk * sk * sk + v * ck * ck;
    }
    M[0][0] = a2; M[0][1] = a1; M[1][1] = a3;
    for (int j = 0; j < NSEG; j++) {
        v4 cj = c[j], sj = s[j]; double lj = len[j];
        M[0][2 + j] = -lj * (A1[j] * cj - A2[j] * sj) - mvw[j] * sj;
        M[1][2 + j] = -lj * (A3[j] * cj - A1[j] * sj) + mvw[j] * cj;
        for (int k = j; k < NSEG; k++) {
            v4 ck = c[k], sk = s[k], cm = cj * ck + sj * sk, cp = cj * ck - sj * sk, sp = sj * ck + cj * sk;
            v4 val = 0.5 * lj * len[k] * (cm * T[k] + cp * C2[k] + sp * S2[k]);
            if (k > j) val -= mvw[k] * lj * cm; else val += mww[j];
            M[2 + j][2 + k] = val;
        }
    }
}
static void chol_solve_v(v4 M[NN][NN], const v4 *b, v4 *x) {
    for (int j = 0; j < NN; j++) {
        v4 acc = M[j][j];
        for (int k = 0; k < j; k++) acc -= M[j][k] * M[j][k];
        v4 inv = 1.0 / __builtin_ia32_sqrtpd256(acc); M[j][j] = inv;
        for (int i = j + 1; i < NN; i++) { acc = M[j][i]; for (int k = 0; k < j; k++) acc -= M[i][k] * M[j][k]; M[i][j] = acc * inv; }
    }
    for (int i = 0; i < NN; i++) { v4 acc = b[i]; for (int k = 0; k < i; k++) acc -= M[i][k] * x[k]; x[i] = acc * M[i][i]; }
    for (int i = NN - 1; i >= 0; i--) { v4 acc = x[i]; for (int k = i + 1; k < NN; k++) acc -= M[k][i] * x[k]; x[i] = acc * M[i][i]; }
}
/* P: (5 rows x NSEG) mass, mvv, mvw, mww, L; c, s: (4, NSEG); b: (4, NN); out x: (4, NN) */
double run_scalar(long reps, const double *P, double *c, const double *s, const double *b, double *x) {
    double M[NN][NN], acc = 0;
    for (long r = 0; r < reps; r++) {
        c[0] += 1e-15;
        for (int l = 0; l < 4; l++) { mm_s(P, P + NSEG, P + 2 * NSEG, P + 3 * NSEG, P + 4 * NSEG, c + l * NSEG, s + l * NSEG, M);
                                      chol_solve_s(M, b + l * NN, x + l * NN); }
        acc += x[0];
    }
    return acc;
}
double run_lanes(long reps, const double *P, double *c, const double *s, const double *b, double *x) {
    v4 M[NN][NN], cv[NSEG], sv[NSEG], bv[NN], xv[NN]; double acc = 0;
    for (long r = 0; r < reps; r++) {
        c[0] += 1e-15;
        for (int k = 0; k < NSEG; k++) for (int l = 0; l < 4; l++) { cv[k][l] = c[l * NSEG + k]; sv[k][l] = s[l * NSEG + k]; }
        for (int i = 0; i < NN; i++) for (int l = 0; l < 4; l++) bv[i][l] = b[l * NN + i];
        mm_v(P, P + NSEG, P + 2 * NSEG, P + 3 * NSEG, P + 4 * NSEG, cv, sv, M);
        chol_solve_v(M, bv, xv);
        for (int i = 0; i < NN; i++) for (int l = 0; l < 4; l++) x[l * NN + i] = xv[i][l];
        acc += x[0];
    }
    return acc;
}
"""


def c_rows() -> None:
    tmp = Path(tempfile.mkdtemp())
    (tmp / "lanes.c").write_text(C_SOURCE)
    subprocess.run(["gcc", "-O3", "-march=native", "-ffp-contract=fast", "-shared", "-fPIC", "-o", str(tmp / "lanes.so"),
                    str(tmp / "lanes.c")], check=True)
    lib = ctypes.CDLL(str(tmp / "lanes.so"))
    for f in (lib.run_scalar, lib.run_lanes):
        f.restype = ctypes.c_double
        f.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 5
    P = np.ascontiguousarray(build_model(load_robot("mubot-5")).packed())
    N = P.shape[1]
    n = N + 2
    PP = np.ascontiguousarray(np.stack([P[F_MASS], P[F_MVV], P[F_MVW], P[F_MWW], P[F_L]]))
    rng = np.random.default_rng(0)
    c, s, b = np.zeros((4, N)), np.zeros((4, N)), rng.standard_normal((4, n))
    for lane in range(4):
        W = np.zeros((NW, N))
        kinematics(P, np.concatenate([[0, 0], 0.3 * rng.standard_normal(N)]), rng.standard_normal(n), W)
        c[lane], s[lane] = W[W_C, :N], W[W_S, :N]
    xs, xl = np.zeros((4, n)), np.zeros((4, n))
    args = lambda x: [a.ctypes.data for a in (PP, c, s, b, x)]  # noqa: E731
    lib.run_scalar(1, *args(xs))
    c[0, 0] -= 1e-15
    lib.run_lanes(1, *args(xl))
    c[0, 0] -= 1e-15
    rel = np.max(np.abs(xl - xs) / np.abs(xs))
    reps, best = 300_000, {}
    for _ in range(5):
        for name, f, x in (("scalar", lib.run_scalar, xs), ("lanes", lib.run_lanes, xl)):
            t0 = time.process_time()
            f(reps, *args(x))
            best[name] = min(best.get(name, 1e9), (time.process_time() - t0) / reps / 4 * 1e9)
    print(f"C, L=4: scalar {best['scalar']:.0f} ns/rollout, lanes {best['lanes']:.0f} ns/rollout, "
          f"gain {best['scalar'] / best['lanes']:.2f}x, max rel diff {rel:.1e}")


if __name__ == "__main__":
    main()
    c_rows()
