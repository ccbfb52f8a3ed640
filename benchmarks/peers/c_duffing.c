/* A hand-vectorised C peer of fpijax's closed loop for the Duffing oscillator
 *
 *     m·x'' = Q − b·x' − k·x − k3·x³,    y = x    (relative order 2)
 *
 * written from the method's description alone, as a performance peer for throughput.py;
 * the loop, the rotation law and the summaries are scalar_loop.h's. Compiled on the fly by
 * c_plants.py with the flags of c_reference.c. State (x, v); parameters (m, b, k, k3).
 */
#define NS 2
#define R 2
#define NP 4
enum { PM, PB, PK, PK3 };

static inline void field(const double *s, double Q, const double *p, double *ds) {
    const double x = s[0], v = s[1];
    ds[0] = v;
    ds[1] = (Q - p[PB] * v - p[PK] * x - p[PK3] * (x * x * x)) / p[PM];
}

/* y, y' = x, v. */
static inline void chain(const double *s, const double *p, double *y) {
    (void)p;
    y[0] = s[0];
    y[1] = s[1];
}

/* y'' = (Q − b v − k x − k3 x³)/m = A + B·Q: Q̂ = (r − A)/B = a + b·r. */
static inline void need(const double *s, const double *p, double *a, double *b) {
    const double x = s[0], v = s[1];
    const double A = (0.0 - p[PB] * v - p[PK] * x - p[PK3] * (x * x * x)) / p[PM];
    const double B = 1.0 / p[PM];
    *a = -A / B;
    *b = 1.0 / B;
}

/* On the nominal: x = y_N(0), v = y_N'(0). */
static inline void initial(const double *nom0, const double *p, double *s) {
    (void)p;
    s[0] = nom0[0];
    s[1] = nom0[1];
}

#include "scalar_loop.h"
