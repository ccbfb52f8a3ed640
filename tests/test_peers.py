"""fpijax against the two performance peers in benchmarks/peers/, written from SPEC.md
alone: the Numba peer (numba_peer.py) to 1e-12 and the hand-vectorised C peer (c_reference.c,
-ffast-math) to 1e-9, on every summary; overflow counts, divergence flags and times exactly.

"To 1e-12" is relative, with a floor of 1e-12 times the largest value of that summary over
the grid: at an exact-model point σ is itself a difference of rounding size (σ_q ≈ 5e-7 at
half a second), and there the two agree to about 1e-18 absolute (2e-12 relative), which is
the rounding of the cycle-average response (q2'''(s_{n+1}) − q2'''(s_n))/τ, not a difference
of method. Short horizons and small grids keep this file at a few seconds.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax._names import REAL_SUMMARIES

# The peers are benchmark code, not a package: their folder goes on the path.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "peers"))

T_END = 0.5
BILINEAR = {"model.k6": 0.0, "model.kc": 1.0e4, "model.eps": 1e-3, "nominal.shift": 0.0}
CASES = [
    ("m2", {"m2": np.linspace(0.5, 2.0, 5)}, {}, True),
    ("m2 non-adaptive", {"m2": np.array([0.7, 1.3])}, {}, False),
    ("friction", {"b1": np.array([0.0, 0.3, 1.0]), "b2": np.array([0.0, 0.2, 1.0])}, {}, True),
    (
        "bilinear kc",
        {"kc": np.array([5e3, 1e4, 4e4]), "k6": np.zeros(3), "eps": np.full(3, 1e-3)},
        BILINEAR,
        True,
    ),
    ("overflow", {"m2": np.array([0.6, 1.4, 2.0])}, {"controller.D": 40.0}, True),
    (
        "diverging",
        {"m2": np.array([0.4, 1.0, 2.5])},
        {"simulation.error_limit": 3e-6, "simulation.t_skip": 0.01},
        True,
    ),
]
IDS = [c[0] for c in CASES]
# The peers compute SPEC §4's summaries, not §8.1's mismatch (tests/oracle.py holds that).
PEER_NAMES = [n for n in REAL_SUMMARIES if not n.startswith("mismatch_")]


def fpijax_points(plant, settings, adaptive):
    size = len(next(iter(plant.values())))
    overrides = {**settings, "controller.adaptive": adaptive, "simulation.t_end": T_END}
    names = list(REAL_SUMMARIES) + ["overflow", "diverged", "t_diverged"]
    out = {n: [] for n in names}
    for i in range(size):
        point = {f"plant.{k}": float(v[i]) for k, v in plant.items()}
        s = fpijax.run(None, **overrides, **point).summary
        for n in names:
            out[n].append(np.nan if s[n] is None else s[n])
    return {k: np.asarray(v) for k, v in out.items()}


def assert_same(got, ref, rtol):
    for name in PEER_NAMES:
        b = np.asarray(ref[name], float)
        scale = np.nanmax(np.abs(b)) if np.isfinite(b).any() else 0.0
        np.testing.assert_allclose(
            got[name], b, rtol=rtol, atol=rtol * scale, equal_nan=True, err_msg=name
        )
    np.testing.assert_array_equal(got["overflow"], ref["overflow"])
    np.testing.assert_array_equal(got["diverged"], ref["diverged"])
    np.testing.assert_array_equal(got["t_diverged"], ref["t_diverged"])


@pytest.fixture(scope="module")
def fpijax_results():
    return {label: fpijax_points(p, s, a) for label, p, s, a in CASES}


@pytest.mark.parametrize("label, plant, settings, adaptive", CASES, ids=IDS)
def test_numba_peer_equals_fpijax(label, plant, settings, adaptive, fpijax_results):
    pytest.importorskip("numba", reason="the Numba peer needs numba (pip install -e .[bench])")
    import numba_peer

    ref = numba_peer.simulate(plant, T_END, adaptive, settings=settings, parallel=False)
    assert_same(fpijax_results[label], ref, 1e-12)


@pytest.mark.parametrize("label, plant, settings, adaptive", CASES, ids=IDS)
def test_c_peer_equals_fpijax(label, plant, settings, adaptive, fpijax_results):
    import c_reference

    reason = c_reference.unavailable()
    if reason:
        pytest.skip(f"the C peer needs a C compiler: {reason}")
    ref = c_reference.simulate(plant, T_END, adaptive, settings=settings, threads=2)
    assert_same(fpijax_results[label], ref, 1e-9)


def test_cases_exercise_overflow_and_divergence(fpijax_results):
    assert fpijax_results["overflow"]["overflow"].min() > 0
    div = fpijax_results["diverging"]
    assert div["diverged"].all() and not fpijax_results["m2"]["diverged"].any()
    assert np.isfinite(div["sigma_d_max"]).all()  # summaries cover the cycles before


def test_c_peer_frictionless_build_refuses_friction():
    import c_reference

    if c_reference.unavailable():
        pytest.skip("no C compiler")
    with pytest.raises(ValueError, match="friction"):
        c_reference.simulate({"b1": np.array([0.1])}, 0.01, friction=False)


# The C peers of the other shipped plants (benchmarks/peers/c_plants.py), each against
# fpijax.sweep on a few points that neither diverge nor overflow, at rel 1e-9.
PLANT_CASES = [
    ("duffing", "k3", np.linspace(5.0, 20.0, 4), 0.5),
    ("arm2", "m2", np.linspace(0.5, 2.0, 4), 0.3),
    ("bergman", "p3", np.linspace(2.5e-5, 1.0e-4, 4), 200.0),
]


@pytest.mark.parametrize("plant, key, values, t_end", PLANT_CASES, ids=[c[0] for c in PLANT_CASES])
def test_c_plant_peer_equals_fpijax(plant, key, values, t_end):
    import c_plants

    reason = c_plants.unavailable(plant)
    if reason:
        pytest.skip(f"the C peer needs a C compiler: {reason}")
    cfg = {
        "plant": {"type": plant},
        "simulation": {"t_end": t_end},
        "sweep": {f"plant.{key}": {"values": values.tolist()}},
    }
    got = fpijax.sweep(cfg, devices=1).summary
    ref = c_plants.simulate(plant, {key: values}, t_end, threads=2)
    assert not np.asarray(got["diverged"]).any() and not np.asarray(got["overflow"]).any()
    assert_same({n: np.asarray(got[n]) for n in [*PEER_NAMES, "overflow", "diverged",
                                                 "t_diverged"]}, ref, 1e-9)
    np.testing.assert_array_equal(np.asarray(got["overflow_q"]), ref["overflow_q"])
