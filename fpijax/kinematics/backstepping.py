"""``backstepping``: the paper's kinematic block of order r (docs/method.md).

The error hierarchy ξ1 = E (integrated tracking error), ξ_{i+1} = ξ_i' + Λ_i·ξ_i and
ξ_{r+1}' = −Λ_{r+1}·ξ_{r+1} gives the error dynamics Π_{i=1..r+1}(d/dt + Λ_i) E = 0, i.e.
the desired r-th derivative of the output

    r_des = y_N^(r) + c_r·e_{r−1} + … + c_1·e_0 + c_0·E,
    s^(r+1) + c_r·s^r + … + c_1·s + c_0 = Π_i (s + Λ_i).

Each output component has its own block with the same Λ (``controller.Lambda``, one value or
a list of r + 1).
"""

from __future__ import annotations

from fpijax._jnp import jnp
from fpijax._kinematic import Kinematic


def coefficients(lambdas):
    """The coefficients of the closed loop's characteristic polynomial.

    **Arguments:**

    - `lambdas`: the poles' magnitudes Λ_i (1/time unit), shape (r + 1,).

    **Returns:**

    (c_r, …, c_1, c_0) of Π_i (s + Λ_i) = s^(r+1) + c_r·s^r + … + c_0, highest power first,
    shape (r + 1,); c_j in 1/time unit^(r+1−j).
    """
    poly = jnp.ones((1,), dtype=jnp.result_type(lambdas, float))
    for i in range(lambdas.shape[0]):
        # (poly · s) + (poly · Λ_i), coefficients highest power first.
        poly = jnp.concatenate([poly, jnp.zeros((1,), poly.dtype)]) + jnp.concatenate(
            [jnp.zeros((1,), poly.dtype), poly * lambdas[i]]
        )
    return poly[1:]


def desired_response(nominal_top, errors, integrated_error, coeffs):
    """The backstepping block's desired response (module docstring).

    **Arguments:**

    - `nominal_top`: y_N^(r) at t_n (unit of y^(r)).
    - `errors`: (e_0, …, e_{r−1}), e_j = y_N^(j) − y^(j).
    - `integrated_error`: E = τ·Σ_{i<n} e_0,i (output unit × time unit).
    - `coeffs`: (c_r, …, c_0) from :func:`coefficients`.

    Each signal is a scalar for m = 1, shape (m,) otherwise.

    **Returns:**

    r_des = y_N^(r) + c_r·e_{r−1} + … + c_1·e_0 + c_0·E (unit of y^(r)).
    """
    r = len(errors)
    out = nominal_top
    for j in reversed(range(r)):  # c_r·e_{r−1} first, as docs/method.md writes it
        out = out + coeffs[r - 1 - j] * errors[j]
    return out + coeffs[r] * integrated_error


def _prepare(p, r):
    return coefficients(p.Lambda)


def _desired(top, errors, integrated_error, coeffs, n, tau):
    return desired_response(top, errors, integrated_error, coeffs)


KINEMATIC = Kinematic(
    name="backstepping",
    doc="backstepping over r + 1 Lyapunov levels, poles -Lambda_i, with integral action",
    prepare=_prepare,
    desired=_desired,
)
