"""The vectorisable arcsin against NumPy's."""

import jax
import numpy as np
import pytest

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


def test_atan2_within_two_ulp_of_numpy_on_dense_grids():
    from fpijax._fastmath import atan2

    rng = np.random.default_rng(3)
    n = 200_000
    y = np.concatenate([rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n),
                        np.linspace(-3, 3, 40_001), np.zeros(3)])
    x = np.concatenate([rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n),
                        np.flip(np.linspace(-3, 3, 40_001)), [1.0, -1.0, 0.0]])
    # Each of fdlibm's reduction boundaries (7/16, 11/16, 19/16, 39/16) and its neighbours.
    edges = np.array([7 / 16, 11 / 16, 19 / 16, 39 / 16])
    ratios = np.concatenate([edges, np.nextafter(edges, 0), np.nextafter(edges, 9)])
    y = np.concatenate([y, ratios, -ratios])
    x = np.concatenate([x, np.ones_like(ratios), -np.ones_like(ratios)])
    got = np.asarray(jax.jit(atan2)(y, x))
    want = np.arctan2(y, x)
    nonzero = want != 0
    assert _ulps(got[nonzero], want[nonzero]).max() <= 2
    np.testing.assert_array_equal(got[~nonzero], want[~nonzero])
    assert np.all(np.signbit(got) == np.signbit(want))


def test_atan2_derivative_is_declared():
    from fpijax._fastmath import atan2

    y, x = 0.3, -1.7
    dy, dx = jax.grad(atan2, argnums=(0, 1))(y, x)
    r2 = x * x + y * y
    np.testing.assert_allclose([dy, dx], [x / r2, -y / r2], rtol=1e-15)


def test_component_sum_and_matvec_match_numpy():
    from fpijax._fastmath import component_sum, matvec

    rng = np.random.default_rng(4)
    for k in (1, 2, 3, 9):
        a = rng.standard_normal((50, k))
        got = np.asarray(jax.jit(component_sum)(a))
        np.testing.assert_allclose(got, a.sum(axis=-1), rtol=1e-15, atol=1e-15)
        assert np.asarray(jax.jit(lambda v: component_sum(v, keepdims=True))(a)).shape == (50, 1)
    m, v = rng.standard_normal((3, 3)), rng.standard_normal(3)
    np.testing.assert_allclose(np.asarray(jax.jit(matvec)(m, v)), m @ v, rtol=1e-14)


SLOW_PATH_SCRIPT = r"""
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
import fpijax
cases = json.loads(sys.argv[1])
out = {}
for plant, key, values, t_end in cases:
    cfg = {"plant": {"type": plant}, "simulation": {"t_end": t_end},
           "sweep": {"plant." + key: {"values": values}}}
    s = fpijax.sweep(cfg, devices=1).summary
    out[plant] = {n: [None if v != v else float(v) for v in s[n]] for n in s}
print(json.dumps(out))
"""

SLOW_CASES = [
    ("two_mass", "m2", [0.7, 1.0, 1.6], 0.2),
    ("duffing", "k3", [5.0, 12.0, 20.0], 0.2),
    ("arm2", "m2", [0.5, 1.0, 2.0], 0.2),
    ("bergman", "p3", [2.5e-5, 5e-5, 1e-4], 100.0),
]


@pytest.mark.slow
def test_fast_path_within_1e12_of_the_slow_path_for_every_plant():
    """The fast forms (polynomial arcsin, sine, sincos, atan2; term-by-term sums) against
    FPIJAX_SLOW_MATH=1 (XLA's libm functions, jnp.sum) in a second process, on points that
    neither diverge nor overflow: every real summary within 1e-12 relative (floor: 1e-12 of
    that summary's largest value over the points, for rounding-size σ at exact-model points)."""
    import json
    import os
    import subprocess
    import sys

    from fpijax._names import REAL_SUMMARIES

    runs = {}
    for slow in ("0", "1"):
        env = {**os.environ, "FPIJAX_SLOW_MATH": slow}
        proc = subprocess.run([sys.executable, "-c", SLOW_PATH_SCRIPT, json.dumps(SLOW_CASES)],
                              env=env, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[slow] = json.loads(proc.stdout.splitlines()[-1])
    for plant, *_ in SLOW_CASES:
        fast, slow = runs["0"][plant], runs["1"][plant]
        assert not any(fast["diverged"]) and not any(fast["overflow"]), plant
        for name in REAL_SUMMARIES:
            a = np.array(fast[name], float)
            b = np.array(slow[name], float)
            scale = np.nanmax(np.abs(b))
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale,
                                       err_msg=f"{plant} {name}")
        # The fast path really is another computation for arm2 (not the slow one twice).
        assert fast != slow or plant != "arm2"
