/* A hand-vectorised C peer of fpijax's closed loop for the planar two-link arm (two joint
 * torques, two outputs q1, q2, relative order 2), written from the method's description
 * alone, as a performance peer for throughput.py, in the style of c_reference.c:
 * structure of arrays, grid points in SIMD lanes (`#pragma omp simd`, glibc's vector sin,
 * cos, asin-free atan2 from libmvec), blocks of BL points spread over cores with OpenMP.
 * Compiled on the fly by c_plants.py.
 *
 *     M(q)·q'' = Q − n(q, q'),   n = c(q, q') + g(q) + (b1·w1, b2·w2)
 *     M11 = (m1 + m2) a1² + m2 a2² + 2 m2 a1 a2 cos q2,  M12 = m2 a2² + m2 a1 a2 cos q2,
 *     M22 = m2 a2²,  h = m2 a1 a2 sin q2,
 *     c = (−h (2 w1 w2 + w2²), h w1²),
 *     g = ((m1 + m2) g a1 cos q1 + m2 g a2 cos(q1 + q2), m2 g a2 cos(q1 + q2)).
 *
 * The model's force need is Q̂(s, r) = M(q)·r + n(q, q') (closed form). The adaptive law is
 * the rotation of the augmented 3-vectors A(x) = (x, √(D² − |x|²)) in the plane of
 * A(r_real,n−1) and A(r_des,n) by λ times their angle (a generalised Rodrigues formula,
 * Gram–Schmidt twice, the identity where the two are parallel to 1e-13), applied to
 * A(r_def,n−1); ∠ is 2·atan2(|u − w|, |u + w|). Choices as fpijax's, so that summaries
 * compare: the error is max_i |e0,i|, the force max_i |Q_i|; a point whose end state,
 * force or r_def is not finite, or whose error exceeds error_limit, freezes.
 */
#include <math.h>
#include <stdint.h>
#include <float.h>

#pragma omp declare simd notinbranch
extern double sin(double);
#pragma omp declare simd notinbranch
extern double cos(double);
#pragma omp declare simd notinbranch
extern double atan2(double, double);

#ifndef SUBSTEPS
#define SUBSTEPS 4
#endif
#define BL 64
#define CLIP (1.0 - 1e-12)
#define PARALLEL 1e-13
#define ALIGN __attribute__((aligned(64)))

enum { M1, M2, A1, A2, GR, B1, B2, NP };
enum { DT, LAM, D_, DQ, START, ERROR_LIMIT, T_SKIP, NCTRL };
enum { SD_MAX, SD_RMS, SQ_MAX, SQ_RMS, E_MAX, E_RMS, F_MAX, PH_MAX, T_DIV, NFOUT };

static inline int64_t is_fin(double x) { return (int64_t)(fabs(x) <= DBL_MAX); }

typedef struct {
    double m1[BL] ALIGN, m2[BL] ALIGN, a1[BL] ALIGN, a2[BL] ALIGN, g[BL] ALIGN, b1[BL] ALIGN;
    double b2[BL] ALIGN;
    double q1[BL] ALIGN, q2[BL] ALIGN, w1[BL] ALIGN, w2[BL] ALIGN;
    double E1[BL] ALIGN, E2[BL] ALIGN;
    double rr1[BL] ALIGN, rr2[BL] ALIGN, rf1[BL] ALIGN, rf2[BL] ALIGN; /* r_real,n−1, r_def,n−1 */
    int64_t frozen[BL] ALIGN, cnt[BL] ALIGN, ovf[BL] ALIGN, ovq[BL] ALIGN;
    double sd_sq[BL] ALIGN, sd_mx[BL] ALIGN, sq_sq[BL] ALIGN, sq_mx[BL] ALIGN;
    double e_sq[BL] ALIGN, e_mx[BL] ALIGN, f_mx[BL] ALIGN, ph_mx[BL] ALIGN, tdiv[BL] ALIGN;
} Block;

typedef struct {
    double dt, h, lam, D, Dq, elim, c2, c1, c0, one;
    double model[NP];
} Shared;

/* M(q) and n(q, w): returned by value (no address-taken locals in the SIMD loop). */
typedef struct { double m11, m12, m22, n1, n2; } Dyn;

static inline Dyn dynamics(double q1, double q2, double w1, double w2, double pm1,
                           double pm2, double pa1, double pa2, double pg, double pb1,
                           double pb2, double one) {
    Dyn d;
    /* sin x as sin(x·one), one = 1 at run time: GCC would otherwise merge sin x and cos x
     * into a sincos call, which has no vector variant (and the loop would stay scalar). */
    const double c1 = cos(q1), s2 = sin(q2 * one), c2 = cos(q2);
    const double c12 = c1 * c2 - sin(q1 * one) * s2;
    const double m2a2 = pm2 * pa2 * pa2, m2a12 = pm2 * pa1 * pa2;
    d.m11 = (pm1 + pm2) * pa1 * pa1 + m2a2 + 2.0 * m2a12 * c2;
    d.m12 = m2a2 + m2a12 * c2;
    d.m22 = m2a2;
    const double h = m2a12 * s2;
    const double g2 = pm2 * pg * pa2 * c12;
    const double g1 = (pm1 + pm2) * pg * pa1 * c1 + g2;
    d.n1 = -h * (2.0 * w1 * w2 + w2 * w2) + g1 + pb1 * w1;
    d.n2 = h * w1 * w1 + g2 + pb2 * w2;
    return d;
}

/* The accelerations q'' = M⁻¹(Q − n) by Cramer's rule. */
typedef struct { double a1, a2; } Acc;

#define PARS(P) P##m1, P##m2, P##a1, P##a2, P##g, P##b1, P##b2
static inline Acc field(double q1, double q2, double w1, double w2, double Q1, double Q2,
                        double pm1, double pm2, double pa1, double pa2, double pg, double pb1,
                        double pb2, double one) {
    const Dyn d = dynamics(q1, q2, w1, w2, pm1, pm2, pa1, pa2, pg, pb1, pb2, one);
    const double r1 = Q1 - d.n1, r2 = Q2 - d.n2;
    const double det = d.m11 * d.m22 - d.m12 * d.m12;
    Acc a = {(d.m22 * r1 - d.m12 * r2) / det, (d.m11 * r2 - d.m12 * r1) / det};
    return a;
}

typedef struct { double x, y, z; } V3; /* by value: no array in the SIMD loop */

static inline V3 v3(double x, double y, double z) { V3 v = {x, y, z}; return v; }
static inline double dot3(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline V3 axpy3(double s, V3 a, V3 b) { return v3(b.x + s * a.x, b.y + s * a.y, b.z + s * a.z); }

/* The augmented vector A(x) = (x, √(D² − |x|²)) of norm D, x clipped to CLIP·D in norm. */
static inline V3 augment(double x1, double x2, double D) {
    const double nrm = sqrt(x1 * x1 + x2 * x2);
    const double scale = nrm >= D ? CLIP * D / nrm : 1.0;
    const double n = nrm * scale;
    return v3(x1 * scale, x2 * scale, sqrt((D - n) * (D + n)));
}

static inline int64_t clips(double x1, double x2, double D) {
    return (int64_t)(sqrt(x1 * x1 + x2 * x2) >= D);
}

/* The angle between two vectors of equal norm, 2·atan2(|u − w|, |u + w|). */
static inline double angle(V3 u, V3 w) {
    const V3 d = axpy3(-1.0, w, u), s = axpy3(1.0, w, u);
    return 2.0 * atan2(sqrt(dot3(d, d)), sqrt(dot3(s, s)));
}

static inline __attribute__((always_inline)) void cycle(Block *restrict B,
                                                        const Shared *restrict S,
                                                        const double *restrict nom, double t,
                                                        int64_t in_window, const int adapting) {
    const double D = S->D, Dq = S->Dq, h = S->h, dt = S->dt, one = S->one;
    /* The nominal's values as scalars before the SIMD loop (GCC vectorises no loop that
     * reads them through the pointer). */
    const double nq1 = nom[0], nq2 = nom[1], nw1 = nom[2], nw2 = nom[3];
    const double na1 = nom[4], na2 = nom[5];
    const double mm1 = S->model[M1], mm2 = S->model[M2], ma1 = S->model[A1];
    const double ma2 = S->model[A2], mg = S->model[GR], mb1 = S->model[B1], mb2 = S->model[B2];
#pragma omp simd
    for (int j = 0; j < BL; ++j) {
        const double pm1 = B->m1[j], pm2 = B->m2[j], pa1 = B->a1[j], pa2 = B->a2[j];
        const double pg = B->g[j], pb1 = B->b1[j], pb2 = B->b2[j];
        const double Q1s = B->q1[j], Q2s = B->q2[j], W1 = B->w1[j], W2 = B->w2[j];
        /* Errors (y = q, y' = w) and the kinematic block, per joint. */
        const double e01 = nq1 - Q1s, e02 = nq2 - Q2s;
        const double e11 = nw1 - W1, e12 = nw2 - W2;
        const double rd1 = na1 + S->c2 * e11 + S->c1 * e01 + S->c0 * B->E1[j];
        const double rd2 = na2 + S->c2 * e12 + S->c1 * e02 + S->c0 * B->E2[j];
        double rf1 = rd1, rf2 = rd2, phi = 0.0;
        int64_t over = 0;
        if (adapting) {
            const double R1 = B->rr1[j], R2 = B->rr2[j], F1p = B->rf1[j], F2p = B->rf2[j];
            over = clips(R1, R2, D) | clips(rd1, rd2, D) | clips(F1p, F2p, D);
            const V3 a = augment(R1, R2, D), bb = augment(rd1, rd2, D);
            const V3 c = augment(F1p, F2p, D);
            const V3 u = v3(a.x / D, a.y / D, a.z / D), w = v3(bb.x / D, bb.y / D, bb.z / D);
            const double full = angle(u, w);
            /* Gram–Schmidt twice, then the rotation (a generalised Rodrigues formula). */
            V3 v = axpy3(-dot3(u, w), u, w);
            v = axpy3(-dot3(u, v), u, v);
            const double vv = dot3(v, v);
            const int64_t defined = vv > PARALLEL * PARALLEL;
            const double inv = defined ? 1.0 / sqrt(defined ? vv : 1.0) : 0.0;
            v = v3(v.x * inv, v.y * inv, v.z * inv);
            const double uz = dot3(u, c), vz = dot3(v, c);
            const double al = S->lam * full, ca = cos(al) - 1.0, sa = sin(al * one);
            const double x1 = c.x + ca * (uz * u.x + vz * v.x) + sa * (uz * v.x - vz * u.x);
            const double x2 = c.y + ca * (uz * u.y + vz * v.y) + sa * (uz * v.y - vz * u.y);
            rf1 = defined ? x1 : c.x;
            rf2 = defined ? x2 : c.y;
            phi = full;
        }
        /* The model's force need Q̂ = M r + n at s_n. */
        const Dyn md = dynamics(Q1s, Q2s, W1, W2, PARS(m), one);
        const double m11 = md.m11, m12 = md.m12, m22 = md.m22, n1 = md.n1, n2 = md.n2;
        const double F1 = m11 * rf1 + m12 * rf2 + n1, F2 = m12 * rf1 + m22 * rf2 + n2;
        /* RK4 under the held torques. */
        double q1 = Q1s, q2 = Q2s, w1 = W1, w2 = W2;
#pragma GCC unroll 16
        for (int sub = 0; sub < SUBSTEPS; ++sub) {
            const Acc ka = field(q1, q2, w1, w2, F1, F2, PARS(p), one);
            const double ka1 = ka.a1, ka2 = ka.a2;
            const double p1 = q1 + 0.5 * h * w1, p2 = q2 + 0.5 * h * w2;
            const double u1 = w1 + 0.5 * h * ka1, u2 = w2 + 0.5 * h * ka2;
            const Acc kb = field(p1, p2, u1, u2, F1, F2, PARS(p), one);
            const double kb1 = kb.a1, kb2 = kb.a2;
            const double r1 = q1 + 0.5 * h * u1, r2 = q2 + 0.5 * h * u2;
            const double v1 = w1 + 0.5 * h * kb1, v2 = w2 + 0.5 * h * kb2;
            const Acc kc = field(r1, r2, v1, v2, F1, F2, PARS(p), one);
            const double kc1 = kc.a1, kc2 = kc.a2;
            const double z1 = q1 + h * v1, z2 = q2 + h * v2;
            const double o1 = w1 + h * kc1, o2 = w2 + h * kc2;
            const Acc kd = field(z1, z2, o1, o2, F1, F2, PARS(p), one);
            const double kd1 = kd.a1, kd2 = kd.a2;
            q1 += (h / 6.0) * (w1 + 2.0 * u1 + 2.0 * v1 + o1);
            q2 += (h / 6.0) * (w2 + 2.0 * u2 + 2.0 * v2 + o2);
            w1 += (h / 6.0) * (ka1 + 2.0 * kb1 + 2.0 * kc1 + kd1);
            w2 += (h / 6.0) * (ka2 + 2.0 * kb2 + 2.0 * kc2 + kd2);
        }
        /* The realized response (cycle average of q''), the metrics. */
        const double re1 = (w1 - W1) / dt, re2 = (w2 - W2) / dt;
        const double sd = angle(augment(re1, re2, D), augment(rf1, rf2, D));
        const double G1 = m11 * re1 + m12 * re2 + n1, G2 = m12 * re1 + m22 * re2 + n2;
        const double sq = angle(augment(F1, F2, Dq), augment(G1, G2, Dq));
        const int64_t ovq = (int64_t)(sqrt(F1 * F1 + F2 * F2) >= Dq) |
                            (int64_t)(sqrt(G1 * G1 + G2 * G2) >= Dq);
        /* Written as selects: fmax has no vector variant, and one call keeps GCC from
         * vectorising the whole loop. */
        const double err = fabs(e01) > fabs(e02) ? fabs(e01) : fabs(e02);
        const double fmx = fabs(F1) > fabs(F2) ? fabs(F1) : fabs(F2);
        const int64_t ok = is_fin(q1) & is_fin(q2) & is_fin(w1) & is_fin(w2) & is_fin(F1) &
                           is_fin(F2) & is_fin(rf1) & is_fin(rf2) & (int64_t)(err <= S->elim);
        const int64_t was = B->frozen[j];
        const int64_t fz = was | (ok ^ 1);
        const int64_t counted = (fz ^ 1) & in_window;
        B->tdiv[j] = (fz & (was ^ 1)) ? t : B->tdiv[j];
        B->frozen[j] = fz;
        B->cnt[j] += counted;
        B->ovf[j] += counted & over;
        B->ovq[j] += counted & ovq;
        B->sd_sq[j] += counted ? sd * sd : 0.0;
        B->sq_sq[j] += counted ? sq * sq : 0.0;
        B->e_sq[j] += counted ? err * err : 0.0;
        B->sd_mx[j] = (counted & (int64_t)(sd > B->sd_mx[j])) ? sd : B->sd_mx[j];
        B->sq_mx[j] = (counted & (int64_t)(sq > B->sq_mx[j])) ? sq : B->sq_mx[j];
        B->e_mx[j] = (counted & (int64_t)(err > B->e_mx[j])) ? err : B->e_mx[j];
        B->f_mx[j] = (counted & (int64_t)(fmx > B->f_mx[j])) ? fmx : B->f_mx[j];
        B->ph_mx[j] = (counted & (int64_t)(fabs(phi) > B->ph_mx[j])) ? fabs(phi) : B->ph_mx[j];
        B->q1[j] = fz ? Q1s : q1;
        B->q2[j] = fz ? Q2s : q2;
        B->w1[j] = fz ? W1 : w1;
        B->w2[j] = fz ? W2 : w2;
        B->E1[j] = fz ? B->E1[j] : B->E1[j] + dt * e01;
        B->E2[j] = fz ? B->E2[j] : B->E2[j] + dt * e02;
        B->rr1[j] = fz ? B->rr1[j] : re1;
        B->rr2[j] = fz ? B->rr2[j] : re2;
        B->rf1[j] = fz ? B->rf1[j] : rf1;
        B->rf2[j] = fz ? B->rf2[j] : rf2;
    }
}

/* Run P points for n_cycles cycles and write their summaries.
 *
 * plant (7, P) row-major (m1 m2 a1 a2 g b1 b2); model 7 values; nom (n_cycles, 3, 2): the
 * nominal's (y_N, y_N', y_N'') per joint at t_n, shared; c = (c2, c1, c0); ctrl (dt, lam,
 * D, D_q, start, error_limit, t_skip). fout (9, P) and iout (3, P) as scalar_loop.h's.
 */
int fpi_run(int64_t P, const double *plant, const double *model, const double *nom,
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
    S.c2 = c[0], S.c1 = c[1], S.c0 = c[2];
    S.one = ctrl[DT] / ctrl[DT]; /* 1, unknown to the compiler */
    for (int k = 0; k < NP; ++k) S.model[k] = model[k];
    const double t_skip = ctrl[T_SKIP];
    const int64_t start = (int64_t)ctrl[START];

#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (int64_t b = 0; b < nblocks; ++b) {
        Block blk;
        Block *restrict B = &blk;
        for (int j = 0; j < BL; ++j) {
            int64_t i = b * BL + j;
            if (i >= P) i = P - 1;
            B->m1[j] = plant[M1 * P + i], B->m2[j] = plant[M2 * P + i];
            B->a1[j] = plant[A1 * P + i], B->a2[j] = plant[A2 * P + i];
            B->g[j] = plant[GR * P + i], B->b1[j] = plant[B1 * P + i];
            B->b2[j] = plant[B2 * P + i];
            /* On the nominal: q = y_N(0), w = y_N'(0). */
            B->q1[j] = nom[0], B->q2[j] = nom[1], B->w1[j] = nom[2], B->w2[j] = nom[3];
            B->E1[j] = B->E2[j] = 0.0;
            B->rr1[j] = B->rr2[j] = B->rf1[j] = B->rf2[j] = 0.0;
            B->frozen[j] = B->cnt[j] = B->ovf[j] = B->ovq[j] = 0;
            B->sd_sq[j] = B->sq_sq[j] = B->e_sq[j] = 0.0;
            B->sd_mx[j] = B->sq_mx[j] = B->e_mx[j] = B->f_mx[j] = B->ph_mx[j] = 0.0;
            B->tdiv[j] = NAN;
        }
        for (int64_t n = 0; n < n_cycles; ++n) {
            const double t = (double)n * S.dt;
            const int64_t in_window = t >= t_skip;
            if (adaptive && n >= start)
                cycle(B, &S, nom + n * 6, t, in_window, 1);
            else
                cycle(B, &S, nom + n * 6, t, in_window, 0);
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
            iout[2 * P + i] = B->ovq[j];
        }
    }
    return 0;
}

int fpi_max_threads(void) {
#ifdef _OPENMP
    extern int omp_get_max_threads(void);
    return omp_get_max_threads();
#else
    return 1;
#endif
}
