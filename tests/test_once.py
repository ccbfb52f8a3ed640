"""fpijax._once.computed_once: the identity, bit for bit, that XLA computes only once."""

import jax
import jax.numpy as jnp
import numpy as np

from fpijax._once import computed_once


def test_identity_bit_for_bit():
    tiny = np.finfo(float).tiny
    x = np.array(
        [0.0, -0.0, 1.0, -1.0, 3.0, 1e308, -1e308, tiny, -tiny, np.inf, -np.inf, 0.1, np.pi]
        + list(np.random.default_rng(0).normal(size=1000) * 1e3)
    )
    got = np.asarray(jax.jit(computed_once)(x))
    assert got.tobytes() == x.tobytes()  # -0.0 included
    assert np.isnan(np.asarray(jax.jit(computed_once)(jnp.nan)))


def test_subnormals_flush_as_in_all_of_xlas_cpu_arithmetic():
    """XLA's CPU kernels run with subnormals flushed to zero: x/1 gives what x·1.5 does."""
    sub = np.array([np.finfo(float).tiny / 2**20, -np.finfo(float).tiny / 3])
    got = np.asarray(jax.jit(computed_once)(sub))
    scaled = np.asarray(jax.jit(lambda x, y: x * y)(sub, np.full(2, 1.5)))
    np.testing.assert_array_equal(got, [0.0, -0.0])
    np.testing.assert_array_equal(scaled, [0.0, -0.0])
    assert np.signbit(got[1])


def test_derivative_is_one():
    d = jax.jit(jax.vmap(jax.grad(computed_once)))(jnp.linspace(-5.0, 5.0, 11))
    np.testing.assert_array_equal(np.asarray(d), 1.0)
    _, tangent = jax.jvp(computed_once, (2.5,), (0.7,))
    assert float(tangent) == 0.7


def test_xla_evaluates_a_shared_polynomial_once():
    """The reason it exists: four consumers of one arcsin. Without it XLA's CPU fusion
    copies the polynomial into each consumer kernel; with it the polynomial is computed once
    (XLA's own flop count drops by more than half) and the results are the same bits."""

    def consumers(theta):
        return theta * 2.0, jnp.abs(theta - 0.1), jnp.maximum(theta, 0.3), theta * theta

    def raw(r):
        return consumers(asin_poly(jnp.abs(r)))

    def once(r):
        return consumers(computed_once(asin_poly(jnp.abs(r))))

    x = jnp.linspace(-0.45, 0.45, 4096)
    flops = {}
    for name, f in (("raw", raw), ("once", once)):
        compiled = jax.jit(f).lower(x).compile()
        cost = compiled.cost_analysis()
        flops[name] = (cost[0] if isinstance(cost, (list, tuple)) else cost)["flops"]
    assert flops["once"] < 0.5 * flops["raw"], flops
    for a, b in zip(jax.jit(raw)(x), jax.jit(once)(x)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def asin_poly(u):
    """A cheap chain long enough to matter: arcsin's polynomial on |u| ≤ 1/2."""
    from fpijax._fastmath import _ASIN, estrin

    z = u * u
    return u + u * (z * estrin(z, _ASIN))
