"""The vectorisable arcsin against NumPy's."""

import jax
import numpy as np

from fpijax._fastmath import asin, sin


def test_asin_matches_numpy_to_a_few_ulp():
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            rng.uniform(-1, 1, 100_000),
            np.linspace(-1, 1, 20_001),
            np.geomspace(1e-300, 1, 2_000),
            -np.geomspace(1e-300, 1, 2_000),
            [0.0, 0.5, np.nextafter(0.5, 1), np.nextafter(0.5, 0), 1.0, -1.0],
        ]
    )
    got = np.asarray(jax.jit(asin)(x))
    want = np.arcsin(x)
    rel = np.abs(got - want) / np.maximum(np.abs(want), np.finfo(float).tiny)
    assert rel.max() < 1e-15
    assert np.all(np.sign(got) == np.sign(want))
    # Odd, and monotone through the branch switch at 1/2.
    np.testing.assert_array_equal(np.asarray(jax.jit(asin)(-x)), -got)
    near = np.linspace(0.4999, 0.5001, 2001)
    assert np.all(np.diff(np.asarray(jax.jit(asin)(near))) > 0)


def test_sin_matches_numpy_on_its_range():
    rng = np.random.default_rng(1)
    x = np.concatenate(
        [
            rng.uniform(-1.5 * np.pi, 1.5 * np.pi, 100_000),
            np.linspace(-0.1, 0.1, 20_001),
            [0.0, np.pi / 2, -np.pi / 2, np.pi],
        ]
    )
    got = np.asarray(jax.jit(sin)(x))
    np.testing.assert_allclose(got, np.sin(x), rtol=0, atol=3e-16)
    small = np.abs(x) < 1.5
    rel = np.abs(got[small] - np.sin(x[small])) / np.maximum(np.abs(np.sin(x[small])), 1e-300)
    assert rel.max() < 1e-15


def _ulps(got, want):
    """|got − want| in units of the last place of want."""
    return np.abs(got - want) / np.spacing(np.abs(want))


def test_sincos_matches_numpy_over_a_wide_range():
    from fpijax._fastmath import SINCOS_LIMIT, cos_wide, sin_wide, sincos

    rng = np.random.default_rng(2)
    k = np.arange(-2000, 2001)
    x = np.concatenate(
        [
            rng.uniform(-4 * np.pi, 4 * np.pi, 200_000),
            rng.uniform(-SINCOS_LIMIT, SINCOS_LIMIT, 200_000),
            np.geomspace(1e-300, SINCOS_LIMIT, 5_000),
            -np.geomspace(1e-300, SINCOS_LIMIT, 5_000),
            k * (np.pi / 2),  # next to the zeros and the quadrant switches
            np.nextafter(k * (np.pi / 2), np.inf),
            [0.0, -0.0, SINCOS_LIMIT, -SINCOS_LIMIT],
        ]
    )
    s, c = (np.asarray(v) for v in jax.jit(sincos)(x))
    # A few ulp of the value everywhere, next to the zeros at k·π/2 included (relative).
    assert _ulps(s, np.sin(x)).max() <= 2
    assert _ulps(c, np.cos(x)).max() <= 2
    np.testing.assert_array_equal(np.asarray(jax.jit(sin_wide)(x)), s)
    np.testing.assert_array_equal(np.asarray(jax.jit(cos_wide)(x)), c)
    # Beyond the documented range: NaN, never a silently wrong value.
    out = jax.jit(sincos)(np.array([1.0001 * SINCOS_LIMIT, -2e5, np.inf, np.nan]))
    assert np.all(np.isnan(np.asarray(out)))


def test_sincos_derivatives_are_cos_and_minus_sin():
    from fpijax._fastmath import sincos

    x = np.linspace(-20.0, 20.0, 4001)
    ds = jax.vmap(jax.grad(lambda v: sincos(v)[0]))(x)
    dc = jax.vmap(jax.grad(lambda v: sincos(v)[1]))(x)
    d2s = jax.vmap(jax.grad(jax.grad(lambda v: sincos(v)[0])))(x)
    np.testing.assert_allclose(ds, np.cos(x), rtol=0, atol=4.5e-16)
    np.testing.assert_allclose(dc, -np.sin(x), rtol=0, atol=4.5e-16)
    np.testing.assert_allclose(d2s, -np.sin(x), rtol=0, atol=4.5e-16)
