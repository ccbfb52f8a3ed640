"""The vectorisable arcsin against NumPy's."""

import jax
import numpy as np

from fpijax.fastmath import asin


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
