/* A hand-vectorised C reference of the fpijax closed loop for the two-mass plant
 * (SPEC §1-§4), written from SPEC.md alone, as a performance peer for throughput.py.
 *
 * Structure of arrays; grid points in SIMD lanes (`#pragma omp simd`, glibc's vector asin
 * and sin from libmvec); blocks of BL points spread over cores with OpenMP. Compiled on the
 * fly by c_reference.py with
 *
 *     gcc -O3 -march=native -mprefer-vector-width=512 -ffast-math -fno-finite-math-only
 *         -fopenmp -shared -fPIC
 *
 * Compile-time switches (the wrapper builds one library per combination it needs):
 *   FRICTION       1: the exact plant's b1, b2 (SPEC §1); 0: frictionless plant (b1 = b2 = 0
 *                  assumed, the benchmark's case and the issue's reference).
 *   SUBSTEPS       RK4 substeps per control cycle (SPEC §3; default 4), unrolled.
 *   RESPONSE_START 0: r_real is the cycle average of q2'''' (SPEC §3 step 7, the default);
 *                  1: the instantaneous q2''''(s_n, Q_n) (`controller.response: start`).
 *
 * Choices where SPEC leaves room (the same as fpijax's, so that summaries compare):
 *   - ∠_D of two scalars is |arcsin(a/D) − arcsin(b/D)|, equal to SPEC §4's
 *     2·atan2(|â − b̂|, |â + b̂|) for scalar signals; the law's angle coordinates θ(r_real,n),
 *     θ(r_def,n) are the metric's, computed once.
 *   - overflow counts the counted cycles in which an input of the rotation (r_des,n,
 *     r_real,n−1, r_def,n−1) was clipped; the metrics clip silently.
 *   - Newton for the initial elongation takes a fixed 60 steps from F2/k1.
 *   - A point whose end state, force or r_def is not finite, or whose |e0| exceeds
 *     error_limit, freezes (SPEC §4); its summaries cover the cycles before.
 *
 * Units SI (m, kg, s, N), angles in rad.
 */
#include <math.h>
#include <stdint.h>
#include <float.h>

/* glibc's <math.h> declares the libmvec variants only under __FAST_MATH__, which
 * -fno-finite-math-only (kept so that the divergence test sees inf and NaN) undefines;
 * declare the two this loop uses. */
#pragma omp declare simd notinbranch
extern double asin(double);
#pragma omp declare simd notinbranch
extern double sin(double);

#ifndef FRICTION
#define FRICTION 1
#endif
#ifndef SUBSTEPS
#define SUBSTEPS 4
#endif
#ifndef RESPONSE_START
#define RESPONSE_START 0
#endif
#define BL 64 /* points per block: 8 AVX-512 vectors of float64 */
#define CLIP (1.0 - 1e-12)
#define ALIGN __attribute__((aligned(64)))

/* Plant columns of the (11, P) parameter array, model columns of the 9-vector. */
enum { M1, M2, K1, K2, KC, K6, EPS, L1, L2, B1, B2, NPLANT };
/* Nominal (van der Pol) and controller vectors. */
enum { NM, NK, NA, NMU, NX0, NV0, NSHIFT };
enum { DT, LAM, D_, DQ, START, ERROR_LIMIT, T_SKIP, NCTRL };
/* Float summary rows of fout (9, P); iout (2, P) holds overflow, diverged. */
enum { SD_MAX, SD_RMS, SQ_MAX, SQ_RMS, E_MAX, E_RMS, F_MAX, PH_MAX, T_DIV, NFOUT };

static inline int64_t is_fin(double x) { return (int64_t)(fabs(x) <= DBL_MAX); }

/* Spring 1 force F1(Δ) = k1 Δ + (kc − k1) σ − k6 σ⁶, σ = ½(Δ − √(Δ²+ε²)). */
static inline double spring1(double d, double k1, double dk, double k6, double eps2) {
    double sig = 0.5 * (d - sqrt(d * d + eps2));
    double s2 = sig * sig;
    return k1 * d + dk * sig - k6 * (s2 * s2 * s2);
}

/* Newton for F1(Δ) = target from target/k1, scalar (once per point). */
static double equilibrium(double target, double k1, double dk, double k6, double eps2) {
    double d = target / k1;
    for (int it = 0; it < 60; ++it) {
        double r = sqrt(d * d + eps2);
        double sig = 0.5 * (d - r), dsig = 0.5 * (1.0 - d / r);
        double s4 = sig * sig * sig * sig;
        double f = k1 * d + dk * sig - k6 * s4 * sig * sig - target;
        double df = k1 + dk * dsig - 6.0 * k6 * s4 * sig * dsig;
        d -= f / df;
    }
    return d;
}

/* Run P points for n_cycles control cycles and write their summaries.
/* Everything the points of a run share (the model, the controller, the nominal's keys). */
typedef struct {
    double dt, h, lam, D, Dq, elim, c4, c3, c2, c1, c0;
    double mm1, mm2, mk1, mk2, mdk, mk6, meps2, ml1, ml2, mslope; /* frictionless model */
    double shift;
} Shared;

/* One block of BL points: plant parameters and the loop's carry, structure of arrays. */
typedef struct {
    double m1[BL] ALIGN, m2[BL] ALIGN, k1[BL] ALIGN, k2[BL] ALIGN, dk[BL] ALIGN;
    double k6[BL] ALIGN, eps2[BL] ALIGN, l1[BL] ALIGN, l2[BL] ALIGN;
#if FRICTION
    double b1[BL] ALIGN, b2[BL] ALIGN;
#endif
    double q1[BL] ALIGN, q2[BL] ALIGN, v1[BL] ALIGN, v2[BL] ALIGN; /* s_n */
    double Qp[BL] ALIGN;                 /* Q_{n-1} */
    double y2[BL] ALIGN, y3[BL] ALIGN;   /* 2nd and 3rd derivative of q2 at s_n, Q_{n-1} */
    double E[BL] ALIGN;                  /* integrated error */
    double thr[BL] ALIGN, thf[BL] ALIGN; /* θ(r_real,n-1), θ(r_def,n-1) */
    int64_t clipped[BL] ALIGN;           /* either was clipped */
    int64_t frozen[BL] ALIGN, cnt[BL] ALIGN, ovf[BL] ALIGN;
    double sd_sq[BL] ALIGN, sd_mx[BL] ALIGN, sq_sq[BL] ALIGN, sq_mx[BL] ALIGN;
    double e_sq[BL] ALIGN, e_mx[BL] ALIGN, f_mx[BL] ALIGN, ph_mx[BL] ALIGN, tdiv[BL] ALIGN;
} Block;

/* x with |x| ≥ D clipped to CLIP·D (SPEC §3 step 4). */
#define CLIPPED(x, D) (fabs(x) >= (D) ? copysign(CLIP * (D), (x)) : (x))

/* One control cycle (SPEC §3 steps 1-7, §4) of the BL points of a block, in SIMD lanes.
 * (x, v, n2, n3, n4): the nominal oscillator's state and derivatives at t_n, shared.
 * `adapting` is a compile-time constant at each call, so that no lane selects on it. */
static inline __attribute__((always_inline)) void cycle(Block *restrict B,
                                                        const Shared *restrict S, double x,
                                                        double v, double n2, double n3,
                                                        double n4, double t, int64_t in_window,
                                                        const int adapting) {
    const double dt = S->dt, h = S->h, D = S->D, Dq = S->Dq;
#pragma omp simd
    for (int j = 0; j < BL; ++j) {
        const double Q1 = B->q1[j], Q2 = B->q2[j], V1 = B->v1[j], V2 = B->v2[j];
        const double l1 = B->l1[j], l2 = B->l2[j], k1 = B->k1[j], k2 = B->k2[j];
        const double dk = B->dk[j], k6 = B->k6[j], eps2 = B->eps2[j];
        const double m1 = B->m1[j], m2 = B->m2[j];
#if FRICTION
        const double b1 = B->b1[j], b2 = B->b2[j];
#endif
        /* 1-2. Errors against the carried measurement (y0 = q2, y1 = v2). */
        const double e0 = (l2 + S->shift + x) - Q2;
        const double e1 = v - V2, e2 = n2 - B->y2[j], e3 = n3 - B->y3[j];
        /* 3. Kinematic block. */
        const double rdes =
            n4 + S->c4 * e3 + S->c3 * e2 + S->c2 * e1 + S->c1 * e0 + S->c0 * B->E[j];
        /* 4. Rotation in angle coordinates: θ(x) = asin(x/D) (libmvec asin, sin). */
        double rdef = rdes, phi = 0.0;
        int64_t over = 0;
        if (adapting) {
            const double thdes = asin(CLIPPED(rdes, D) / D);
            rdef = D * sin(B->thf[j] + S->lam * (thdes - B->thr[j]));
            phi = thdes - B->thr[j];
            over = (int64_t)(fabs(rdes) >= D) | B->clipped[j];
        }
        /* 5. Force need of the frictionless model, Q̂ = a + b·r. */
        double d1 = Q1 - Q2 - S->ml1, w = V1 - V2;
        double r = sqrt(d1 * d1 + S->meps2);
        double sig = 0.5 * (d1 - r), dsig = 0.5 * (1.0 - d1 / r);
        const double ddsig = -0.5 * S->meps2 / (r * r * r);
        double s4 = sig * sig * sig * sig;
        double f = S->mk1 * d1 + S->mdk * sig - S->mk6 * s4 * sig * sig;
        double df = S->mk1 + S->mdk * dsig - 6.0 * S->mk6 * s4 * sig * dsig;
        const double ddf =
            S->mdk * ddsig - 6.0 * S->mk6 * s4 * (5.0 * dsig * dsig + sig * ddsig);
        const double acc2 = (f - S->mk2 * (Q2 - S->ml2)) / S->mm2;
        const double na = f + S->mm1 * (acc2 + (S->mk2 * acc2 - ddf * w * w) / df);
        const double nb = S->mslope / df;
        const double Q = na + nb * rdef;
        /* 6. Plant: RK4 in SUBSTEPS steps under the held Q. */
        double s1 = Q1, s2 = Q2, s3 = V1, s4v = V2;
#if FRICTION
#define LINK(W1, W2) +b1 * ((W1) - (W2))
#define WALL(W2) -b2 * (W2)
#else
#define LINK(W1, W2)
#define WALL(W2)
#endif
#define FIELD(P1, P2, W1, W2, A1, A2)                                               \
    do {                                                                            \
        const double fl = spring1((P1) - (P2) - l1, k1, dk, k6, eps2) LINK(W1, W2); \
        A1 = (Q - fl) / m1;                                                         \
        A2 = (fl - k2 * ((P2) - l2) WALL(W2)) / m2;                                 \
    } while (0)
#pragma GCC unroll 16
        for (int k = 0; k < SUBSTEPS; ++k) {
            double ka1, ka2, kb1, kb2, kc1, kc2, kd1, kd2;
            FIELD(s1, s2, s3, s4v, ka1, ka2);
            const double p1 = s1 + 0.5 * h * s3, p2 = s2 + 0.5 * h * s4v;
            const double w1 = s3 + 0.5 * h * ka1, w2 = s4v + 0.5 * h * ka2;
            FIELD(p1, p2, w1, w2, kb1, kb2);
            const double r1 = s1 + 0.5 * h * w1, r2 = s2 + 0.5 * h * w2;
            const double u1 = s3 + 0.5 * h * kb1, u2 = s4v + 0.5 * h * kb2;
            FIELD(r1, r2, u1, u2, kc1, kc2);
            const double z1 = s1 + h * u1, z2 = s2 + h * u2;
            const double o1 = s3 + h * kc1, o2 = s4v + h * kc2;
            FIELD(z1, z2, o1, o2, kd1, kd2);
            s1 += (h / 6.0) * (s3 + 2.0 * w1 + 2.0 * u1 + o1);
            s2 += (h / 6.0) * (s4v + 2.0 * w2 + 2.0 * u2 + o2);
            s3 += (h / 6.0) * (ka1 + 2.0 * kb1 + 2.0 * kc1 + kd1);
            s4v += (h / 6.0) * (ka2 + 2.0 * kb2 + 2.0 * kc2 + kd2);
        }
        /* 7. Measurement at s_{n+1} under Q_n (also the next cycle's), realized response. */
        d1 = s1 - s2 - l1;
        w = s3 - s4v;
        r = sqrt(d1 * d1 + eps2);
        sig = 0.5 * (d1 - r);
        dsig = 0.5 * (1.0 - d1 / r);
        s4 = sig * sig * sig * sig;
        f = k1 * d1 + dk * sig - k6 * s4 * sig * sig;
        df = k1 + dk * dsig - 6.0 * k6 * s4 * sig * dsig;
#if FRICTION
        const double a1n = (Q - f - b1 * w) / m1;
        const double a2n = (f + b1 * w - k2 * (s2 - l2) - b2 * s4v) / m2;
        const double y3n = (df * w + b1 * (a1n - a2n) - k2 * s4v - b2 * a2n) / m2;
        /* y3 is affine in the held force, slope b1/(m1 m2): y3(s_n, Q_n). */
        const double y3s = B->y3[j] + b1 / (m1 * m2) * (Q - B->Qp[j]);
#else
        const double a2n = (f - k2 * (s2 - l2)) / m2;
        const double y3n = (df * w - k2 * s4v) / m2;
        const double y3s = B->y3[j];
#endif
#if RESPONSE_START
        double rreal;
        { /* the 4th derivative of q2 at (s_n, Q_n) */
            const double dd = Q1 - Q2 - l1, ww = V1 - V2;
            const double rr = sqrt(dd * dd + eps2);
            const double sg = 0.5 * (dd - rr), dsg = 0.5 * (1.0 - dd / rr);
            const double ddsg = -0.5 * eps2 / (rr * rr * rr);
            const double g4 = sg * sg * sg * sg;
            const double F = k1 * dd + dk * sg - k6 * g4 * sg * sg;
            const double dF = k1 + dk * dsg - 6.0 * k6 * g4 * sg * dsg;
            const double ddF = dk * ddsg - 6.0 * k6 * g4 * (5.0 * dsg * dsg + sg * ddsg);
#if FRICTION
            const double A1 = (Q - F - b1 * ww) / m1;
            const double A2 = (F + b1 * ww - k2 * (Q2 - l2) - b2 * V2) / m2;
            const double dw = A1 - A2;
            const double J2 = (dF * ww + b1 * dw - k2 * V2 - b2 * A2) / m2;
            const double ddw = (-dF * ww - b1 * dw) / m1 - J2;
            rreal = (ddF * ww * ww + dF * dw + b1 * ddw - k2 * A2 - b2 * J2) / m2;
#else
            const double A1 = (Q - F) / m1;
            const double A2 = (F - k2 * (Q2 - l2)) / m2;
            rreal = (ddF * ww * ww + dF * (A1 - A2) - k2 * A2) / m2;
#endif
        }
        (void)y3s;
#else
        const double rreal = (y3n - y3s) / dt;
#endif
        /* Angle coordinates of r_real and r_def: the metric σ_d and the law's memory. */
        const double threal = asin(CLIPPED(rreal, D) / D);
        const double thdef = asin(CLIPPED(rdef, D) / D);
        const int64_t clip_now = (int64_t)(fabs(rreal) >= D) | (int64_t)(fabs(rdef) >= D);
        const double sd = fabs(threal - thdef);
        /* σ_q = ∠_Dq(Q_n, Q̂(s_n, r_real)). */
        const double Qr = na + nb * rreal;
        const double sq = fabs(asin(CLIPPED(Q, Dq) / Dq) - asin(CLIPPED(Qr, Dq) / Dq));
        /* Divergence (SPEC §4) and the summaries of the counted cycles. */
        const int64_t ok = is_fin(s1) & is_fin(s2) & is_fin(s3) & is_fin(s4v) & is_fin(Q) &
                           is_fin(rdef) & (int64_t)(fabs(e0) <= S->elim);
        const int64_t was = B->frozen[j];
        const int64_t fz = was | (ok ^ 1);
        const int64_t counted = (fz ^ 1) & in_window;
        B->tdiv[j] = (fz & (was ^ 1)) ? t : B->tdiv[j];
        B->frozen[j] = fz;
        B->cnt[j] += counted;
        B->ovf[j] += counted & over;
        B->sd_sq[j] += counted ? sd * sd : 0.0;
        B->sq_sq[j] += counted ? sq * sq : 0.0;
        B->e_sq[j] += counted ? e0 * e0 : 0.0;
        B->sd_mx[j] = (counted & (int64_t)(sd > B->sd_mx[j])) ? sd : B->sd_mx[j];
        B->sq_mx[j] = (counted & (int64_t)(sq > B->sq_mx[j])) ? sq : B->sq_mx[j];
        B->e_mx[j] = (counted & (int64_t)(fabs(e0) > B->e_mx[j])) ? fabs(e0) : B->e_mx[j];
        B->f_mx[j] = (counted & (int64_t)(fabs(Q) > B->f_mx[j])) ? fabs(Q) : B->f_mx[j];
        B->ph_mx[j] = (counted & (int64_t)(fabs(phi) > B->ph_mx[j])) ? fabs(phi) : B->ph_mx[j];
        /* The carry, frozen once diverged. */
        B->q1[j] = fz ? Q1 : s1;
        B->q2[j] = fz ? Q2 : s2;
        B->v1[j] = fz ? V1 : s3;
        B->v2[j] = fz ? V2 : s4v;
        B->Qp[j] = fz ? B->Qp[j] : Q;
        B->y2[j] = fz ? B->y2[j] : a2n;
        B->y3[j] = fz ? B->y3[j] : y3n;
        B->E[j] = fz ? B->E[j] : B->E[j] + dt * e0;
        B->thr[j] = fz ? B->thr[j] : threal;
        B->thf[j] = fz ? B->thf[j] : thdef;
        B->clipped[j] = fz ? B->clipped[j] : clip_now;
    }
}

/* Run P points for n_cycles control cycles and write their summaries.
 *
 * plant   (11, P) row-major: plant[k*P + i] is column k (m1 m2 k1 k2 kc k6 eps l1 l2 b1 b2)
 *         of point i.
 * model   9 values (m1 m2 k1 k2 kc k6 eps l1 l2), shared by all points.
 * nominal 7 values (m k a mu x0 v0 shift); c = (c4, c3, c2, c1, c0);
 * ctrl    (dt, lam, D, D_q, start, error_limit, t_skip).
 * fout    (9, P): sigma_d_max, sigma_d_rms, sigma_q_max, sigma_q_rms, error_max, error_rms,
 *         force_max, phi_max, t_diverged (NaN if none); iout (2, P): overflow, diverged.
 * Returns 0.
 */
int fpi_run(int64_t P, const double *plant, const double *model, const double *nominal,
            const double *c, const double *ctrl, int64_t n_cycles, int adaptive, int threads,
            double *fout, int64_t *iout) {
    const int64_t nblocks = (P + BL - 1) / BL;
    Shared S;
    S.dt = ctrl[DT];
    S.h = ctrl[DT] / SUBSTEPS;
    S.lam = ctrl[LAM];
    S.D = ctrl[D_];
    S.Dq = ctrl[DQ];
    S.elim = ctrl[ERROR_LIMIT];
    S.c4 = c[0], S.c3 = c[1], S.c2 = c[2], S.c1 = c[3], S.c0 = c[4];
    S.mm1 = model[0], S.mm2 = model[1], S.mk1 = model[2], S.mk2 = model[3];
    S.mdk = model[4] - model[2], S.mk6 = model[5], S.meps2 = model[6] * model[6];
    S.ml1 = model[7], S.ml2 = model[8], S.mslope = model[0] * model[1];
    S.shift = nominal[NSHIFT];
    const double t_skip = ctrl[T_SKIP];
    const int64_t start = (int64_t)ctrl[START];
    const double nm = nominal[NM], nk = nominal[NK], na2 = nominal[NA] * nominal[NA];
    const double nmu = nominal[NMU];

#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (int64_t b = 0; b < nblocks; ++b) {
        Block blk;
        Block *restrict B = &blk;
        double x = nominal[NX0], v = nominal[NV0]; /* the nominal oscillator, shared */
        for (int j = 0; j < BL; ++j) {
            int64_t i = b * BL + j;
            if (i >= P) i = P - 1; /* pad the last block with copies of the last point */
            B->m1[j] = plant[M1 * P + i];
            B->m2[j] = plant[M2 * P + i];
            B->k1[j] = plant[K1 * P + i];
            B->k2[j] = plant[K2 * P + i];
            B->dk[j] = plant[KC * P + i] - B->k1[j];
            B->k6[j] = plant[K6 * P + i];
            B->eps2[j] = plant[EPS * P + i] * plant[EPS * P + i];
            B->l1[j] = plant[L1 * P + i];
            B->l2[j] = plant[L2 * P + i];
#if FRICTION
            B->b1[j] = plant[B1 * P + i];
            B->b2[j] = plant[B2 * P + i];
#endif
            /* SPEC §1 initial state: on the nominal, spring forces balanced. */
            const double yq = B->l2[j] + S.shift + x;
            const double d1 = equilibrium(B->k2[j] * (yq - B->l2[j]), B->k1[j], B->dk[j],
                                          B->k6[j], B->eps2[j]);
            B->q2[j] = yq;
            B->q1[j] = yq + B->l1[j] + d1;
            B->v1[j] = B->v2[j] = v;
            B->Qp[j] = 0.0;
            B->E[j] = 0.0;
            B->thr[j] = B->thf[j] = 0.0;
            B->clipped[j] = B->frozen[j] = B->cnt[j] = B->ovf[j] = 0;
            B->sd_sq[j] = B->sq_sq[j] = B->e_sq[j] = 0.0;
            B->sd_mx[j] = B->sq_mx[j] = B->e_mx[j] = B->f_mx[j] = B->ph_mx[j] = 0.0;
            B->tdiv[j] = NAN;
        }
        /* Measurement at s_0 under Q_{-1} = 0: y2, y3. */
#pragma omp simd
        for (int j = 0; j < BL; ++j) {
            const double d1 = B->q1[j] - B->q2[j] - B->l1[j], w = B->v1[j] - B->v2[j];
            const double r = sqrt(d1 * d1 + B->eps2[j]);
            const double sig = 0.5 * (d1 - r), dsig = 0.5 * (1.0 - d1 / r);
            const double s4 = sig * sig * sig * sig;
            const double f = B->k1[j] * d1 + B->dk[j] * sig - B->k6[j] * s4 * sig * sig;
            const double df = B->k1[j] + B->dk[j] * dsig - 6.0 * B->k6[j] * s4 * sig * dsig;
#if FRICTION
            const double a1 = (0.0 - f - B->b1[j] * w) / B->m1[j];
            const double a2 =
                (f + B->b1[j] * w - B->k2[j] * (B->q2[j] - B->l2[j]) - B->b2[j] * B->v2[j]) /
                B->m2[j];
            B->y3[j] = (df * w + B->b1[j] * (a1 - a2) - B->k2[j] * B->v2[j] - B->b2[j] * a2) /
                       B->m2[j];
#else
            const double a2 = (f - B->k2[j] * (B->q2[j] - B->l2[j])) / B->m2[j];
            B->y3[j] = (df * w - B->k2[j] * B->v2[j]) / B->m2[j];
#endif
            B->y2[j] = a2;
        }

        for (int64_t n = 0; n < n_cycles; ++n) {
            const double t = (double)n * S.dt;
            /* Nominal derivatives at t_n: Lie derivatives of the oscillator (SPEC §2). */
            const double gap = x * x - na2;
            const double n2 = -(nmu * gap * v + nk * x) / nm;
            const double n3 = -(nmu * (2.0 * x * v * v + gap * n2) + nk * v) / nm;
            const double n4 =
                -(nmu * (2.0 * v * v * v + 6.0 * x * v * n2 + gap * n3) + nk * n2) / nm;
            const int64_t in_window = t >= t_skip;
            if (adaptive && n >= start)
                cycle(B, &S, x, v, n2, n3, n4, t, in_window, 1);
            else
                cycle(B, &S, x, v, n2, n3, n4, t, in_window, 0);
            /* Advance the nominal oscillator by one cycle: RK4, the plant's substeps. */
            const double hh = S.h;
            for (int k = 0; k < SUBSTEPS; ++k) {
#define VDP(X, V) (-(nmu * ((X) * (X) - na2) * (V) + nk * (X)) / nm)
                const double a1 = VDP(x, v);
                const double xa = x + 0.5 * hh * v, va = v + 0.5 * hh * a1;
                const double a2 = VDP(xa, va);
                const double xb = x + 0.5 * hh * va, vb = v + 0.5 * hh * a2;
                const double a3 = VDP(xb, vb);
                const double xc = x + hh * vb, vc = v + hh * a3;
                const double a4 = VDP(xc, vc);
                x += (hh / 6.0) * (v + 2.0 * va + 2.0 * vb + vc);
                v += (hh / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            }
        }
        for (int j = 0; j < BL; ++j) {
            const int64_t i = b * BL + j;
            if (i >= P) break;
            const int some = B->cnt[j] > 0;
            const double nc = some ? (double)B->cnt[j] : 1.0;
            fout[SD_MAX * P + i] = some ? B->sd_mx[j] : NAN;
            fout[SD_RMS * P + i] = some ? sqrt(B->sd_sq[j] / nc) : NAN;
            fout[SQ_MAX * P + i] = some ? B->sq_mx[j] : NAN;
            fout[SQ_RMS * P + i] = some ? sqrt(B->sq_sq[j] / nc) : NAN;
            fout[E_MAX * P + i] = some ? B->e_mx[j] : NAN;
            fout[E_RMS * P + i] = some ? sqrt(B->e_sq[j] / nc) : NAN;
            fout[F_MAX * P + i] = some ? B->f_mx[j] : NAN;
            fout[PH_MAX * P + i] = some ? B->ph_mx[j] : NAN;
            fout[T_DIV * P + i] = B->tdiv[j];
            iout[0 * P + i] = B->ovf[j];
            iout[1 * P + i] = B->frozen[j];
        }
    }
    return 0;
}

/* The number of threads OpenMP uses by default (OMP_NUM_THREADS, else the cores). */
int fpi_max_threads(void) {
#ifdef _OPENMP
    extern int omp_get_max_threads(void);
    return omp_get_max_threads();
#else
    return 1;
#endif
}
