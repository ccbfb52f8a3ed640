"""Vectorisable float64 arcsin, sine, cosine and atan2, and sums of short vectors.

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

:func:`atan2` is fdlibm's arctangent (one rational reduction to |t| ≤ 7/16, an odd
polynomial, < 1 ulp) after the ratio |y/x|: a few ulp from NumPy's, with selects for the
quadrants instead of scalar libm calls (the angle ∠_D of signals with m > 1 needs it every
cycle). :func:`component_sum` sums over a short last axis term by term, so that the sum
stays inside the elementwise kernel instead of becoming one of XLA's reduction kernels.

The slow path: with the environment variable ``FPIJAX_SLOW_MATH=1`` set before the first
trace, every function here is the plain JAX one (XLA's libm calls, ``jnp.sum``), the
reference the tests hold the fast path to (see docs/notes/perf.md, _fastmath.py).
"""

from __future__ import annotations

import math
import os

import jax
import jax.numpy as jnp

from fpijax._once import computed_once

#: The environment variable that selects the slow path (XLA's libm functions, plain sums).
SLOW_MATH_VARIABLE = "FPIJAX_SLOW_MATH"


def slow_math() -> bool:
    """Whether this process traces the slow path (``FPIJAX_SLOW_MATH`` set and not ``0``).

    Read at trace time: set it before the first run of a process.

    **Returns:**

    True for XLA's libm functions and plain sums, False for this module's fast forms.
    """
    return os.environ.get(SLOW_MATH_VARIABLE, "") not in ("", "0")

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
    if slow_math():
        return jnp.arcsin(x)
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
    if slow_math():
        return jnp.sin(x)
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
    if slow_math():
        return jnp.sin(x), jnp.cos(x)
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


# fdlibm's s_atan.c: atan at the reduction points 1/2, 1, 3/2, ∞ in two pieces (hi + lo), and
# its odd polynomial on |t| ≤ 7/16 (error < 2^−57).
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01,
            9.82793723247329054082e-01, 1.57079632679489655800e+00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17,
            1.39033110312309984516e-17, 6.12323399573676603587e-17)
_AT = (3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
       -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
       6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
       -3.65315727442169155270e-02, 1.62858201153657823623e-02)
_PI_LO = 1.2246467991473531772e-16  # π − fl(π)


def _atan_ratio(a):
    """arctan(a) for a = |y/x| ≥ 0 (inf included), fdlibm's reduction without branches."""
    # The interval of a picks t = (a − c)/(1 + c·a) with c ∈ {0, 1/2, 1, 3/2} (fdlibm writes
    # c = 1/2 as (2a − 1)/(2 + a), the same value rounded once less), or t = −1/a past 39/16.
    band = jnp.where(a < 0.6875, 0, jnp.where(a < 1.1875, 1, jnp.where(a < 2.4375, 2, 3)))
    low = a < 0.4375
    num = jnp.where(band == 0, 2.0 * a - 1.0, jnp.where(band == 1, a - 1.0,
                    jnp.where(band == 2, a - 1.5, -1.0)))
    den = jnp.where(band == 0, 2.0 + a, jnp.where(band == 1, a + 1.0,
                    jnp.where(band == 2, 1.0 + 1.5 * a, a)))
    t = jnp.where(low, a, num / jnp.where(low, 1.0, den))
    z = t * t
    w = z * z
    s1 = z * (_AT[0] + w * (_AT[2] + w * (_AT[4] + w * (_AT[6] + w * (_AT[8] + w * _AT[10])))))
    s2 = w * (_AT[1] + w * (_AT[3] + w * (_AT[5] + w * (_AT[7] + w * _AT[9]))))
    hi = jnp.where(band == 0, _ATAN_HI[0], jnp.where(band == 1, _ATAN_HI[1],
                   jnp.where(band == 2, _ATAN_HI[2], _ATAN_HI[3])))
    lo = jnp.where(band == 0, _ATAN_LO[0], jnp.where(band == 1, _ATAN_LO[1],
                   jnp.where(band == 2, _ATAN_LO[2], _ATAN_LO[3])))
    return jnp.where(low, t - t * (s1 + s2), hi - ((t * (s1 + s2) - lo) - t))


def _atan2_values(y, x):
    ax, ay = jnp.abs(x), jnp.abs(y)
    both_zero = (ax == 0.0) & (ay == 0.0)
    r = _atan_ratio(jnp.where(both_zero, 0.0, ay / jnp.where(both_zero, 1.0, ax)))
    # x < 0: π − r, with π's low part added back (fdlibm's e_atan2.c).
    r = jnp.where(x < 0.0, math.pi - (r - _PI_LO), r)
    r = jnp.where(both_zero & jnp.signbit(x), math.pi, r)  # atan2(±0, −0) = ±π, as NumPy's
    return jnp.where(jnp.signbit(y), -r, r)


@jax.custom_jvp
def atan2(y, x):
    """atan2(y, x), the angle of the point (x, y), a few ulp from NumPy's.

    Multiply-adds, two divisions and selects, which XLA vectorises (XLA's CPU atan2 is a
    scalar libm call). Its derivative is declared, (x·ẏ − y·ẋ)/(x² + y²).

    **Arguments:**

    - `y`, `x`: float64 arrays of one shape (any values; both infinite: not supported, the
        value is then NaN; XLA's CPU code counts subnormal inputs as 0).

    **Returns:**

    The angle (rad) in [−π, π], shaped like y.
    """
    if slow_math():
        return jnp.arctan2(y, x)
    return _atan2_values(y, x)


@atan2.defjvp
def _atan2_jvp(primals, tangents):
    (y, x), (dy, dx) = primals, tangents
    r2 = x * x + y * y
    positive = r2 > 0
    scale = 1.0 / jnp.where(positive, r2, 1.0)
    return atan2(y, x), jnp.where(positive, (x * dy - y * dx) * scale, 0.0)


# Longer axes are summed by jnp.sum (a reduction kernel is then worth its cost).
_SHORT_AXIS = 8


def component_sum(x, keepdims: bool = False):
    """The sum over the last axis, term by term for a short static axis.

    XLA's CPU backend lowers a sum over an axis of 2 or 3 to a reduction kernel of its own
    (about 39 µs per call at 4096 points, against about 5 µs for an elementwise kernel);
    written as x[..., 0] + x[..., 1] + … it stays inside the surrounding kernel.

    **Arguments:**

    - `x`: an array of shape (..., k).
    - `keepdims`: keep the summed axis, of length 1.

    **Returns:**

    Σ_i x[..., i], left to right, shape (...) (or (..., 1) with `keepdims`).
    """
    x = jnp.asarray(x)
    k = x.shape[-1]
    if slow_math() or k > _SHORT_AXIS or k == 0:
        return jnp.sum(x, axis=-1, keepdims=keepdims)
    total = x[..., 0]
    for i in range(1, k):
        total = total + x[..., i]
    return total[..., None] if keepdims else total


def matvec(a, v):
    """a @ v for a short matrix, term by term (see :func:`component_sum`).

    **Arguments:**

    - `a`: shape (m, k); `v`: shape (k,).

    **Returns:**

    a @ v, shape (m,).
    """
    if slow_math() or a.shape[-1] > _SHORT_AXIS:
        return a @ v
    return component_sum(a * v[None, :])
