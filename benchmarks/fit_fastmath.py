"""Refit the polynomials of fpijax/_fastmath.py and check them against NumPy.

Chebyshev interpolation in 60-digit arithmetic (mpmath) of
    P(z) = (arcsin(√z)/√z − 1)/z on [0, 1/4], degree 12,
    S(z) = (sin(√z)/√z − 1)/z on [0, (π/2)²], degree 8,
converted to monomial coefficients and rounded to float64. Prints the coefficients and the
largest relative error of fpijax's asin and sin against NumPy's::

    python benchmarks/fit_fastmath.py
"""

from __future__ import annotations

import sys

import numpy as np


def chebyshev_monomials(f, a, b, degree):
    import mpmath as mp

    n = degree
    nodes = [
        (a + b) / 2 + (b - a) / 2 * mp.cos(mp.pi * (k + mp.mpf(1) / 2) / (n + 1))
        for k in range(n + 1)
    ]
    A = mp.matrix([[x**j for j in range(n + 1)] for x in nodes])
    c = mp.lu_solve(A, mp.matrix([f(x) for x in nodes]))
    return [float(c[j]) for j in range(n + 1)]


def main() -> int:
    try:
        import mpmath as mp
    except ImportError:
        print("needs mpmath", file=sys.stderr)
        return 1
    mp.mp.dps = 60

    def p_asin(z):
        if z == 0:
            return mp.mpf(1) / 6
        s = mp.sqrt(z)
        return (mp.asin(s) / s - 1) / z

    def p_sin(z):
        if z == 0:
            return -mp.mpf(1) / 6
        s = mp.sqrt(z)
        return (mp.sin(s) / s - 1) / z

    print("_ASIN =", chebyshev_monomials(p_asin, mp.mpf(0), mp.mpf(1) / 4, 12))
    print("_SIN =", chebyshev_monomials(p_sin, mp.mpf(0), (mp.pi / 2) ** 2, 8))
    import jax

    jax.config.update("jax_enable_x64", True)
    from fpijax._fastmath import asin, sin

    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-1, 1, 200_000), np.geomspace(1e-300, 1, 2000)])
    rel = np.abs(np.asarray(jax.jit(asin)(x)) - np.arcsin(x)) / np.abs(np.arcsin(x))
    y = rng.uniform(-1.5 * np.pi, 1.5 * np.pi, 200_000)
    err = np.abs(np.asarray(jax.jit(sin)(y)) - np.sin(y))
    print(f"asin: max rel error vs NumPy {rel.max():.2e}; sin: max abs error {err.max():.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
