"""The backstepping kinematic block: coefficients and closed-loop decay."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpijax._rk4 import rk4
from fpijax.kinematics.backstepping import coefficients, desired_response


@pytest.mark.parametrize("lambdas", [[20.0] * 5, [3.0, 5.0, 7.0, 11.0, 13.0]])
def test_coefficients_are_the_product_polynomial(lambdas):
    expected = np.poly(-np.array(lambdas))[1:]  # numpy's monic polynomial from its roots
    np.testing.assert_allclose(coefficients(jnp.array(lambdas)), expected, rtol=1e-13)


def test_common_lambda_gives_binomial_coefficients():
    lam = 20.0
    binom = [5, 10, 10, 5, 1]
    np.testing.assert_allclose(
        coefficients(jnp.full(5, lam)), [b * lam ** (i + 1) for i, b in enumerate(binom)]
    )


@pytest.mark.parametrize("lambdas", [[4.0] * 5, [2.0, 3.0, 4.0, 5.0, 6.0]])
def test_closed_loop_on_a_chain_of_integrators_decays(lambdas):
    """With y'''' = r_des exactly realized, the errors obey Π(d/dt + Λ_i) E = 0.

    Simulated from a nonzero start, the error stack (E, e0..e3) must decay at least like
    exp(−min Λ · t) times a polynomial: after 10 time constants it is far below its start."""
    lambdas = jnp.array(lambdas)
    c = coefficients(lambdas)
    nominal = lambda t: jnp.array([jnp.sin(t), jnp.cos(t), -jnp.sin(t), -jnp.cos(t), jnp.sin(t)])  # noqa: E731

    def f(x):  # x = (t, E, y0, y1, y2, y3)
        t, E, y = x[0], x[1], x[2:]
        n = nominal(t)
        e = n[:4] - y
        r = desired_response(n[4], e, E, c)
        return jnp.concatenate([jnp.array([1.0, e[0]]), y[1:], r[None]])

    x0 = jnp.array([0.0, 0.0, 0.3, -0.2, 0.5, 1.0])
    T = 10.0 / float(jnp.min(lambdas))
    step = lambda x, _: (rk4(f, x, T / 2000, 4), x)  # noqa: E731
    _, xs = jax.lax.scan(step, x0, None, length=2001)
    t = xs[:, 0]
    errors = jax.vmap(lambda x: jnp.concatenate([x[1:2], nominal(x[0])[:4] - x[2:]]))(xs)
    size = jnp.linalg.norm(errors, axis=1)
    assert float(size[-1]) < 1e-2 * float(jnp.max(size))
    # It decays no slower than the slowest pole allows: |x(t)| ≤ C (1 + Λt)^4 e^{−Λt}.
    lam_min = float(jnp.min(lambdas))
    bound = (1.0 + lam_min * t) ** 4 * jnp.exp(-lam_min * t)
    assert float(jnp.max(size / bound)) < 50.0 * float(size[0])
    # And the error stack's eigenvalues are the chosen poles.
    companion = np.zeros((5, 5))
    companion[:4, 1:] = np.eye(4)
    companion[4] = -np.asarray(c)[::-1]
    eig = np.sort(np.linalg.eigvals(companion).real)
    np.testing.assert_allclose(
        eig, np.sort(-np.asarray(lambdas)), atol=0.05 * float(jnp.max(lambdas))
    )
