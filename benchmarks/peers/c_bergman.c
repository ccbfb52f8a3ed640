/* A hand-vectorised C peer of fpijax's closed loop for Bergman's minimal glucose–insulin
 * model with a meal (time in minutes):
 *
 *     G' = −p1·(G − Gb) − X·G + w·M,   X' = −p2·X + p3·(I − Ib),
 *     I' = −n·(I − Ib) + Q/VI,         M' = −M/meal_tau,          y = G  (relative order 3)
 *
 * written from the method's description alone, as a performance peer for throughput.py;
 * the loop, the rotation law and the summaries are scalar_loop.h's. Compiled on the fly by
 * c_plants.py. The output's derivatives are written out by hand (no automatic
 * differentiation): y'' does not depend on the infusion Q, y''' = A + B·Q with
 * B = −p3·G/VI.
 */
#define NS 4
#define R 3
#define NP 9
enum { P1, P2, P3, PN, VI, GB, IB, PW, TAU };

static inline void field(const double *s, double Q, const double *p, double *ds) {
    const double G = s[0], X = s[1], I = s[2], M = s[3];
    ds[0] = -p[P1] * (G - p[GB]) - X * G + p[PW] * M;
    ds[1] = -p[P2] * X + p[P3] * (I - p[IB]);
    ds[2] = -p[PN] * (I - p[IB]) + Q / p[VI];
    ds[3] = -M / p[TAU];
}

/* y = G, y' = G', y'' = −p1 G' − (X' G + X G') + w M'. */
static inline void chain(const double *s, const double *p, double *y) {
    const double G = s[0], X = s[1], I = s[2], M = s[3];
    const double dG = -p[P1] * (G - p[GB]) - X * G + p[PW] * M;
    const double dX = -p[P2] * X + p[P3] * (I - p[IB]);
    const double dM = -M / p[TAU];
    y[0] = G;
    y[1] = dG;
    y[2] = -p[P1] * dG - (dX * G + X * dG) + p[PW] * dM;
}

/* y''' = −p1 y'' − (X'' G + 2 X' G' + X y'') + w M'', X'' = −p2 X' + p3 I', M'' = −M'/tau,
 * with I' = −n (I − Ib) + Q/VI: A at Q = 0, B = −p3 G/VI; Q̂ = (r − A)/B. */
static inline void need(const double *s, const double *p, double *a, double *b) {
    const double G = s[0], X = s[1], I = s[2], M = s[3];
    const double dG = -p[P1] * (G - p[GB]) - X * G + p[PW] * M;
    const double dX = -p[P2] * X + p[P3] * (I - p[IB]);
    const double dI = -p[PN] * (I - p[IB]);
    const double dM = -M / p[TAU];
    const double ddG = -p[P1] * dG - (dX * G + X * dG) + p[PW] * dM;
    const double ddX = -p[P2] * dX + p[P3] * dI;
    const double ddM = -dM / p[TAU];
    const double A = -p[P1] * ddG - (ddX * G + 2.0 * dX * dG + X * ddG) + p[PW] * ddM;
    const double B = -p[P3] * G / p[VI];
    *a = -A / B;
    *b = 1.0 / B;
}

/* At the nominal glucose, no remote insulin action, basal insulin, no meal. */
static inline void initial(const double *nom0, const double *p, double *s) {
    s[0] = nom0[0];
    s[1] = 0.0;
    s[2] = p[IB];
    s[3] = 0.0;
}

#include "scalar_loop.h"
