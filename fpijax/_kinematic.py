"""The backstepping kinematic block (SPEC §3, step 3).

The error hierarchy ξ1 = E (integrated tracking error), ξ_{i+1} = ξ_i' + Λ_i·ξ_i, and
ξ5' = −Λ5·ξ5 gives the error dynamics  Π_{i=1..5}(d/dt + Λ_i) E = 0, i.e. the desired
4th derivative of the output

    r_des = q2N'''' + c4·e3 + c3·e2 + c2·e1 + c1·e0 + c0·E

with s⁵ + c4 s⁴ + c3 s³ + c2 s² + c1 s + c0 = Π (s + Λ_i).
"""

from __future__ import annotations

import jax.numpy as jnp


def coefficients(lambdas):
    """(c4, c3, c2, c1, c0) of Π_i (s + Λ_i) for Λ of shape (5,) in 1/s."""
    poly = jnp.ones((1,), dtype=jnp.result_type(lambdas, float))
    for i in range(lambdas.shape[0]):
        # (poly · s) + (poly · Λ_i), coefficients highest power first.
        poly = jnp.concatenate([poly, jnp.zeros((1,), poly.dtype)]) + jnp.concatenate(
            [jnp.zeros((1,), poly.dtype), poly * lambdas[i]]
        )
    return poly[1:]


def desired_response(nominal4, errors, integrated_error, coeffs):
    """r_des (m/s⁴) from q2N'''' , errors (e0, e1, e2, e3) and E = ∫e0 dt (m s)."""
    c4, c3, c2, c1, c0 = coeffs
    e0, e1, e2, e3 = errors
    return nominal4 + c4 * e3 + c3 * e2 + c2 * e1 + c1 * e0 + c0 * integrated_error
