/* The closed loop of a single-input plant (m = 1) in SIMD lanes, shared by the duffing and
 * bergman peers (c_duffing.c, c_bergman.c), written from the method's description alone
 * like c_reference.c (the two_mass peer): structure of arrays, grid points in SIMD lanes
 * (GCC's vectoriser, glibc's vector asin and sin from libmvec), blocks of BL points
 * spread over cores with OpenMP.
 *
 * The including file defines, before including this header:
 *   NS            the number of states;           R   the relative order (outputs y..y^(R-1)
 *   NP            the number of plant parameters;      are carried, y^(R) is r_des's unit)
 *   field(s, Q, p, ds)      ds/dt under the held input Q, parameters p[NP] (one lane's);
 *   chain_top(s, p)         y^(R-1) at s (independent of the input for these plants);
 *   chain(s, p, y)          y..y^(R-1) at s into y[R];
 *   need(s, p, &a, &b)      the model's force need Q = a + b·r at s, model parameters p;
 *   initial(nom0, p, s)     the initial state from the nominal (y_N, ..., y_N^(R)) at t = 0.
 *
 * Choices (the same as fpijax's, so that summaries compare): ∠_D of two scalars is
 * |asin(a/D) − asin(b/D)|; the law's angle coordinates θ(r_real,n), θ(r_def,n) are the
 * metric's; overflow counts the counted cycles in which an input of the rotation (r_des,n,
 * r_real,n−1, r_def,n−1) was clipped, overflow_q those in which Q or Q̂(r_real) reached D_q;
 * a point whose end state or force is not finite, or whose |e0| exceeds error_limit,
 * freezes; its summaries cover the cycles before. The response is the cycle average of
 * y^(R) (controller.response average), from y^(R-1) at both ends of the cycle.
 */
#include <math.h>
#include <stdint.h>
#include <float.h>

#pragma omp declare simd notinbranch
extern double asin(double);
#pragma omp declare simd notinbranch
extern double sin(double);

#ifndef SUBSTEPS
#define SUBSTEPS 4
#endif
#define BL 64
#define CLIP (1.0 - 1e-12)
#define ALIGN __attribute__((aligned(64)))
#define CLIPPED(x, D) (fabs(x) >= (D) ? copysign(CLIP * (D), (x)) : (x))

enum { DT, LAM, D_, DQ, START, ERROR_LIMIT, T_SKIP, NCTRL };
enum { SD_MAX, SD_RMS, SQ_MAX, SQ_RMS, E_MAX, E_RMS, F_MAX, PH_MAX, T_DIV, NFOUT };

static inline int64_t is_fin(double x) { return (int64_t)(fabs(x) <= DBL_MAX); }

typedef struct {
    double p[NP * BL];  /* the exact plant's parameters */
    double s[NS * BL];  /* s_n */
    double y[R * BL];   /* y..y^(R-1) at s_n */
    double E[BL] ALIGN;
    double thr[BL] ALIGN, thf[BL] ALIGN;
    int64_t clipped[BL] ALIGN, frozen[BL] ALIGN, cnt[BL] ALIGN, ovf[BL] ALIGN, ovq[BL] ALIGN;
    double sd_sq[BL] ALIGN, sd_mx[BL] ALIGN, sq_sq[BL] ALIGN, sq_mx[BL] ALIGN;
    double e_sq[BL] ALIGN, e_mx[BL] ALIGN, f_mx[BL] ALIGN, ph_mx[BL] ALIGN, tdiv[BL] ALIGN;
} Block;

typedef struct {
    double dt, h, lam, D, Dq, elim;
    double c[R + 1];     /* (c_R, ..., c_0) of Π (s + Λ_i) */
    double model[NP];
} Shared;

/* One control cycle of a block's BL points; nom = (y_N, ..., y_N^(R)) at t_n. */
static inline __attribute__((always_inline)) void cycle(Block *restrict B,
                                                        const Shared *restrict S,
                                                        const double *restrict nom, double t,
                                                        int64_t in_window, const int adapting) {
    const double D = S->D, Dq = S->Dq, h = S->h;
    /* GCC's loop vectoriser, not `omp simd`: under `omp simd` the per-lane arrays below
     * (p, s, k1..k4) become "simd arrays" that GCC cannot vectorise; unrolled and
     * scalarised they vectorise, calling libmvec's asin and sin. */
#pragma GCC ivdep
    for (int j = 0; j < BL; ++j) {
        double p[NP], s[NS], s0[NS];
        #pragma GCC unroll 16
        for (int k = 0; k < NP; ++k) p[k] = B->p[k * BL + j];
        #pragma GCC unroll 16
        for (int k = 0; k < NS; ++k) s0[k] = s[k] = B->s[k * BL + j];
        /* Errors and the kinematic block: r_des = y_N^(R) + c_R e_{R-1} + ... + c_1 e_0 + c_0 E. */
        double e[R];
        #pragma GCC unroll 16
        for (int k = 0; k < R; ++k) e[k] = nom[k] - B->y[k * BL + j];
        double rdes = nom[R];
        #pragma GCC unroll 16
        for (int k = R - 1; k >= 0; --k) rdes += S->c[R - 1 - k] * e[k];
        rdes += S->c[R] * B->E[j];
        /* The rotation in angle coordinates θ(x) = asin(x/D). */
        double rdef = rdes, phi = 0.0;
        int64_t over = 0;
        if (adapting) {
            const double thdes = asin(CLIPPED(rdes, D) / D);
            rdef = D * sin(B->thf[j] + S->lam * (thdes - B->thr[j]));
            phi = thdes - B->thr[j];
            over = (int64_t)(fabs(rdes) >= D) | B->clipped[j];
        }
        /* The model's force need at s_n. */
        double na, nb;
        need(s0, S->model, &na, &nb);
        const double Q = na + nb * rdef;
        /* RK4 under the held Q. */
#pragma GCC unroll 16
        for (int sub = 0; sub < SUBSTEPS; ++sub) {
            double k1[NS], k2[NS], k3[NS], k4[NS], x[NS];
            field(s, Q, p, k1);
            #pragma GCC unroll 16
            for (int k = 0; k < NS; ++k) x[k] = s[k] + 0.5 * h * k1[k];
            field(x, Q, p, k2);
            #pragma GCC unroll 16
            for (int k = 0; k < NS; ++k) x[k] = s[k] + 0.5 * h * k2[k];
            field(x, Q, p, k3);
            #pragma GCC unroll 16
            for (int k = 0; k < NS; ++k) x[k] = s[k] + h * k3[k];
            field(x, Q, p, k4);
            #pragma GCC unroll 16
            for (int k = 0; k < NS; ++k)
                s[k] = s[k] + (h / 6.0) * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
        }
        /* The measurement at s_{n+1} (also the next cycle's) and the realized response. */
        double y[R];
        chain(s, p, y);
        const double rreal = (y[R - 1] - B->y[(R - 1) * BL + j]) / S->dt;
        const double threal = asin(CLIPPED(rreal, D) / D);
        const double thdef = asin(CLIPPED(rdef, D) / D);
        const int64_t clip_now = (int64_t)(fabs(rreal) >= D) | (int64_t)(fabs(rdef) >= D);
        const double sd = fabs(threal - thdef);
        const double Qr = na + nb * rreal;
        const double sq = fabs(asin(CLIPPED(Q, Dq) / Dq) - asin(CLIPPED(Qr, Dq) / Dq));
        const int64_t ovq = (int64_t)(fabs(Q) >= Dq) | (int64_t)(fabs(Qr) >= Dq);
        int64_t ok = is_fin(Q) & (int64_t)(fabs(e[0]) <= S->elim);
        #pragma GCC unroll 16
        for (int k = 0; k < NS; ++k) ok &= is_fin(s[k]);
        const int64_t was = B->frozen[j];
        const int64_t fz = was | (ok ^ 1);
        const int64_t counted = (fz ^ 1) & in_window;
        const double e0 = e[0];
        B->tdiv[j] = (fz & (was ^ 1)) ? t : B->tdiv[j];
        B->frozen[j] = fz;
        B->cnt[j] += counted;
        B->ovf[j] += counted & over;
        B->ovq[j] += counted & ovq;
        B->sd_sq[j] += counted ? sd * sd : 0.0;
        B->sq_sq[j] += counted ? sq * sq : 0.0;
        B->e_sq[j] += counted ? e0 * e0 : 0.0;
        B->sd_mx[j] = (counted & (int64_t)(sd > B->sd_mx[j])) ? sd : B->sd_mx[j];
        B->sq_mx[j] = (counted & (int64_t)(sq > B->sq_mx[j])) ? sq : B->sq_mx[j];
        B->e_mx[j] = (counted & (int64_t)(fabs(e0) > B->e_mx[j])) ? fabs(e0) : B->e_mx[j];
        B->f_mx[j] = (counted & (int64_t)(fabs(Q) > B->f_mx[j])) ? fabs(Q) : B->f_mx[j];
        B->ph_mx[j] = (counted & (int64_t)(fabs(phi) > B->ph_mx[j])) ? fabs(phi) : B->ph_mx[j];
        #pragma GCC unroll 16
        for (int k = 0; k < NS; ++k) B->s[k * BL + j] = fz ? s0[k] : s[k];
        #pragma GCC unroll 16
        for (int k = 0; k < R; ++k) B->y[k * BL + j] = fz ? B->y[k * BL + j] : y[k];
        B->E[j] = fz ? B->E[j] : B->E[j] + S->dt * e0;
        B->thr[j] = fz ? B->thr[j] : threal;
        B->thf[j] = fz ? B->thf[j] : thdef;
        B->clipped[j] = fz ? B->clipped[j] : clip_now;
    }
}

/* Run P points for n_cycles cycles and write their summaries.
 *
 * plant   (NP, P) row-major; model NP values; nom (n_cycles, R + 1): the nominal's
 *         (y_N, ..., y_N^(R)) at t_n, shared; c (R + 1): (c_R, ..., c_0);
 * ctrl    (dt, lam, D, D_q, start, error_limit, t_skip).
 * fout    (9, P): sigma_d_max, sigma_d_rms, sigma_q_max, sigma_q_rms, error_max, error_rms,
 *         force_max, phi_max, t_diverged (NaN if none); iout (3, P): overflow, diverged,
 *         overflow_q.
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
    for (int k = 0; k <= R; ++k) S.c[k] = c[k];
    for (int k = 0; k < NP; ++k) S.model[k] = model[k];
    const double t_skip = ctrl[T_SKIP];
    const int64_t start = (int64_t)ctrl[START];

#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (int64_t b = 0; b < nblocks; ++b) {
        Block blk;
        Block *restrict B = &blk;
        for (int j = 0; j < BL; ++j) {
            int64_t i = b * BL + j;
            if (i >= P) i = P - 1; /* pad the last block with copies of the last point */
            double p[NP], s[NS], y[R];
            for (int k = 0; k < NP; ++k) B->p[k * BL + j] = p[k] = plant[k * P + i];
            initial(nom, p, s);
            chain(s, p, y);
            for (int k = 0; k < NS; ++k) B->s[k * BL + j] = s[k];
            for (int k = 0; k < R; ++k) B->y[k * BL + j] = y[k];
            B->E[j] = 0.0;
            B->thr[j] = B->thf[j] = 0.0;
            B->clipped[j] = B->frozen[j] = B->cnt[j] = B->ovf[j] = B->ovq[j] = 0;
            B->sd_sq[j] = B->sq_sq[j] = B->e_sq[j] = 0.0;
            B->sd_mx[j] = B->sq_mx[j] = B->e_mx[j] = B->f_mx[j] = B->ph_mx[j] = 0.0;
            B->tdiv[j] = NAN;
        }
        for (int64_t n = 0; n < n_cycles; ++n) {
            const double t = (double)n * S.dt;
            const int64_t in_window = t >= t_skip;
            if (adaptive && n >= start)
                cycle(B, &S, nom + n * (R + 1), t, in_window, 1);
            else
                cycle(B, &S, nom + n * (R + 1), t, in_window, 0);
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
