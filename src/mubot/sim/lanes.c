/* The lane kernel: the time loop of mubot.sim.kernel for four rollouts at once (SIMD lanes).

   The same equations, in the same order of floating-point operations, as the scalar Numba kernels
   (sim/kernel.py, physics/kernel.py, physics/stops.py, numerics.py, the stateless controller
   kinds): built with -ffp-contract=off as those are compiled without FMA contraction, so each
   lane's numbers equal the scalar kernel's to the bit, whatever rollouts share its group, the
   batch split or the thread count (tests/test_lanes.py).

   A group of four rollouts steps together. The right-hand side (kinematics, mass matrix, fluid
   wrenches, coils, Cholesky factor and solve), sin and cos (numerics.sincos's polynomials: the C
   library's have no vector form with the same rounding) and the joints held on their stops at
   RK4's later stages run on vectors of four doubles (GCC vector types: AVX2 where the CPU has
   it). What is per rollout stays scalar on its lane: the stops' complementarity problem at the
   first stage, the event searches, impacts and the motion to an event on the step's continuous
   extension. The lanes step asynchronously: each pass of the group's RK4 takes every lane's next
   piece of work at its own time and step length (the rest of a step cut by an event, or its next
   step), so a lane with events does not hold the others: per-lane event handling. The step is
   compiled apart for 5 and 9 segments (its loops unrolled), and for any count.

   Not here (the Numba kernel runs them): controllers with a state (matsuoka) and compliant stops
   (their sub-stepping differs per rollout). */

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#ifdef __AVX__
#include <immintrin.h>
#endif

#define NL 4
typedef double v4 __attribute__((vector_size(32), aligned(32)));
typedef long long m4 __attribute__((vector_size(32), aligned(32)));

static inline v4 vsel(m4 c, v4 a, v4 b) { return (v4)(((m4)a & c) | ((m4)b & ~c)); }
static inline v4 vb(double x) { return (v4){x, x, x, x}; }
static inline v4 vabs(v4 x) { return (v4)((m4)x & (m4){INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX}); }
static inline v4 vsqrt(v4 x) {
#ifdef __AVX__
    return (v4)_mm256_sqrt_pd((__m256d)x);
#else
    v4 r;
    for (int l = 0; l < NL; l++) r[l] = sqrt(x[l]);
    return r;
#endif
}

/* (sin x, cos x) in four lanes, numerics.sincos's operations (fdlibm's reduction by π/2 in two
   iterations, its kernels on [−π/4, π/4]): within about 1 ulp, and the Numba kernels' numbers to
   the bit. Past SINCOS_MAX, inf and NaN: the C library's, as there. */
#define SINCOS_MAX 1.0e5
static inline void vsincos(v4 x, v4 *so, v4 *co) {
    const double INVPIO2 = 6.36619772367581382433e-01, PIO2_1 = 1.57079632673412561417e+00,
                 PIO2_2 = 6.07710050630396597660e-11, PIO2_2T = 2.02226624879595063154e-21;
    const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03, S3 = -1.98412698298579493134e-04,
                 S4 = 2.75573137070700676789e-06, S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
    const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03, C3 = 2.48015872894767294178e-05,
                 C4 = -2.75573143513906633035e-07, C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    v4 fn, nq, a = x * INVPIO2 + 0.5;
#ifdef __AVX__
    fn = (v4)_mm256_floor_pd((__m256d)a);
#else
    for (int l = 0; l < NL; l++) fn[l] = floor(a[l]);
#endif
    v4 t = x - fn * PIO2_1;
    v4 w = fn * PIO2_2;
    v4 r = t - w;
    w = fn * PIO2_2T - ((t - r) - w);
    v4 y = r - w;
    v4 yy = (r - y) - w;
    v4 z = y * y, v = z * y;
    v4 p = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    v4 sn = y - ((z * (0.5 * yy - v * p) - yy) - v * S1);
    v4 ww = z * z;
    v4 c = z * (C1 + z * (C2 + z * C3)) + ww * ww * (C4 + z * (C5 + z * C6));
    v4 hz = 0.5 * z, one_hz = 1.0 - hz;
    v4 cs = one_hz + (((1.0 - one_hz) - hz) + (z * c - y * yy));
    v4 f4 = fn * 0.25;
#ifdef __AVX__
    nq = (v4)_mm256_floor_pd((__m256d)f4);
#else
    for (int l = 0; l < NL; l++) nq[l] = floor(f4[l]);
#endif
    nq = fn - 4.0 * nq;
    m4 q1 = nq == 1.0, q2 = nq == 2.0, q3 = nq == 3.0;
    v4 s_ = vsel(q1, cs, vsel(q2, -sn, vsel(q3, -cs, sn)));
    v4 c_ = vsel(q1, -sn, vsel(q2, -cs, vsel(q3, sn, cs)));
    for (int l = 0; l < NL; l++)
        if (!(fabs(x[l]) <= SINCOS_MAX)) {
            s_[l] = sin(x[l]);
            c_[l] = cos(x[l]);
        }
    *so = s_;
    *co = c_;
}

static double sin1(double x) {
    v4 s, c;
    vsincos(vb(x), &s, &c);
    return s[0];
}

/* controller kinds (mubot.sim.controllers) */
#define K_SCHEDULE 0
#define K_SINE 1

/* constants of sim/kernel.py */
#define MAX_RATE 1.0e3
#define CLIP_SAMPLES 8
#define CLIP_NEAR 0.02
#define MAX_EVENTS_PER_JOINT 4
#define STICK_RATE 1.0e-6
#define PEN_TOL 1.0e-12
#define DIP_TOL 1.0e-6

/* rows of the packed model table, in the order the caller passes them (mubot.sim.lanes.FIELDS) */
enum { F_L, F_MASS, F_MVV, F_MVW, F_MWW, F_MA0, F_MAL, F_H0, F_HK, F_KD, F_KF, F_FFWD, F_FBWD, F_LO, F_UP, F_INVR,
       F_K0, F_K2, F_VMAX, F_EMF, F_STOPS, F_RES, F_KJ, F_CJ, F_KS, F_CS, NF };

/* rows of W (physics/kernel.py) */
enum { W_C, W_S, W_U, W_V, W_BU, W_BV, W_FU, W_FV, W_FW, W_Q, W_T, W_C2, W_S2, W_A1, W_A2, W_A3, NW };

/* rows of the stage scratch (sim/kernel.py's S, the rows a stateless controller uses) */
enum { R_QS, R_QDS, R_K1Q, R_K1V = R_K1Q + 4, R_K1E = R_K1V + 4, R_VS1 = R_K1E + 4, R_CUR = R_VS1 + 4, R_MU1, R_MU4,
       R_Q1, R_QD1, R_E1, NS };

/* rows of the joint-stop scratch SS (physics/stops.py) */
enum { SS_LAM, SS_V0, SS_ACT, SS_YSUM, SS_Y0 };

typedef struct {
    int N, n, nj, kind, row_len;
    long spc;
    double dt;
    v4 *P;  /* [NF][N] */
    v4 *W;  /* [NW][n] */
    v4 *M;  /* [n][n] */
    v4 *S;  /* [NS][n] */
    v4 *q, *qd, *e;  /* [n], [n], [nj] */
    v4 *qb, *qdb, *Wb, *Mb;  /* one lane broadcast: impacts */
    v4 *Y, *Lg, *Gg, *yg, *ysum;  /* stops4: [nj][n], [nj][nj], [nj][nj], [nj], [n] */
    double *lock;  /* [NL][nj] */
    double *SS;    /* [NL][(3 nj + 4) n] */
    double *Ms;    /* [n][n]: one lane's factor */
    double *x;     /* [n] */
    double *Vt, *G, *GA, *GB;  /* [nj] */
    const double *row[NL];
    long step[NL];
} Group;

#define PV(g, f, i) ((g)->P[(f) * (g)->N + (i)])
#define WV(W, n, r, i) ((W)[(r) * (n) + (i)])
#define MV(M, n, i, j) ((M)[(i) * (n) + (j)])
#define SV(g, r, i) ((g)->S[(r) * (g)->n + (i)])
#define SSV(SS, n, r, i) ((SS)[(r) * (n) + (i)])

/* ---- the right-hand side, four lanes (physics/kernel.py) ---- */

static inline __attribute__((always_inline)) void kinematics4(const Group *g, const int N, const v4 *q, const v4 *qd, v4 *W) {
    const int n = N + 2;
    v4 pdx = qd[0], pdy = qd[1], bx = vb(0.0), by = vb(0.0);
    for (int i = 0; i < N; i++) vsincos(q[2 + i], &WV(W, n, W_S, i), &WV(W, n, W_C, i)); /* independent: overlapped */
    for (int i = 0; i < N; i++) {
        v4 om = qd[2 + i], ci = WV(W, n, W_C, i), si = WV(W, n, W_S, i);
        v4 ui = ci * pdx + si * pdy;
        v4 vi = -si * pdx + ci * pdy;
        WV(W, n, W_U, i) = ui;
        WV(W, n, W_V, i) = vi;
        WV(W, n, W_BU, i) = om * vi + ci * bx + si * by;
        WV(W, n, W_BV, i) = -om * ui - si * bx + ci * by;
        v4 lw = PV(g, F_L, i) * om;
        pdx += lw * si;
        pdy -= lw * ci;
        bx += lw * om * ci;
        by += lw * om * si;
    }
}

static inline __attribute__((always_inline)) void mass_matrix4(const Group *g, const int N, v4 *W, v4 *M) {
    const int n = N + 2;
    v4 tt = vb(0.0), cc = vb(0.0), ss = vb(0.0), a1 = vb(0.0), a2 = vb(0.0), a3 = vb(0.0);
    for (int k = N - 1; k >= 0; k--) {
        WV(W, n, W_T, k) = tt;
        WV(W, n, W_C2, k) = cc;
        WV(W, n, W_S2, k) = ss;
        WV(W, n, W_A1, k) = a1;
        WV(W, n, W_A2, k) = a2;
        WV(W, n, W_A3, k) = a3;
        v4 m = PV(g, F_MASS, k), v = PV(g, F_MVV, k), ck = WV(W, n, W_C, k), sk = WV(W, n, W_S, k);
        tt += m + v;
        cc += (v - m) * (ck * ck - sk * sk);
        ss += (v - m) * 2.0 * sk * ck;
        a1 += (m - v) * sk * ck;
        a2 += m * ck * ck + v * sk * sk;
        a3 += m * sk * sk + v * ck * ck;
    }
    MV(M, n, 0, 0) = a2;
    MV(M, n, 0, 1) = a1;
    MV(M, n, 1, 1) = a3;
    for (int j = 0; j < N; j++) {
        v4 cj = WV(W, n, W_C, j), sj = WV(W, n, W_S, j), lj = PV(g, F_L, j), mvw = PV(g, F_MVW, j);
        MV(M, n, 0, 2 + j) = -lj * (WV(W, n, W_A1, j) * cj - WV(W, n, W_A2, j) * sj) - mvw * sj;
        MV(M, n, 1, 2 + j) = -lj * (WV(W, n, W_A3, j) * cj - WV(W, n, W_A1, j) * sj) + mvw * cj;
        for (int k = j; k < N; k++) {
            v4 ck = WV(W, n, W_C, k), sk = WV(W, n, W_S, k), lk = PV(g, F_L, k);
            v4 cm = cj * ck + sj * sk;
            v4 cp = cj * ck - sj * sk;
            v4 sp = sj * ck + cj * sk;
            v4 val = 0.5 * lj * lk * (cm * WV(W, n, W_T, k) + cp * WV(W, n, W_C2, k) + sp * WV(W, n, W_S2, k));
            if (k > j)
                val -= PV(g, F_MVW, k) * lj * cm;
            else
                val += PV(g, F_MWW, j);
            MV(M, n, 2 + j, 2 + k) = val;
        }
    }
}

static inline __attribute__((always_inline)) void segment_wrenches4(const Group *g, const int N, const v4 *qd, v4 *W) {
    const int n = N + 2;
    const double third = 1.0 / 3.0;
    for (int i = 0; i < N; i++) {
        v4 ui = WV(W, n, W_U, i), vi = WV(W, n, W_V, i), om = qd[2 + i], li = PV(g, F_L, i);
        v4 m = PV(g, F_MASS, i), mvv = PV(g, F_MVV, i), mvw = PV(g, F_MVW, i);
        v4 pu = m * ui;
        v4 pv = mvv * vi + mvw * om;
        v4 bwu = m * WV(W, n, W_BU, i) - om * pv;
        v4 bwv = mvv * WV(W, n, W_BV, i) + om * pu;
        v4 bww = mvw * WV(W, n, W_BV, i) + ui * pv - vi * pu;
        v4 form = vsel(ui > 0.0, PV(g, F_FFWD, i), PV(g, F_FBWD, i));
        v4 fu = -(PV(g, F_KF, i) + form) * vabs(ui) * ui;
        v4 h0 = PV(g, F_H0, i), hk = PV(g, F_HK, i);
        v4 omsafe = vsel(vabs(om) > 1e-12, om, vb(1e-12));
        v4 ss = vi / omsafe;
        ss = vsel(ss < 0.0, vb(0.0), vsel(ss > li, li, ss));
        v4 c0 = vi * vi * h0;
        v4 c1 = vi * vi * hk - 2.0 * vi * om * h0;
        v4 c2 = om * om * h0 - 2.0 * vi * om * hk;
        v4 c3 = om * om * hk;
        v4 a1 = 0.5 * c1, a2 = third * c2, a3 = 0.25 * c3;
        v4 b0 = 0.5 * c0, b1 = third * c1, b2 = 0.25 * c2, b3 = 0.2 * c3;
        v4 f0s = ss * (c0 + ss * (a1 + ss * (a2 + ss * a3)));
        v4 f0l = li * (c0 + li * (a1 + li * (a2 + li * a3)));
        v4 f1s = ss * ss * (b0 + ss * (b1 + ss * (b2 + ss * b3)));
        v4 f1l = li * li * (b0 + li * (b1 + li * (b2 + li * b3)));
        v4 wl = vi - om * li;
        v4 sg0 = vsel(vi > 0.0, vb(1.0), vsel(vi < 0.0, vb(-1.0), vb(0.0)));
        v4 sgl = vsel(wl > 0.0, vb(1.0), vsel(wl < 0.0, vb(-1.0), vb(0.0)));
        v4 i0 = sg0 * f0s + sgl * (f0l - f0s);
        v4 i1 = sg0 * f1s + sgl * (f1l - f1s);
        v4 kd = PV(g, F_KD, i);
        v4 fv = -kd * i0;
        v4 fw = kd * i1;
        v4 mal = PV(g, F_MAL, i), ma0 = PV(g, F_MA0, i);
        fu += 0.5 * mal * wl * wl - 0.5 * ma0 * vi * vi;
        v4 ft = -mal * ui * wl;
        fv += ft + ma0 * ui * vi;
        fw -= li * ft;
        WV(W, n, W_FU, i) = fu - bwu;
        WV(W, n, W_FV, i) = fv - bwv;
        WV(W, n, W_FW, i) = fw - bww;
    }
}

static inline __attribute__((always_inline)) void cholesky4(int n, v4 *M) {
    for (int j = 0; j < n; j++) {
        v4 acc = MV(M, n, j, j);
        for (int k = 0; k < j; k++) acc -= MV(M, n, j, k) * MV(M, n, j, k);
        v4 inv = 1.0 / vsqrt(acc);
        MV(M, n, j, j) = inv;
        for (int i = j + 1; i < n; i++) {
            acc = MV(M, n, j, i);
            for (int k = 0; k < j; k++) acc -= MV(M, n, i, k) * MV(M, n, j, k);
            MV(M, n, i, j) = acc * inv;
        }
    }
}

static inline __attribute__((always_inline)) void cholesky_solve4(int n, const v4 *M, const v4 *b, v4 *x) {
    for (int i = 0; i < n; i++) {
        v4 acc = b[i];
        for (int k = 0; k < i; k++) acc -= MV(M, n, i, k) * x[k];
        x[i] = acc * MV(M, n, i, i);
    }
    for (int i = n - 1; i >= 0; i--) {
        v4 acc = x[i];
        for (int k = i + 1; k < n; k++) acc -= MV(M, n, k, i) * x[k];
        x[i] = acc * MV(M, n, i, i);
    }
}

/* q̈ into qdd and the coil currents into cur (accel); M keeps the Cholesky factor */
static inline __attribute__((always_inline)) void accel4(const Group *g, const int N, const v4 *q, const v4 *qd, const v4 *V, v4 *qdd, v4 *cur) {
    const int n = N + 2;
    v4 *W = g->W, *M = g->M;
    kinematics4(g, N, q, qd, W);
    mass_matrix4(g, N, W, M);
    cholesky4(n, M); /* here: its chain of sqrt and divisions overlaps the fluid wrenches */
    segment_wrenches4(g, N, qd, W);
    v4 fx = vb(0.0), fy = vb(0.0);
    for (int i = N - 1; i >= 0; i--) {
        v4 ci = WV(W, n, W_C, i), si = WV(W, n, W_S, i);
        WV(W, n, W_Q, 2 + i) = -PV(g, F_L, i) * (ci * fy - si * fx) + WV(W, n, W_FW, i);
        fx += ci * WV(W, n, W_FU, i) - si * WV(W, n, W_FV, i);
        fy += si * WV(W, n, W_FU, i) + ci * WV(W, n, W_FV, i);
    }
    WV(W, n, W_Q, 0) = fx;
    WV(W, n, W_Q, 1) = fy;
    for (int k = 0; k < N - 1; k++) {
        v4 phi = q[3 + k] - q[2 + k], phid = qd[3 + k] - qd[2 + k];
        v4 vmax = PV(g, F_VMAX, k), vk = V[k];
        vk = vsel(vk > vmax, vmax, vsel(vk < -vmax, -vmax, vk));
        v4 K = PV(g, F_K0, k) + PV(g, F_K2, k) * phi * phi;
        v4 I = (vk - PV(g, F_EMF, k) * phid * K) * PV(g, F_INVR, k);
        v4 t = K * I;
        cur[k] = I;
        /* passive_torque */
        v4 pt = -PV(g, F_KJ, k) * phi - PV(g, F_CJ, k) * phid;
        v4 ks = PV(g, F_KS, k), up = PV(g, F_UP, k), lo = PV(g, F_LO, k), cs = PV(g, F_CS, k);
        v4 tsu = -ks * (phi - up) - cs * phid;
        v4 tsl = ks * (lo - phi) - cs * phid;
        m4 on = ks > 0.0;
        pt = vsel(on & (phi > up) & (tsu < 0.0), pt + tsu, pt);
        pt = vsel(on & ~(phi > up) & (phi < lo) & (tsl > 0.0), pt + tsl, pt);
        t += pt;
        WV(W, n, W_Q, 3 + k) += t;
        WV(W, n, W_Q, 2 + k) -= t;
    }
    cholesky_solve4(n, M, &WV(W, n, W_Q, 0), qdd);
}

/* ---- joint stops, one lane (physics/stops.py); M: one lane's factor, n × n ---- */

static void cholesky_back(int n, const double *M, double *x) {
    for (int i = n - 1; i >= 0; i--) {
        double acc = x[i];
        for (int k = i + 1; k < n; k++) acc -= M[k * n + i] * x[k];
        x[i] = acc * M[i * n + i];
    }
}

static void solve_locked(double *SS, int n, const double *act, int nj, int A0, int G0) {
    int na = 0;
    for (int k = 0; k < nj; k++) {
        SSV(SS, n, SS_LAM, k) = 0.0;
        if (act[k] != 0.0) na++;
    }
    if (na == 0) return;
    int ia = 0;
    for (int a = 0; a < nj; a++) {
        if (act[a] == 0.0) continue;
        int ib = 0;
        for (int b = 0; b < nj; b++) {
            if (act[b] == 0.0) continue;
            SSV(SS, n, A0 + ia, ib) = SSV(SS, n, G0 + a, b);
            ib++;
        }
        SSV(SS, n, A0 + ia, na) = -(SSV(SS, n, SS_V0, 3 + a) - SSV(SS, n, SS_V0, 2 + a));
        ia++;
    }
    for (int c = 0; c < na; c++) {
        double piv = 1.0 / SSV(SS, n, A0 + c, c);
        for (int r = c + 1; r < na; r++) {
            double f = SSV(SS, n, A0 + r, c) * piv;
            for (int cc = c; cc < na + 1; cc++) SSV(SS, n, A0 + r, cc) -= f * SSV(SS, n, A0 + c, cc);
        }
    }
    for (int c = na - 1; c >= 0; c--) {
        double acc = SSV(SS, n, A0 + c, na);
        for (int cc = c + 1; cc < na; cc++) acc -= SSV(SS, n, A0 + c, cc) * SSV(SS, n, A0 + cc, na);
        SSV(SS, n, A0 + c, na) = acc / SSV(SS, n, A0 + c, c);
    }
    ia = 0;
    for (int k = 0; k < nj; k++)
        if (act[k] != 0.0) {
            SSV(SS, n, SS_LAM, k) = SSV(SS, n, A0 + ia, na);
            ia++;
        }
}

static void add_stop_response(const double *M, const double *act, double *v, double *SS, int n, int nj) {
    double *ys = &SSV(SS, n, SS_YSUM, 0);
    for (int i = 0; i < n; i++) ys[i] = 0.0;
    for (int k = 0; k < nj; k++) {
        if (act[k] == 0.0) continue;
        double lam = SSV(SS, n, SS_LAM, k);
        const double *yk = &SSV(SS, n, SS_Y0 + k, 0);
        for (int i = 2 + k; i < n; i++) ys[i] += lam * yk[i];
    }
    cholesky_back(n, M, ys);
    for (int i = 0; i < n; i++) v[i] += ys[i];
}

static void hold_locked_equality(const double *M, const double *side, double *v, double *SS, int n, int nj, int na) {
    int G0 = SS_Y0 + nj, A0 = G0 + nj, ia = 0;
    for (int a = 0; a < nj; a++)
        if (side[a] != 0.0) {
            SSV(SS, n, SS_ACT, ia) = a;
            SSV(SS, n, A0 + ia, na) = -(v[3 + a] - v[2 + a]);
            ia++;
        }
    for (ia = 0; ia < na; ia++) {
        int ka = (int)SSV(SS, n, SS_ACT, ia);
        for (int ib = 0; ib < ia + 1; ib++) {
            int kb = (int)SSV(SS, n, SS_ACT, ib);
            double acc = 0.0;
            for (int i = 2 + (ka > kb ? ka : kb); i < n; i++) acc += SSV(SS, n, SS_Y0 + ka, i) * SSV(SS, n, SS_Y0 + kb, i);
            for (int c = 0; c < ib; c++) acc -= SSV(SS, n, A0 + ia, c) * SSV(SS, n, A0 + ib, c);
            if (ib == ia)
                SSV(SS, n, A0 + ia, ia) = sqrt(acc);
            else
                SSV(SS, n, A0 + ia, ib) = acc / SSV(SS, n, A0 + ib, ib);
        }
    }
    for (ia = 0; ia < na; ia++) {
        double acc = SSV(SS, n, A0 + ia, na);
        for (int c = 0; c < ia; c++) acc -= SSV(SS, n, A0 + ia, c) * SSV(SS, n, A0 + c, na);
        SSV(SS, n, A0 + ia, na) = acc / SSV(SS, n, A0 + ia, ia);
    }
    for (ia = na - 1; ia >= 0; ia--) {
        double acc = SSV(SS, n, A0 + ia, na);
        for (int c = ia + 1; c < na; c++) acc -= SSV(SS, n, A0 + c, ia) * SSV(SS, n, A0 + c, na);
        SSV(SS, n, A0 + ia, na) = acc / SSV(SS, n, A0 + ia, ia);
    }
    for (int k = 0; k < nj; k++) SSV(SS, n, SS_LAM, k) = 0.0;
    for (ia = 0; ia < na; ia++) SSV(SS, n, SS_LAM, (int)SSV(SS, n, SS_ACT, ia)) = SSV(SS, n, A0 + ia, na);
    add_stop_response(M, side, v, SS, n, nj);
}

static int constraint_rows(const double *M, const double *side, double *SS, int n, int nj) {
    double *act = &SSV(SS, n, SS_ACT, 0);
    int na = 0;
    for (int k = 0; k < nj; k++) {
        act[k] = side[k] * side[k];
        if (side[k] == 0.0) continue;
        na++;
        double *yk = &SSV(SS, n, SS_Y0 + k, 0);
        for (int i = 0; i < 2 + k; i++) yk[i] = 0.0;
        for (int i = 2 + k; i < n; i++) {
            double acc = i == 2 + k ? -1.0 : (i == 3 + k ? 1.0 : 0.0);
            for (int j = 2 + k; j < i; j++) acc -= M[i * n + j] * yk[j];
            yk[i] = acc * M[i * n + i];
        }
    }
    return na;
}

static void gram(const double *side, double *SS, int n, int nj, int G0) {
    for (int a = 0; a < nj; a++) {
        if (side[a] == 0.0) continue;
        const double *ya = &SSV(SS, n, SS_Y0 + a, 0);
        for (int b = a; b < nj; b++) {
            if (side[b] == 0.0) continue;
            const double *yb = &SSV(SS, n, SS_Y0 + b, 0);
            double acc = 0.0;
            for (int i = 2 + b; i < n; i++) acc += ya[i] * yb[i];
            SSV(SS, n, G0 + a, b) = acc;
            SSV(SS, n, G0 + b, a) = acc;
        }
    }
}

static double rate_after(const double *SS, int n, const double *act, int nj, int G0, int k) {
    double b = SSV(SS, n, SS_V0, 3 + k) - SSV(SS, n, SS_V0, 2 + k);
    for (int j = 0; j < nj; j++)
        if (act[j] != 0.0) b += SSV(SS, n, SS_LAM, j) * SSV(SS, n, G0 + k, j);
    return b;
}

static int worst_violation(const double *side, const double *SS, int n, const double *act, int nj, int G0) {
    double worst = 0.0, scale = 0.0;
    int kw = -1;
    for (int k = 0; k < nj; k++)
        if (side[k] != 0.0) {
            double r = fabs(SSV(SS, n, SS_V0, 3 + k) - SSV(SS, n, SS_V0, 2 + k));
            scale = r > scale ? r : scale; /* Python's max(scale, r): scale unless r is larger */
        }
    double tol = 1e-12 * scale;
    for (int k = 0; k < nj; k++) {
        if (side[k] == 0.0 || act[k] == 2.0) continue;
        if (act[k] != 0.0) {
            double mu = -side[k] * SSV(SS, n, SS_LAM, k) * SSV(SS, n, G0 + k, k);
            if (mu < -tol && mu < worst) {
                worst = mu;
                kw = k;
            }
        } else {
            double b = -side[k] * rate_after(SS, n, act, nj, G0, k);
            if (b < -tol && b < worst) {
                worst = b;
                kw = k;
            }
        }
    }
    return kw;
}

static int slow_separation(const double *side, const double *SS, int n, const double *act, int nj, int G0, double stick) {
    for (int k = 0; k < nj; k++) {
        if (side[k] == 0.0 || act[k] != 0.0) continue;
        if (-side[k] * rate_after(SS, n, act, nj, G0, k) < stick) return k;
    }
    return -1;
}

static void lock_joints(const double *M, double *side, double *v, double *SS, int n, int release, double stick) {
    int nj = n - 3, G0 = SS_Y0 + nj, A0 = G0 + nj;
    int na = constraint_rows(M, side, SS, n, nj);
    if (na == 0) return;
    if (!release) {
        hold_locked_equality(M, side, v, SS, n, nj, na);
        return;
    }
    double *act = &SSV(SS, n, SS_ACT, 0);
    for (int i = 0; i < n; i++) SSV(SS, n, SS_V0, i) = v[i];
    gram(side, SS, n, nj, G0);
    for (int it = 0; it < 4 * nj + 4; it++) {
        solve_locked(SS, n, act, nj, A0, G0);
        int kw = worst_violation(side, SS, n, act, nj, G0);
        if (kw < 0 && stick > 0.0) {
            kw = slow_separation(side, SS, n, act, nj, G0, stick);
            if (kw >= 0) {
                act[kw] = 2.0;
                continue;
            }
        }
        if (kw < 0) break;
        act[kw] = 1.0 - act[kw];
    }
    for (int k = 0; k < nj; k++)
        if (act[k] == 0.0) side[k] = 0.0;
    add_stop_response(M, act, v, SS, n, nj);
}

/* ---- the controller (sim/controllers/schedule.py, sine.py), one lane ---- */

static inline __attribute__((always_inline)) void command1n(const Group *g, const int nj, int l, double t, long step, double *V) {
    const double *row = g->row[l];
    if (g->kind == K_SCHEDULE) {
        long n_cmd = g->row_len / nj;
        long k = step / g->spc;
        if (k > n_cmd - 1) k = n_cmd - 1;
        for (int j = 0; j < nj; j++) V[j] = row[k * nj + j];
    } else {
        for (int j = 0; j < nj; j++) V[j] = row[0] * sin1(2.0 * M_PI * row[1] * t - (double)j * row[2]);
    }
}

static void command1(const Group *g, int l, double t, long step, double *V) { command1n(g, g->nj, l, t, step, V); }

/* ---- RK4 over the group (sim/kernel.py _deriv, _rk4) ---- */

static inline double *lane_lock(Group *g, int l) { return g->lock + l * g->nj; }
static inline double *lane_ss(Group *g, int l) { return g->SS + (size_t)l * (3 * g->nj + 4) * g->n; }

/* The joints on their stops, in all lanes at once (physics/stops.py lock_joints). A lane's free
   joints enter the constraint system as identity rows and columns whose λ is an exact zero, so
   its locked rows see the operations of the compact system there, in its order, plus exact zeros:
   the same numbers. Stages 2..4 (no release) solve it by the Gram matrix's Cholesky factor
   (_hold_locked_equality); the first stage (release) by the elimination of _solve_locked, and a
   lane whose first solution violates complementarity (a stop that would pull) redoes the whole
   problem, pivoting, in lock_joints on its lane. λ goes to each lane's SS_LAM, as there. */
static inline __attribute__((always_inline)) void stops4(Group *g, const int N, v4 *v, const int *live, int release) {
    const int n = N + 2, nj = N - 1;
    m4 lk[64], anyl = {0, 0, 0, 0};
    int used[64], any = 0;
    for (int k = 0; k < nj; k++) {
        used[k] = 0;
        for (int l = 0; l < NL; l++) {
            lk[k][l] = live[l] && lane_lock(g, l)[k] != 0.0 ? -1 : 0;
            used[k] |= lk[k][l] != 0;
        }
        anyl |= lk[k];
        any |= used[k];
    }
    if (!any) return;
    v4 *Y = g->Y, *L = g->Lg, *y = g->yg, *G = g->Gg;
    const v4 *M = g->M;
    for (int k = 0; k < nj; k++) { /* Y_k = L⁻¹ D_kᵀ */
        if (!used[k]) continue;
        v4 *yk = Y + k * n;
        for (int i = 0; i < 2 + k; i++) yk[i] = vb(0.0);
        for (int i = 2 + k; i < n; i++) {
            v4 acc = vb(i == 2 + k ? -1.0 : (i == 3 + k ? 1.0 : 0.0));
            for (int j = 2 + k; j < i; j++) acc -= MV(M, n, i, j) * yk[j];
            yk[i] = acc * MV(M, n, i, i);
        }
    }
    for (int a = 0; a < nj; a++) /* the Gram matrix D M⁻¹ Dᵀ, identity on the free joints */
        for (int b = 0; b < a + 1; b++) {
            v4 acc = vb(0.0);
            if (used[a] && used[b]) {
                const v4 *ya = Y + a * n, *yb = Y + b * n;
                for (int i = 2 + a; i < n; i++) acc += ya[i] * yb[i]; /* a >= b: from 2 + max(a, b) */
            }
            G[a * nj + b] = G[b * nj + a] = vsel(lk[a] & lk[b], acc, vb(a == b ? 1.0 : 0.0));
        }
    if (!release) {
        for (int a = 0; a < nj; a++) /* Cholesky factor, lower part */
            for (int b = 0; b < a + 1; b++) {
                v4 acc = G[a * nj + b];
                for (int c = 0; c < b; c++) acc -= L[a * nj + c] * L[b * nj + c];
                L[a * nj + b] = a == b ? vsqrt(acc) : acc / L[b * nj + b];
            }
        for (int a = 0; a < nj; a++) { /* forward */
            v4 acc = vsel(lk[a], -(v[3 + a] - v[2 + a]), vb(0.0));
            for (int c = 0; c < a; c++) acc -= L[a * nj + c] * y[c];
            y[a] = acc / L[a * nj + a];
        }
        for (int a = nj - 1; a >= 0; a--) { /* backward: λ */
            v4 acc = y[a];
            for (int c = a + 1; c < nj; c++) acc -= L[c * nj + a] * y[c];
            y[a] = acc / L[a * nj + a];
        }
    } else {
        for (int a = 0; a < nj; a++) { /* Gaussian elimination without pivoting (SPD) */
            for (int b = 0; b < nj; b++) L[a * nj + b] = G[a * nj + b];
            y[a] = vsel(lk[a], -(v[3 + a] - v[2 + a]), vb(0.0));
        }
        for (int c = 0; c < nj; c++) {
            v4 piv = 1.0 / L[c * nj + c];
            for (int r = c + 1; r < nj; r++) {
                v4 f = L[r * nj + c] * piv;
                for (int cc = c; cc < nj; cc++) L[r * nj + cc] -= f * L[c * nj + cc];
                y[r] -= f * y[c];
            }
        }
        for (int c = nj - 1; c >= 0; c--) {
            v4 acc = y[c];
            for (int cc = c + 1; cc < nj; cc++) acc -= L[c * nj + cc] * y[cc];
            y[c] = acc / L[c * nj + c];
        }
        /* complementarity, lane by lane, as lock_joints checks it after its first solve */
        for (int l = 0; l < NL; l++) {
            if (!anyl[l]) continue;
            double *SS = lane_ss(g, l);
            const double *side = lane_lock(g, l);
            const int G0 = SS_Y0 + nj;
            for (int i = 0; i < n; i++) SSV(SS, n, SS_V0, i) = v[i][l];
            for (int k = 0; k < nj; k++) {
                SSV(SS, n, SS_ACT, k) = side[k] * side[k];
                SSV(SS, n, SS_LAM, k) = lk[k][l] ? y[k][l] : 0.0;
                for (int j = 0; j < nj; j++) SSV(SS, n, G0 + k, j) = G[k * nj + j][l];
            }
            if (worst_violation(side, SS, n, &SSV(SS, n, SS_ACT, 0), nj, G0) >= 0) {
                anyl[l] = 0; /* pivots: lock_joints on the lane, below */
                for (int i = 0; i < n; i++) {
                    for (int j = 0; j <= i; j++) g->Ms[i * n + j] = MV(M, n, i, j)[l];
                    g->x[i] = v[i][l];
                }
                lock_joints(g->Ms, lane_lock(g, l), g->x, SS, n, 1, 0.0);
                for (int i = 0; i < n; i++) v[i][l] = g->x[i];
            }
        }
    }
    v4 *ys = g->ysum; /* v += L⁻ᵀ Σ_k λ_k Y_k */
    for (int i = 0; i < n; i++) ys[i] = vb(0.0);
    for (int k = 0; k < nj; k++) {
        if (!used[k]) continue;
        const v4 *yk = Y + k * n;
        for (int i = 2 + k; i < n; i++) ys[i] = vsel(lk[k], ys[i] + y[k] * yk[i], ys[i]);
    }
    for (int i = n - 1; i >= 0; i--) {
        v4 acc = ys[i];
        for (int k = i + 1; k < n; k++) acc -= MV(M, n, k, i) * ys[k];
        ys[i] = acc * MV(M, n, i, i);
    }
    for (int i = 0; i < n; i++) v[i] = vsel(anyl, v[i] + ys[i], v[i]);
    for (int l = 0; l < NL; l++) {
        if (!anyl[l]) continue;
        double *SS = lane_ss(g, l);
        for (int k = 0; k < nj; k++) SSV(SS, n, SS_LAM, k) = lk[k][l] ? y[k][l] : 0.0;
    }
}

static inline __attribute__((always_inline)) void deriv4_impl(Group *g, const int N, const v4 *t, const v4 *q, const v4 *qd, int r, const int *live) {
    const int n = N + 2, nj = N - 1;
    v4 *V = &SV(g, R_VS1 + r, 0), *cur = &SV(g, R_CUR, 0), *qdd = &SV(g, R_K1V + r, 0);
    if (g->kind == K_SINE) { /* sine.command, the four lanes at once */
        v4 amp, f, dphi;
        for (int l = 0; l < NL; l++) {
            amp[l] = g->row[l][0];
            f[l] = g->row[l][1];
            dphi[l] = g->row[l][2];
        }
        for (int j = 0; j < nj; j++) {
            v4 s, c;
            vsincos(2.0 * M_PI * f * t[0] - (double)j * dphi, &s, &c);
            V[j] = amp * s;
        }
    } else {
        double Vl[64];
        for (int l = 0; l < NL; l++) {
            command1n(g, nj, l, t[0][l], g->step[l], Vl);
            for (int k = 0; k < nj; k++) V[k][l] = Vl[k];
        }
    }
    accel4(g, N, q, qd, V, qdd, cur);
    stops4(g, N, qdd, live, r == 0);
    if (r == 0 || r == 3) {
        v4 *mu = &SV(g, r == 0 ? R_MU1 : R_MU4, 0);
        for (int l = 0; l < NL; l++) {
            const double *lock = lane_lock(g, l), *SS = lane_ss(g, l);
            for (int k = 0; k < nj; k++) mu[k][l] = lock[k] != 0.0 ? -lock[k] * SSV(SS, n, SS_LAM, k) : 0.0;
        }
    }
    v4 *ed = &SV(g, R_K1E + r, 0);
    for (int k = 0; k < nj; k++) ed[k] = cur[k] * cur[k] * PV(g, F_RES, k);
    v4 *kq = &SV(g, R_K1Q + r, 0);
    for (int i = 0; i < n; i++) kq[i] = qd[i];
}

/* one RK4 step of length h (per lane) from the group's state into rows R_Q1..; ok[l]: finite
   and rates below MAX_RATE */
typedef void deriv_fn(Group *, const v4 *, const v4 *, const v4 *, int, const int *);

static inline __attribute__((always_inline)) void rk4_4_impl(Group *g, const int N, deriv_fn *deriv4, v4 t, v4 h, const int *live, int *ok) {
    const int n = N + 2, nj = N - 1;
    v4 *qs = &SV(g, R_QS, 0), *qds = &SV(g, R_QDS, 0);
    deriv4(g, &t, g->q, g->qd, 0, live);
    for (int r = 1; r < 4; r++) {
        v4 c = r < 3 ? 0.5 * h : h;
        for (int i = 0; i < n; i++) {
            qs[i] = g->q[i] + c * SV(g, R_K1Q + r - 1, i);
            qds[i] = g->qd[i] + c * SV(g, R_K1V + r - 1, i);
        }
        v4 tc = t + c;
        deriv4(g, &tc, qs, qds, r, live);
    }
    v4 w = h / 6.0;
    m4 good = (m4){-1, -1, -1, -1};
    for (int i = 0; i < n; i++) {
        v4 a = g->q[i] + w * (SV(g, R_K1Q, i) + 2.0 * SV(g, R_K1Q + 1, i) + 2.0 * SV(g, R_K1Q + 2, i) + SV(g, R_K1Q + 3, i));
        v4 b = g->qd[i] + w * (SV(g, R_K1V, i) + 2.0 * SV(g, R_K1V + 1, i) + 2.0 * SV(g, R_K1V + 2, i) + SV(g, R_K1V + 3, i));
        good &= (vabs(b) < MAX_RATE) & (vabs(a) <= DBL_MAX);
        SV(g, R_Q1, i) = a;
        SV(g, R_QD1, i) = b;
    }
    for (int k = 0; k < nj; k++)
        SV(g, R_E1, k) = g->e[k] + w * (SV(g, R_K1E, k) + 2.0 * SV(g, R_K1E + 1, k) + 2.0 * SV(g, R_K1E + 2, k) + SV(g, R_K1E + 3, k));
    for (int l = 0; l < NL; l++) ok[l] = good[l] != 0;
}

/* The step compiled for the common bodies (mubot-5, mubot-9) with the segment count a constant,
   so the short loops of the right-hand side and the stops unroll (the same operations in the same
   order: the same numbers), and for any count. */
#define SPECIALISE(SUF, NSEG)                                                                             \
    static __attribute__((noinline)) void deriv4_##SUF(Group *g, const v4 *t, const v4 *q, const v4 *qd, int r, \
                                                       const int *live) {                                 \
        deriv4_impl(g, NSEG, t, q, qd, r, live);                                                          \
    }                                                                                                     \
    static void rk4_4_##SUF(Group *g, v4 t, v4 h, const int *live, int *ok) {                             \
        rk4_4_impl(g, NSEG, deriv4_##SUF, t, h, live, ok);                                                \
    }
SPECIALISE(5, 5)
SPECIALISE(9, 9)
SPECIALISE(any, g->N)

static void rk4_4(Group *g, v4 t, v4 h, const int *live, int *ok) {
    if (g->N == 5)
        rk4_4_5(g, t, h, live, ok);
    else if (g->N == 9)
        rk4_4_9(g, t, h, live, ok);
    else
        rk4_4_any(g, t, h, live, ok);
}

/* ---- events, one lane (sim/kernel.py, numerics.py) ---- */

static void dense_weights(double frac, double *b1, double *b2, double *b4) {
    double t2 = frac * frac, t3 = t2 * frac;
    *b1 = frac - 1.5 * t2 + (2.0 / 3.0) * t3;
    *b2 = t2 - (2.0 / 3.0) * t3;
    *b4 = -0.5 * t2 + (2.0 / 3.0) * t3;
}

static void monotone_pieces(double ca, double cb, double cc, double *r1o, double *r2o) {
    double r1 = 2.0, r2 = 2.0, qa = 3.0 * cc, qb = 2.0 * cb;
    if (fabs(qa) > 1e-14 * (fabs(qb) + fabs(ca))) {
        double disc = qb * qb - 4.0 * qa * ca;
        if (disc >= 0.0) {
            double sq = sqrt(disc);
            double qq = -0.5 * (qb + (qb >= 0.0 ? sq : -sq));
            double x1 = qq / qa;
            double x2 = qq != 0.0 ? ca / qq : 2.0;
            r1 = x2 < x1 ? x2 : x1; /* min(x1, x2) */
            r2 = x2 > x1 ? x2 : x1; /* max(x1, x2) */
        }
    } else if (qb != 0.0) {
        r1 = -ca / qb;
    }
    if (!(0.0 < r1 && r1 < 1.0)) {
        r1 = r2;
        r2 = 2.0;
    }
    if (!(0.0 < r1 && r1 < 1.0)) r1 = 2.0;
    if (!(0.0 < r2 && r2 < 1.0)) r2 = 2.0;
    *r1o = r1;
    *r2o = r2;
}

static double cubic_root_up(double c0, double a, double b, double c, double lo_s, double hi_s) {
    for (int i = 0; i < 52; i++) {
        double sm = 0.5 * (lo_s + hi_s);
        if (c0 + sm * (a + sm * (b + sm * c)) >= 0.0)
            hi_s = sm;
        else
            lo_s = sm;
    }
    return hi_s;
}

static void joint_cubic(const Group *g, int l, int r0, double h, int k, double *ca, double *cb, double *cc) {
    double d1 = h * (SV(g, r0, 3 + k)[l] - SV(g, r0, 2 + k)[l]);
    double d23 = h * (SV(g, r0 + 1, 3 + k)[l] - SV(g, r0 + 1, 2 + k)[l] + SV(g, r0 + 2, 3 + k)[l] - SV(g, r0 + 2, 2 + k)[l]);
    double d4 = h * (SV(g, r0 + 3, 3 + k)[l] - SV(g, r0 + 3, 2 + k)[l]);
    *ca = d1;
    *cb = -1.5 * d1 + d23 - 0.5 * d4;
    *cc = (2.0 / 3.0) * (d1 - d23 + d4);
}

static double first_crossing(const Group *g, int l, double h, const double *lock, int *joint) {
    double best = 2.0;
    for (int k = 0; k < g->nj; k++) {
        if (lock[k] != 0.0 || PV(g, F_STOPS, k)[l] == 0.0) continue;
        double p0 = g->q[3 + k][l] - g->q[2 + k][l], ca, cb, cc;
        joint_cubic(g, l, R_K1Q, h, k, &ca, &cb, &cc);
        double reach = fabs(ca) + fabs(cb) + fabs(cc);
        double up = PV(g, F_UP, k)[l], lo = PV(g, F_LO, k)[l];
        if (p0 + reach < up - PEN_TOL && p0 - reach > lo + PEN_TOL) continue;
        double r1, r2;
        monotone_pieces(ca, cb, cc, &r1, &r2);
        for (int side = 0; side < 2; side++) {
            double sg = side == 0 ? 1.0 : -1.0, lim = side == 0 ? up : lo;
            double g0 = sg * (p0 - lim), ga_ = sg * ca, gb_ = sg * cb, gc_ = sg * cc;
            int at_rest = g0 >= -PEN_TOL && fabs(ga_) <= PEN_TOL;
            double a = 0.0, va = g0;
            for (int piece = 0; piece < 3; piece++) {
                double b = piece == 0 ? r1 : (piece == 1 ? r2 : 1.0);
                if (b > 1.0) b = 1.0;
                if (b < a) continue;
                double vbb = g0 + b * (ga_ + b * (gb_ + b * gc_));
                if (vbb > va && vbb > PEN_TOL && !(piece == 0 && at_rest && b < 1.0 && vbb <= DIP_TOL)) {
                    double s = va >= 0.0 ? a : cubic_root_up(g0, ga_, gb_, gc_, a, b);
                    if (s < best) {
                        best = s;
                        *joint = k;
                    }
                    break;
                }
                a = b;
                va = vbb;
                if (b >= 1.0) break;
            }
        }
    }
    return best;
}

static double first_release(const Group *g, int l, const double *lock, int *joint) {
    double best = 2.0;
    for (int k = 0; k < g->nj; k++) {
        if (lock[k] == 0.0) continue;
        double m1 = SV(g, R_MU1, k)[l], m4_ = SV(g, R_MU4, k)[l];
        if (m4_ < 0.0 && m1 > 0.0) {
            double sk = m1 / (m1 - m4_);
            if (sk < best) {
                best = sk;
                *joint = k;
            }
        }
    }
    return best;
}

static void clip_margins(Group *g, int l, double t, double h, double frac, double *G) {
    command1(g, l, t + frac * h, g->step[l], g->Vt);
    for (int k = 0; k < g->nj; k++) G[k] = fabs(g->Vt[k]) - PV(g, F_VMAX, k)[l];
}

static double first_clip(Group *g, int l, double t, double h, double s_min) {
    const int nj = g->nj;
    if (g->kind == K_SCHEDULE) return 2.0;
    int near = 0;
    for (int k = 0; k < nj; k++) {
        double vmax = PV(g, F_VMAX, k)[l];
        double g1 = fabs(SV(g, R_VS1, k)[l]) - vmax, g2 = fabs(SV(g, R_VS1 + 1, k)[l]) - vmax;
        double g3 = fabs(SV(g, R_VS1 + 2, k)[l]) - vmax, g4 = fabs(SV(g, R_VS1 + 3, k)[l]) - vmax;
        double m12 = g2 < g1 ? g2 : g1, m34 = g4 < g3 ? g4 : g3, lo = m34 < m12 ? m34 : m12;
        double x12 = g2 > g1 ? g2 : g1, x34 = g4 > g3 ? g4 : g3, hi = x34 > x12 ? x34 : x12;
        double alo = fabs(lo), ahi = fabs(hi);
        if ((lo <= 0.0 && 0.0 <= hi) || (ahi < alo ? ahi : alo) < CLIP_NEAR * vmax) {
            near = 1;
            break;
        }
    }
    if (!near) return 2.0;
    clip_margins(g, l, t, h, 0.0, g->G);
    for (int k = 0; k < nj; k++) g->GB[k] = g->G[k];
    for (int i = 1; i < CLIP_SAMPLES + 1; i++) {
        double a = (double)(i - 1) / CLIP_SAMPLES, b = (double)i / CLIP_SAMPLES;
        clip_margins(g, l, t, h, b, g->G);
        for (int k = 0; k < nj; k++) {
            g->GA[k] = g->GB[k];
            g->GB[k] = g->G[k];
        }
        double best = 2.0;
        for (int k = 0; k < nj; k++) {
            int pos_a = g->GA[k] > 0.0;
            if (pos_a == (g->GB[k] > 0.0)) continue;
            double lo_s = a, hi_s = b;
            for (int it = 0; it < 36; it++) {
                double sm = 0.5 * (lo_s + hi_s);
                clip_margins(g, l, t, h, sm, g->G);
                if ((g->G[k] > 0.0) == pos_a)
                    lo_s = sm;
                else
                    hi_s = sm;
            }
            if (s_min < hi_s && hi_s < best) best = hi_s;
        }
        if (best <= 1.0) return best;
    }
    return 2.0;
}

static void take_tried(Group *g, int l) {
    for (int i = 0; i < g->n; i++) {
        g->q[i][l] = SV(g, R_Q1, i)[l];
        g->qd[i][l] = SV(g, R_QD1, i)[l];
    }
    for (int k = 0; k < g->nj; k++) g->e[k][l] = SV(g, R_E1, k)[l];
}

static void advance_dense(Group *g, int l, double h, double frac) {
    double b1, b2, b4;
    dense_weights(frac, &b1, &b2, &b4);
    for (int i = 0; i < g->n; i++) {
        g->q[i][l] += h * (b1 * SV(g, R_K1Q, i)[l] + b2 * (SV(g, R_K1Q + 1, i)[l] + SV(g, R_K1Q + 2, i)[l]) + b4 * SV(g, R_K1Q + 3, i)[l]);
        g->qd[i][l] += h * (b1 * SV(g, R_K1V, i)[l] + b2 * (SV(g, R_K1V + 1, i)[l] + SV(g, R_K1V + 2, i)[l]) + b4 * SV(g, R_K1V + 3, i)[l]);
    }
    for (int k = 0; k < g->nj; k++)
        g->e[k][l] += h * (b1 * SV(g, R_K1E, k)[l] + b2 * (SV(g, R_K1E + 1, k)[l] + SV(g, R_K1E + 2, k)[l]) + b4 * SV(g, R_K1E + 3, k)[l]);
}

static void impact(Group *g, int l, int k) {
    const int n = g->n, nj = g->nj;
    double *lock = lane_lock(g, l);
    double phi = g->q[3 + k][l] - g->q[2 + k][l], up = PV(g, F_UP, k)[l], lo = PV(g, F_LO, k)[l];
    double lim = phi > 0.5 * (up + lo) ? up : lo, d = lim - phi;
    for (int j = 3 + k; j < n; j++) g->q[j][l] += d;
    lock[k] = lim == up ? 1.0 : -1.0;
    for (int j = 0; j < nj; j++) {
        if (lock[j] != 0.0 || PV(g, F_STOPS, j)[l] == 0.0) continue;
        double pj = g->q[3 + j][l] - g->q[2 + j][l], lj;
        if (pj >= PV(g, F_UP, j)[l] - PEN_TOL) {
            lock[j] = 1.0;
            lj = PV(g, F_UP, j)[l];
        } else if (pj <= PV(g, F_LO, j)[l] + PEN_TOL) {
            lock[j] = -1.0;
            lj = PV(g, F_LO, j)[l];
        } else {
            continue;
        }
        double dj = lj - pj;
        for (int i = 3 + j; i < n; i++) g->q[i][l] += dj;
    }
    /* the mass matrix of this lane alone: its pose in every lane of a spare group of vectors */
    for (int i = 0; i < n; i++) {
        g->qb[i] = vb(g->q[i][l]);
        g->qdb[i] = vb(g->qd[i][l]);
    }
    kinematics4(g, g->N, g->qb, g->qdb, g->Wb);
    mass_matrix4(g, g->N, g->Wb, g->Mb);
    cholesky4(n, g->Mb);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j <= i; j++) g->Ms[i * n + j] = MV(g->Mb, n, i, j)[l];
        g->x[i] = g->qd[i][l];
    }
    lock_joints(g->Ms, lock, g->x, lane_ss(g, l), n, 1, STICK_RATE);
    for (int i = 0; i < n; i++) g->qd[i][l] = g->x[i];
}

static void hold_locked(Group *g, int l) {
    const int n = g->n;
    const double *lock = lane_lock(g, l);
    for (int k = 0; k < n - 3; k++) {
        if (lock[k] == 0.0) continue;
        double lim = lock[k] > 0.0 ? PV(g, F_UP, k)[l] : PV(g, F_LO, k)[l];
        double d = lim - (g->q[3 + k][l] - g->q[2 + k][l]);
        double dv = -(g->qd[3 + k][l] - g->qd[2 + k][l]);
        for (int j = 3 + k; j < n; j++) {
            g->q[j][l] += d;
            g->qd[j][l] += dv;
        }
    }
}

static void project_overshoots(Group *g, int l) {
    const double *lock = lane_lock(g, l);
    for (int k = 0; k < g->n - 3; k++) {
        double p_ = g->q[3 + k][l] - g->q[2 + k][l];
        if (lock[k] == 0.0 && PV(g, F_STOPS, k)[l] != 0.0 && (p_ > PV(g, F_UP, k)[l] || p_ < PV(g, F_LO, k)[l])) impact(g, l, k);
    }
}

/* ---- one physics step of the group (sim/kernel.py _substep with n_ctl = 1, no compliant stop) ---- */

enum { TRY, FORCED };

/* One lane's step in progress (sim/kernel.py _step): its time t, what is left of the step hl, the
   length h1 of a forced piece (to a kink of a clip), the events taken, and whether the next pass
   tries the rest of the step (TRY) or takes the forced piece (FORCED). */
typedef struct {
    double t, hl, h1;
    int ev, mode;
} LaneStep;

static void lane_begin(const Group *g, int l, LaneStep *st) {
    st->t = (double)g->step[l] * g->dt;
    st->hl = g->dt;
    st->h1 = g->dt;
    st->ev = 0;
    st->mode = TRY;
}

/* After a pass of the group's RK4: lane l's part of the step (events, impacts, the motion to an
   event), as sim/kernel.py _step does after each RK4 attempt. Returns 1 when the lane's step is
   done (t_div[l] >= 0 where it diverged). */
static int lane_after_pass(Group *g, int l, LaneStep *st, int ok, int stops, int max_events, double *t_div) {
    const double dt = g->dt;
    double *lock = lane_lock(g, l);
    if (st->mode == FORCED) {
        if (!ok) {
            t_div[l] = st->t + st->h1;
            return 1;
        }
        take_tried(g, l);
        st->mode = TRY;
        st->ev++;
        st->t += st->h1;
        st->hl -= st->h1;
        return st->hl <= 1e-12 * dt;
    }
    if (!ok) {
        t_div[l] = st->t + st->hl;
        return 1;
    }
    double s_hit = 2.0, s_rel = 2.0, s_min = 1e-9 / st->hl;
    int khit = 0, krel = 0;
    if (stops) {
        s_hit = first_crossing(g, l, st->hl, lock, &khit);
        s_rel = first_release(g, l, lock, &krel);
    }
    double s_kink = 2.0, s_clip = first_clip(g, l, st->t, st->hl, s_min);
    if (s_clip < s_kink) s_kink = s_clip;
    if (s_kink < s_hit && s_kink < s_rel && s_kink <= 1.0 && st->ev < max_events) {
        st->h1 = s_kink * st->hl;
        st->mode = FORCED;
        return 0;
    }
    if (s_rel < s_hit && s_rel <= 1.0 && st->ev < max_events) {
        double hh = s_rel * st->hl;
        advance_dense(g, l, st->hl, s_rel);
        lock[krel] = 0.0;
        st->ev++;
        st->t += hh;
        st->hl -= hh;
        return st->hl <= 1e-12 * dt;
    }
    if (s_hit <= 1.0 && st->ev < max_events) {
        double hh = s_hit * st->hl;
        advance_dense(g, l, st->hl, s_hit);
        impact(g, l, khit);
        st->ev++;
        st->t += hh;
        st->hl -= hh;
        return st->hl <= 1e-12 * dt;
    }
    take_tried(g, l);
    if (s_hit <= 1.0) project_overshoots(g, l);
    return 1;
}

/* ---- the rollouts (sim/kernel.py _rollout_b, rollout_batch) ---- */

typedef struct {
    int B, N, nrow, kind, row_len, full;
    long spc, n_rec, steps_per_rec, T, nz;
    double dt;
    const int *fi;  /* the packed-table row of each field F_* */
    const double *models, *rows;
    double *q, *qd, *energy, *lock, *maxphi, *t_div;
    int64_t *step;
    uint8_t *diverged;
    double *rq, *renergy, *rqd, *rcmd, *rv, *ri, *rtau;
} Batch;

static void record1(const Batch *bt, Group *g, int l, long b, long r) {
    const int n = g->n, nj = g->nj;
    for (int i = 0; i < n; i++) bt->rq[(b * bt->T + r) * n + i] = g->q[i][l];
    for (int k = 0; k < nj; k++) bt->renergy[(b * bt->T + r) * nj + k] = g->e[k][l];
    if (!bt->full) return;
    for (int i = 0; i < n; i++) bt->rqd[(b * bt->T + r) * n + i] = g->qd[i][l];
    double V[64];
    command1(g, l, (double)g->step[l] * g->dt, g->step[l], V);
    for (int k = 0; k < nj; k++) {
        long o = (b * bt->T + r) * nj + k;
        double phi = g->q[3 + k][l] - g->q[2 + k][l], phid = g->qd[3 + k][l] - g->qd[2 + k][l];
        double vmax = PV(g, F_VMAX, k)[l], vk = V[k];
        if (vk > vmax)
            vk = vmax;
        else if (vk < -vmax)
            vk = -vmax;
        double K = PV(g, F_K0, k)[l] + PV(g, F_K2, k)[l] * phi * phi;
        double I = (vk - PV(g, F_EMF, k)[l] * phid * K) * PV(g, F_INVR, k)[l];
        bt->rcmd[o] = V[k];
        bt->rv[o] = vk;
        bt->ri[o] = I;
        bt->rtau[o] = K * I;
    }
}

static void *alloc(size_t bytes) {
    void *p = NULL;
    if (posix_memalign(&p, 32, bytes ? bytes : 32)) return NULL;
    memset(p, 0, bytes ? bytes : 32);
    return p;
}

static int run_group(const Batch *bt, long b0, int nl) {
    Group g;
    memset(&g, 0, sizeof g);
    const int N = bt->N, n = N + 2, nj = N - 1;
    g.N = N;
    g.n = n;
    g.nj = nj;
    g.kind = bt->kind;
    g.row_len = bt->row_len;
    g.spc = bt->spc;
    g.dt = bt->dt;
    size_t v = sizeof(v4), ssz = (size_t)(3 * nj + 4) * n;
    g.P = alloc(v * NF * N);
    g.W = alloc(v * NW * n);
    g.M = alloc(v * n * n);
    g.S = alloc(v * NS * n);
    g.q = alloc(v * n);
    g.qd = alloc(v * n);
    g.e = alloc(v * nj);
    g.qb = alloc(v * n);
    g.qdb = alloc(v * n);
    g.Wb = alloc(v * NW * n);
    g.Mb = alloc(v * n * n);
    g.Y = alloc(v * nj * n);
    g.Lg = alloc(v * nj * nj);
    g.Gg = alloc(v * nj * nj);
    g.yg = alloc(v * nj);
    g.ysum = alloc(v * n);
    g.lock = alloc(sizeof(double) * NL * nj);
    g.SS = alloc(sizeof(double) * NL * ssz);
    g.Ms = alloc(sizeof(double) * n * n);
    g.x = alloc(sizeof(double) * n);
    g.Vt = alloc(sizeof(double) * nj);
    g.G = alloc(sizeof(double) * nj);
    g.GA = alloc(sizeof(double) * nj);
    g.GB = alloc(sizeof(double) * nj);
    int fail = !(g.P && g.W && g.M && g.S && g.q && g.qd && g.e && g.qb && g.qdb && g.Wb && g.Mb && g.Y && g.Lg && g.Gg && g.yg && g.ysum && g.lock && g.SS && g.Ms &&
                 g.x && g.Vt && g.G && g.GA && g.GB);
    if (!fail) {
        int live[NL], stops[NL];
        double t_div[NL], maxphi[NL][64];
        long bl[NL];
        /* lanes past the group's rollouts copy its first one: valid numbers, never written back */
        for (int l = 0; l < NL; l++) {
            long b = b0 + (l < nl ? l : 0);
            bl[l] = b;
            const double *P = bt->models + b * bt->nrow * N;
            for (int f = 0; f < NF; f++)
                for (int i = 0; i < N; i++) PV(&g, f, i)[l] = P[bt->fi[f] * N + i];
            for (int i = 0; i < n; i++) {
                g.q[i][l] = bt->q[b * n + i];
                g.qd[i][l] = bt->qd[b * n + i];
            }
            for (int k = 0; k < nj; k++) {
                g.e[k][l] = bt->energy[b * nj + k];
                g.lock[l * nj + k] = bt->lock[b * nj + k];
                maxphi[l][k] = bt->maxphi[b * nj + k];
            }
            g.row[l] = bt->rows + b * bt->row_len;
            g.step[l] = bt->step[b];
            t_div[l] = bt->diverged[b] ? bt->t_div[b] : -1.0;
            live[l] = l < nl && t_div[l] < 0.0;
            stops[l] = 0;
            for (int k = 0; k < nj; k++) stops[l] |= PV(&g, F_STOPS, k)[l] != 0.0;
        }
        int max_events = MAX_EVENTS_PER_JOINT * nj + 2 * nj;
        /* Lanes run asynchronously: each pass of the group's RK4 takes every active lane's next
           piece of work, whatever step it is on, so a lane whose step ends (or has an event) does
           not idle while another finishes its own. A lane's numbers depend on its own lane only:
           the same as stepping the lanes in lockstep, and as the scalar kernel. */
        const long spr = bt->steps_per_rec, total = bt->n_rec * spr;
        long taken[NL];
        int act[NL], ok[NL], any = 0;
        LaneStep st[NL];
        for (int l = 0; l < NL; l++) {
            taken[l] = 0;
            act[l] = live[l] && total > 0;
            any |= act[l];
            lane_begin(&g, l, &st[l]);
        }
        for (int l = 0; l < nl; l++) {
            record1(bt, &g, l, bl[l], 0);
            if (!act[l]) /* diverged before this call, or no step asked: the state as it is */
                for (long r = 1; r <= bt->n_rec; r++) record1(bt, &g, l, bl[l], r);
        }
        while (any) {
            v4 tv, hv;
            for (int l = 0; l < NL; l++) {
                tv[l] = st[l].t;
                hv[l] = st[l].mode == FORCED ? st[l].h1 : st[l].hl;
            }
            rk4_4(&g, tv, hv, act, ok);
            any = 0;
            for (int l = 0; l < NL; l++) {
                if (!act[l]) continue;
                if (lane_after_pass(&g, l, &st[l], ok[l], stops[l], max_events, t_div)) {
                    if (t_div[l] >= 0.0) { /* diverged: frozen from here (its records too) */
                        act[l] = 0;
                        for (long r = taken[l] / spr + 1; r <= bt->n_rec; r++) record1(bt, &g, l, bl[l], r);
                        continue;
                    }
                    if (stops[l]) hold_locked(&g, l);
                    for (int k = 0; k < nj; k++) {
                        double p_ = fabs(g.q[3 + k][l] - g.q[2 + k][l]);
                        if (p_ > maxphi[l][k]) maxphi[l][k] = p_;
                    }
                    g.step[l]++;
                    taken[l]++;
                    if (taken[l] % spr == 0) record1(bt, &g, l, bl[l], taken[l] / spr);
                    if (taken[l] == total) {
                        act[l] = 0;
                        continue;
                    }
                    lane_begin(&g, l, &st[l]);
                }
                any |= act[l];
            }
        }
        for (int l = 0; l < nl; l++) {
            long b = bl[l];
            for (int i = 0; i < n; i++) {
                bt->q[b * n + i] = g.q[i][l];
                bt->qd[b * n + i] = g.qd[i][l];
            }
            for (int k = 0; k < nj; k++) {
                bt->energy[b * nj + k] = g.e[k][l];
                bt->lock[b * nj + k] = g.lock[l * nj + k];
                bt->maxphi[b * nj + k] = maxphi[l][k];
            }
            bt->step[b] = g.step[l];
            if (t_div[l] >= 0.0) {
                bt->diverged[b] = 1;
                bt->t_div[b] = t_div[l];
            }
        }
    }
    void *ps[] = {g.P, g.W, g.M, g.S, g.q, g.qd, g.e, g.qb, g.qdb, g.Wb, g.Mb, g.Y, g.Lg, g.Gg, g.yg, g.ysum, g.lock, g.SS, g.Ms, g.x, g.Vt, g.G, g.GA, g.GB};
    for (size_t i = 0; i < sizeof ps / sizeof ps[0]; i++) free(ps[i]);
    return fail;
}

/* The entry point (mubot.sim.lanes.rollout_batch): every rollout of the batch, in groups of four
   consecutive rollouts; returns 0, or 1 when memory ran out (nothing of that group written). */
int mubot_lanes_rollouts(const int *fi, int B, int N, int nrow, const double *models, int kind, const double *rows, int row_len,
                         long spc, double dt, long n_rec, long steps_per_rec, double *q, double *qd, double *energy, double *lock,
                         double *maxphi, int64_t *step, uint8_t *diverged, double *t_div, long T, double *rq, double *renergy, int full,
                         double *rqd, double *rcmd, double *rv, double *ri, double *rtau) {
    if (N - 1 > 64 || N < 2) return 2;
    Batch bt = {B, N, nrow, kind, row_len, full, spc, n_rec, steps_per_rec, T, 0, dt, fi, models, rows, q, qd, energy, lock,
                maxphi, t_div, step, diverged, rq, renergy, rqd, rcmd, rv, ri, rtau};
    for (long b0 = 0; b0 < B; b0 += NL) {
        int nl = B - b0 < NL ? (int)(B - b0) : NL;
        if (run_group(&bt, b0, nl)) return 1;
    }
    return 0;
}

/* NL, for the caller's split of a batch into whole groups */
int mubot_lanes_width(void) { return NL; }

/* ---- Matsuoka networks alone, four lanes (sim/controllers/matsuoka.py integrate_network) ----

   The thesis's precomputed mode solves each rollout's network over the whole rollout at 1 ms
   before the body moves. Four networks of one size per group; a lane whose step has a kink of
   max(0, x) goes on with the cut step in the next pass of the group's RK4, as above. */

typedef struct {
    int n, nj, m;
    v4 *tau1, *tau2, *b, *s, *C, *F, *O; /* gathered rows */
    v4 *z, *z1, *K;                      /* [m], [m], [5][m] */
    int *cj, *nc, *fk, *nf;              /* per neuron: the C and F entries nonzero in some lane */
} Net;

#define KV(w, r, i) ((w)->K[(r) * (w)->m + (i)])

static inline __attribute__((always_inline)) void net_derivative4(const Net *w, const int n, const v4 *z, v4 *zd) {
    const int nj = w->nj;
    /* the entries zero in every lane are skipped, as matsuoka.derivative skips a zero weight;
       one zero in some lanes only is skipped there by the select */
    for (int i = 0; i < n; i++) {
        v4 acc = w->s[i] - z[i] - w->b[i] * z[n + i];
        for (int e = 0; e < w->nc[i]; e++) {
            int j = w->cj[i * n + e];
            v4 c = w->C[i * n + j], xj = z[j];
            acc = vsel(c != 0.0, acc - c * vsel(xj > 0.0, xj, vb(0.0)), acc);
        }
        for (int e = 0; e < w->nf[i]; e++) {
            v4 f = w->F[i * nj + w->fk[i * nj + e]];
            acc = vsel(f != 0.0, acc + f * 0.0, acc); /* φ = 0: no body */
        }
        zd[i] = acc / w->tau1[i];
        v4 xi = z[i];
        zd[n + i] = (vsel(xi > 0.0, xi, vb(0.0)) - z[n + i]) / w->tau2[i];
    }
}

static inline __attribute__((always_inline)) void net_step4_impl(Net *w, const int n, const int m, v4 h) {
    v4 *zs = &KV(w, 4, 0);
    net_derivative4(w, n, w->z, &KV(w, 0, 0));
    for (int r = 1; r < 4; r++) {
        v4 c = r < 3 ? 0.5 * h : h;
        for (int i = 0; i < m; i++) zs[i] = w->z[i] + c * KV(w, r - 1, i);
        net_derivative4(w, n, zs, &KV(w, r, 0));
    }
    v4 h6 = h / 6.0;
    for (int i = 0; i < m; i++) w->z1[i] = w->z[i] + h6 * (KV(w, 0, i) + 2.0 * KV(w, 1, i) + 2.0 * KV(w, 2, i) + KV(w, 3, i));
}

/* the step compiled for the common sizes (8 and 16 neurons: 4 and 8 modules) with n a constant,
   so its short loops unroll (the same operations: the same numbers), and for any size */
static __attribute__((noinline)) void net_step4_8(Net *w, v4 h) { net_step4_impl(w, 8, 16, h); }
static __attribute__((noinline)) void net_step4_16(Net *w, v4 h) { net_step4_impl(w, 16, 32, h); }
static __attribute__((noinline)) void net_step4_any(Net *w, v4 h) { net_step4_impl(w, w->n, w->m, h); }

static void net_step4(Net *w, v4 h) {
    if (w->n == 8 && w->m == 16)
        net_step4_8(w, h);
    else if (w->n == 16 && w->m == 32)
        net_step4_16(w, h);
    else
        net_step4_any(w, h);
}

static double net_first_kink(const Net *w, int l, double h, double s_min) {
    double best = 2.0;
    for (int i = 0; i < w->n; i++) {
        double x0 = w->z[i][l];
        if ((x0 > 0.0) == (w->z1[i][l] > 0.0)) continue;
        double d1 = h * KV(w, 0, i)[l], d23 = h * (KV(w, 1, i)[l] + KV(w, 2, i)[l]), d4 = h * KV(w, 3, i)[l];
        int pos0 = x0 > 0.0;
        double lo_s = 0.0, hi_s = 1.0;
        for (int it = 0; it < 40; it++) {
            double sm = 0.5 * (lo_s + hi_s), b1, b2, b4;
            dense_weights(sm, &b1, &b2, &b4);
            if (((x0 + b1 * d1 + b2 * d23 + b4 * d4) > 0.0) == pos0)
                lo_s = sm;
            else
                hi_s = sm;
        }
        if (s_min < hi_s && hi_s < best) best = hi_s;
    }
    return best;
}

static void net_record(const Net *w, int l, double *oz, double *ov) {
    const int n = w->n, nj = w->nj;
    for (int i = 0; i < w->m; i++) oz[i] = w->z[i][l];
    for (int k = 0; k < nj; k++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++) {
            double g = w->O[k * n + j][l];
            if (g != 0.0) {
                double xj = w->z[j][l];
                acc += g * (xj > 0.0 ? xj : 0.0);
            }
        }
        ov[k] = acc;
    }
}

static int net_group(const double *rows, int row_len, const double *z0, int m, double dt, long n_rec, long steps_per_rec,
                     double *out_z, double *out_v, long b0, int nl) {
    Net w;
    const double *r0 = rows + b0 * row_len;
    w.n = (int)r0[0];
    w.nj = (int)r0[1];
    w.m = m;
    const int n = w.n, nj = w.nj, T = (int)(n_rec + 1);
    size_t v = sizeof(v4);
    w.tau1 = alloc(v * n);
    w.tau2 = alloc(v * n);
    w.b = alloc(v * n);
    w.s = alloc(v * n);
    w.C = alloc(v * n * n);
    w.F = alloc(v * (n * nj + 1));
    w.O = alloc(v * (nj * n + 1));
    w.z = alloc(v * m);
    w.z1 = alloc(v * m);
    w.K = alloc(v * 5 * m);
    w.cj = alloc(sizeof(int) * (n * n + 1));
    w.nc = alloc(sizeof(int) * n);
    w.fk = alloc(sizeof(int) * (n * nj + 1));
    w.nf = alloc(sizeof(int) * n);
    int fail = !(w.tau1 && w.tau2 && w.b && w.s && w.C && w.F && w.O && w.z && w.z1 && w.K && w.cj && w.nc && w.fk && w.nf);
    if (!fail) {
        const int o_tr = 2, o_ta = o_tr + n, o_b = o_ta + n, o_s = o_b + n, o_c = o_s + n, o_f = o_c + n * n, o_o = o_f + n * nj;
        for (int l = 0; l < NL; l++) {
            long bb = b0 + (l < nl ? l : 0);
            const double *row = rows + bb * row_len;
            for (int i = 0; i < n; i++) {
                w.tau1[i][l] = row[o_tr + i];
                w.tau2[i][l] = row[o_ta + i];
                w.b[i][l] = row[o_b + i];
                w.s[i][l] = row[o_s + i];
            }
            for (int i = 0; i < n * n; i++) w.C[i][l] = row[o_c + i];
            for (int i = 0; i < n * nj; i++) w.F[i][l] = row[o_f + i];
            for (int i = 0; i < nj * n; i++) w.O[i][l] = row[o_o + i];
            for (int i = 0; i < m; i++) w.z[i][l] = z0[bb * m + i];
        }
        for (int i = 0; i < n; i++) {
            w.nc[i] = w.nf[i] = 0;
            for (int j = 0; j < n; j++) {
                int nz = 0;
                for (int l = 0; l < NL; l++) nz |= w.C[i * n + j][l] != 0.0;
                if (nz) w.cj[i * n + w.nc[i]++] = j;
            }
            for (int k = 0; k < nj; k++) {
                int nz = 0;
                for (int l = 0; l < NL; l++) nz |= w.F[i * nj + k][l] != 0.0;
                if (nz) w.fk[i * nj + w.nf[i]++] = k;
            }
        }
        /* lanes step asynchronously, as the rollouts' (the networks are autonomous: a lane's
           numbers do not depend on the step the others are on) */
        const long total = n_rec * steps_per_rec;
        double hl[NL], h1[NL];
        long taken[NL];
        int ev[NL], mode[NL], act[NL], any = 0;
        for (int l = 0; l < NL; l++) {
            hl[l] = h1[l] = dt;
            ev[l] = 0;
            mode[l] = TRY;
            taken[l] = 0;
            act[l] = l < nl && total > 0;
            any |= act[l];
        }
        for (int l = 0; l < nl; l++) {
            net_record(&w, l, out_z + ((b0 + l) * T) * m, out_v + ((b0 + l) * T) * nj);
            if (total == 0)
                for (long r = 1; r < T; r++) net_record(&w, l, out_z + ((b0 + l) * T + r) * m, out_v + ((b0 + l) * T + r) * nj);
        }
        while (any) {
            v4 hv;
            for (int l = 0; l < NL; l++) hv[l] = mode[l] == FORCED ? h1[l] : hl[l];
            net_step4(&w, hv);
            any = 0;
            for (int l = 0; l < NL; l++) {
                if (!act[l]) continue;
                int done = 0;
                if (mode[l] == FORCED) {
                    for (int i = 0; i < m; i++) w.z[i][l] = w.z1[i][l];
                    hl[l] -= h1[l];
                    ev[l]++;
                    mode[l] = TRY;
                } else {
                    double s = net_first_kink(&w, l, hl[l], 1e-9 / hl[l]);
                    if (s > 1.0 || ev[l] == 2 * n) {
                        for (int i = 0; i < m; i++) w.z[i][l] = w.z1[i][l];
                        done = 1;
                    } else {
                        h1[l] = s * hl[l];
                        mode[l] = FORCED;
                    }
                }
                if (done) {
                    taken[l]++;
                    if (taken[l] % steps_per_rec == 0) {
                        long r = taken[l] / steps_per_rec;
                        net_record(&w, l, out_z + ((b0 + l) * T + r) * m, out_v + ((b0 + l) * T + r) * nj);
                    }
                    if (taken[l] == total) {
                        act[l] = 0;
                        continue;
                    }
                    hl[l] = h1[l] = dt;
                    ev[l] = 0;
                    mode[l] = TRY;
                }
                any = 1;
            }
        }
    }
    void *ps[] = {w.tau1, w.tau2, w.b, w.s, w.C, w.F, w.O, w.z, w.z1, w.K, w.cj, w.nc, w.fk, w.nf};
    for (size_t i = 0; i < sizeof ps / sizeof ps[0]; i++) free(ps[i]);
    return fail;
}

/* The networks of a batch alone (mubot.sim.lanes.integrate_network): rows (B, row_len) of one
   network size, z0 (B, m); records into out_z (B, n_rec + 1, m) and out_v (B, n_rec + 1, nj). */
int mubot_lanes_networks(int B, const double *rows, int row_len, const double *z0, int m, double dt, long n_rec,
                         long steps_per_rec, double *out_z, double *out_v) {
    for (long b0 = 0; b0 < B; b0 += NL) {
        int nl = B - b0 < NL ? (int)(B - b0) : NL;
        if (net_group(rows, row_len, z0, m, dt, n_rec, steps_per_rec, out_z, out_v, b0, nl)) return 1;
    }
    return 0;
}
