"""Vectorisable float64 arcsin, sine and cosine.

XLA's CPU arcsin is lowered through atan2, and its sine is a call it cannot vectorise; the
control cycle evaluates both for every grid point. These are polynomials after one range
reduction, all multiply-adds that XLA vectorises, accurate to a few ulp (the tests compare
them with NumPy's).

Both polynomials are Chebyshev interpolants (13 and 9 coefficients, fitted in 60-digit
arithmetic by benchmarks/fit_fastmath.py) in place of the Taylor series (26 and 12 terms),
evaluated by Estrin's scheme: half the multiply-adds, and a dependency chain of depth 4
instead of 25 (see docs/notes/perf.md, _fastmath.py).

:func:`sincos` serves angles of any size a plant reaches (arm2's joints): a Cody–Waite
reduction by multiples of π/2, then fdlibm's kernels on [−π/4, π/4]; its derivative is
declared (sin' = cos), so a Lie chain differentiates no polynomial.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from fpijax._once import computed_once

# arcsin(u) = u + u·z·P(z), z = u² ≤ 1/4: P interpolates (arcsin(√z)/√z − 1)/z at 13
# Chebyshev nodes of [0, 1/4] (degree 12; the interpolation error is below 1e-17 of the
# result). Monomial coefficients, lowest power first.
_ASIN = (
    0.16666666666666669,
    0.07499999999998433,
    0.04464285714635543,
    0.030381944138531247,
    0.02237217294214989,
    0.017352392720869973,
    0.013971212973552933,
    0.011479177415184906,
    0.01032281435018578,
    0.005457506718640358,
    0.01740087944269402,
    -0.014851887071247204,
    0.028757851367421566,
)
# sin(y) = y + y·z·S(z), z = y² ≤ (π/2)²: S interpolates (sin(√z)/√z − 1)/z at 9 Chebyshev
# nodes of [0, (π/2)²] (degree 8).
_SIN = (
    -0.16666666666666666,
    0.008333333333333333,
    -0.00019841269841269806,
    2.7557319223971264e-06,
    -2.5052108382391406e-08,
    1.605904347941901e-10,
    -7.647139121983424e-13,
    2.8104687777073216e-15,
    -8.006069886350886e-18,
)


def estrin(z, coeffs):
    """A polynomial by Estrin's scheme.

    Pairs c_i + c_{i+1}·z, then pairs of those with z², z⁴, …: a tree of depth ⌈log2 len⌉
    instead of Horner's chain of len − 1.

    **Arguments:**

    - `z`: the argument, any array.
    - `coeffs`: the monomial coefficients, lowest power first (a sequence of floats).

    **Returns:**

    Σ_k coeffs[k]·z^k, shaped like z.
    """
    terms = list(coeffs)
    power = z
    while len(terms) > 1:
        terms = [
            terms[i] + power * terms[i + 1] if i + 1 < len(terms) else terms[i]
            for i in range(0, len(terms), 2)
        ]
        if len(terms) > 1:
            power = power * power
    return terms[0]


def asin(x):
    """arcsin(x), a few ulp from NumPy's.

    |x| ≤ 1/2: the polynomial in x². |x| > 1/2: arcsin|x| = π/2 − 2·arcsin(√((1 − |x|)/2)),
    whose argument is again ≤ 1/2 (and 1 − |x| is exact there).

    **Arguments:**

    - `x`: any float64 array with values in [−1, 1].

    **Returns:**

    arcsin(x) (rad), shaped like x, through :func:`~fpijax._once.computed_once`.
    """
    a = jnp.abs(x)
    big = a > 0.5
    u = jnp.where(big, jnp.sqrt(jnp.where(big, (1.0 - a) * 0.5, 0.0)), a)
    z = u * u
    r = u + u * (z * estrin(z, _ASIN))
    r = jnp.where(big, (0.5 * math.pi) - 2.0 * r, r)
    # Computed once: the law, σ_d's sum and σ_d's maximum all read it (fpijax/_once.py).
    return computed_once(jnp.where(x < 0, -r, r))


def sin(x):
    """sin(x) for the deformation's angles, a few ulp from NumPy's.

    Reflected into [−π/2, π/2] (sin x = sin(±π − x)), then a polynomial in x². XLA's CPU
    sine is a call it cannot vectorise, and it copies it into every consumer fusion.

    **Arguments:**

    - `x`: any float64 array with |x| ≤ 3π/2 (rad); larger |x| is not supported (no error:
        the value is wrong).

    **Returns:**

    sin(x), shaped like x, through :func:`~fpijax._once.computed_once`.
    """
    half_pi = 0.5 * math.pi
    y = jnp.where(x > half_pi, math.pi - x, jnp.where(x < -half_pi, -math.pi - x, x))
    z = y * y
    # One Horner step first: more accurate under FMA (see docs/notes/perf.md, _fastmath.py).
    return computed_once(y + y * (z * (_SIN[0] + z * estrin(z, _SIN[1:]))))


# π/2 in three pieces (fdlibm's __ieee754_rem_pio2): the leading two hold 33 bits each, so
# k·piece is exact for |k| < 2^20, and the reduction keeps 119 bits of π/2.
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_2T = 2.02226624879595063154e-21
# |x| up to this is reduced to a few ulp (tested); beyond it sincos returns NaN: the
# reduction would lose digits, and no joint angle of a converging run gets there.
SINCOS_LIMIT = 1.0e5
# fdlibm's __kernel_sin and __kernel_cos minimax coefficients on [−π/4, π/4] (error < 2^−58).
_KS = (-1.66666666666666324348e-01, 8.33333333332248946124e-03,
       -1.98412698298579493134e-04, 2.75573137070700676789e-06,
       -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_KC = (4.16666666666666019037e-02, -1.38888888888741095749e-03,
       2.48015872894767294178e-05, -2.75573143513906633035e-07,
       2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _sincos_values(x):
    k = jnp.round(x * _INV_PIO2)
    # Two Cody–Waite steps, always taken (no branch): y0 + y1 = x − k·π/2 to ~2^−100·|k|.
    r = x - k * _PIO2_1
    t = r
    w = k * _PIO2_2
    r = t - w
    w = k * _PIO2_2T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    z = y0 * y0
    zz = z * z
    v = z * y0
    rs = _KS[1] + z * (_KS[2] + z * _KS[3]) + z * zz * (_KS[4] + z * _KS[5])
    s = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * _KS[0])
    rc = z * (_KC[0] + z * (_KC[1] + z * _KC[2])) + zz * zz * (_KC[3] + z * (_KC[4] + z * _KC[5]))
    hz = 0.5 * z
    one_minus = 1.0 - hz
    c = one_minus + (((1.0 - one_minus) - hz) + (z * rc - y0 * y1))
    q = k - 4.0 * jnp.floor(k * 0.25)  # the quadrant, 0..3
    sin_x = jnp.where(q == 0, s, jnp.where(q == 1, c, jnp.where(q == 2, -s, -c)))
    cos_x = jnp.where(q == 0, c, jnp.where(q == 1, -s, jnp.where(q == 2, -c, s)))
    inside = jnp.abs(x) <= SINCOS_LIMIT
    return jnp.where(inside, sin_x, jnp.nan), jnp.where(inside, cos_x, jnp.nan)


@jax.custom_jvp
def sincos(x):
    """Sine and cosine of angles of any size a plant reaches, a few ulp from NumPy's.

    XLA's CPU sine and cosine are calls it cannot vectorise; this is multiply-adds and
    selects. Its derivative is declared, (cos x, −sin x)·ẋ, from itself.

    **Arguments:**

    - `x`: any float64 array (rad).

    **Returns:**

    (sin x, cos x), each shaped like x; NaN where |x| > :data:`SINCOS_LIMIT`.
    """
    return _sincos_values(x)


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def sin_wide(x):
    """sin x for |x| ≤ :data:`SINCOS_LIMIT` (see :func:`sincos`)."""
    return sincos(x)[0]


def cos_wide(x):
    """cos x for |x| ≤ :data:`SINCOS_LIMIT` (see :func:`sincos`)."""
    return sincos(x)[1]
