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
