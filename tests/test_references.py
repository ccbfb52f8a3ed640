"""fpijax against the independent NumPy and Numba implementations in benchmarks/.

Those were written from SPEC.md alone, with hand-derived closed forms and scalar arithmetic;
agreement to 1e-9 relative guards every speed-up of the JAX engine.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax._names import REAL_SUMMARIES

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import numpy_reference  # noqa: E402

NAMES = list(REAL_SUMMARIES)
BILINEAR = {"k6": 0.0, "kc": 1.0e4, "eps": 1.0e-3}

CASES = [
    ("m2", {"m2": np.array([0.5, 0.9, 1.0, 1.6, 2.0])}, {}, True),
    ("m2 non-adaptive", {"m2": np.array([0.7, 1.3])}, {}, False),
    ("friction", {"b1": np.array([0.0, 0.3, 1.0]), "b2": np.array([0.0, 0.2, 1.0])}, {}, True),
    (
        "bilinear kc",
        {"kc": np.array([5e3, 1e4, 4e4]), "k6": np.zeros(3), "eps": np.full(3, 1e-3)},
        {"model.k6": 0.0, "model.kc": 1.0e4, "model.eps": 1e-3, "nominal.shift": 0.0},
        True,
    ),
]


def fpijax_points(plant, settings, adaptive, t_end):
    """fpijax's summaries at the reference's points, one compiled run per point."""
    size = len(next(iter(plant.values())))
    overrides = {**settings, "controller.adaptive": adaptive, "simulation.t_end": t_end}
    out = {name: [] for name in NAMES + ["diverged", "overflow"]}
    for i in range(size):
        point = {f"plant.{k}": float(v[i]) for k, v in plant.items()}
        s = fpijax.run(None, **overrides, **point).summary
        for name in out:
            out[name].append(s[name])
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.mark.parametrize("label, plant, settings, adaptive", CASES, ids=[c[0] for c in CASES])
def test_fpijax_equals_numpy_reference(label, plant, settings, adaptive):
    t_end = 1.0
    ref = numpy_reference.simulate_vectorized(plant, t_end, adaptive, settings=settings)
    got = fpijax_points(plant, settings, adaptive, t_end)
    for name in NAMES:
        np.testing.assert_allclose(got[name], ref[name], rtol=1e-9, atol=0, err_msg=name)
    np.testing.assert_array_equal(got["diverged"], ref["diverged"])
    np.testing.assert_array_equal(got["overflow"], ref["overflow"])


def test_sweep_engine_equals_numba_reference():
    numba_reference = pytest.importorskip("numba_reference")
    m2 = np.linspace(0.5, 2.0, 9)
    ref = numba_reference.simulate_parallel({"m2": m2}, 1.0, True)
    result = fpijax.sweep(
        {"simulation": {"t_end": 1.0}, "sweep": {"plant.m2": {"values": m2.tolist()}}}, batch_size=4
    )
    for name in NAMES:
        np.testing.assert_allclose(result.summary[name], ref[name], rtol=1e-9, atol=0, err_msg=name)
