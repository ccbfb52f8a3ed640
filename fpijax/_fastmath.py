"""Vectorisable float64 arcsin and sine.

XLA's CPU arcsin costs about 10 ns per element in float64 (it is lowered through atan2), as
much as some fifty multiplications; the control cycle needs five of them per grid point,
27 % of the cycle in benchmarks/profile_cycle.py. This one is a polynomial after one range
reduction, all multiply-adds that XLA vectorises, accurate to a few ulp (the tests compare
it with NumPy's arcsin). Measured at batch 4096: 16.1M against 13.5-13.8M cycles/s on two
CPU devices, 8.2M against 6.0-6.3M on one. The polynomial sine then gave 18.6-18.9M
against 16.5M on two devices.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

# Taylor coefficients of arcsin(u)/u in z = u²: (2k)! / (4^k (k!)² (2k + 1)). On |u| ≤ 1/2
# (z ≤ 1/4) the 26 terms k = 0..25 leave a truncation error below 1e-17 relative.
_COEFFS = tuple(math.comb(2 * k, k) / (4.0**k * (2 * k + 1)) for k in range(26))


def asin(x):
    """arcsin(x) (rad) for x in [−1, 1].

    |x| ≤ 1/2: the series in x². |x| > 1/2: arcsin|x| = π/2 − 2·arcsin(√((1 − |x|)/2)),
    whose argument is again ≤ 1/2 (and 1 − |x| is exact there).
    """
    a = jnp.abs(x)
    big = a > 0.5
    u = jnp.where(big, jnp.sqrt(jnp.where(big, (1.0 - a) * 0.5, 0.0)), a)
    z = u * u
    poly = _COEFFS[-1]
    for c in reversed(_COEFFS[:-1]):
        poly = poly * z + c
    r = u * poly
    r = jnp.where(big, (0.5 * math.pi) - 2.0 * r, r)
    return jnp.where(x < 0, -r, r)


# Taylor coefficients of sin(y)/y in y²: (−1)^k / (2k + 1)!. On |y| ≤ π/2 the 12 terms
# k = 0..11 leave a truncation error below 1e-18 relative.
_SIN_COEFFS = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(12))


def sin(x):
    """sin(x) for |x| ≤ 3π/2 (the deformation's angles; larger |x| is not supported).

    Reflected into [−π/2, π/2] (sin x = sin(±π − x)), then a polynomial in x². XLA's CPU
    sine is a call it cannot vectorise, and it copies it into every consumer fusion.
    """
    half_pi = 0.5 * math.pi
    y = jnp.where(x > half_pi, math.pi - x, jnp.where(x < -half_pi, -math.pi - x, x))
    z = y * y
    poly = _SIN_COEFFS[-1]
    for c in reversed(_SIN_COEFFS[:-1]):
        poly = poly * z + c
    return y * poly
