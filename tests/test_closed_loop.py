"""The closed loop against SPEC §6's and §7.5's independent check values and the paper's
findings."""

import numpy as np
import pytest
from helpers import rel

import fpijax

SPEC_CHECKS = [
    (
        {"plant.m2": 1.5, "simulation.t_end": 3.0},
        [2.607012e-3, 2.607036e-4, 1.093217e-5, 5.182553, 1.167289e-3],
    ),
    (
        {"plant.m2": 1.5, "controller.adaptive": False, "simulation.t_end": 3.0},
        [2.572867e-3, 2.572891e-4, 4.124850e-5, 5.179905, 0.0],
    ),
    (
        {"plant.b1": 0.3, "plant.b2": 0.2, "simulation.t_end": 3.0},
        [1.918186e-4, 1.918210e-5, 1.433695e-5, 6.102602, 1.959373e-2],
    ),
    # SPEC §7.5: the other plants, the rfpt law, two outputs, the patient with a meal.
    (
        {"plant.type": "duffing", "plant.k3": 15.0, "simulation.t_end": 5.0},
        [5.001525e-02, 5.000837e-03, 1.585522e-04, 1.500161e01, 1.042092e-04],
    ),
    (
        {"plant.type": "duffing", "plant.k3": 15.0, "controller.law": "rfpt",
         "simulation.t_end": 5.0},
        [5.001526e-02, 5.000837e-03, 1.585362e-04, 1.500161e01, 0.0],
    ),
    (
        {"plant.type": "arm2", "plant.m2": 1.5, "simulation.t_end": 3.0},
        [6.406027e-02, 4.150497e-03, 9.754354e-05, 4.233297e01, 1.248501e-02],
    ),
    (
        {"plant.type": "bergman", "plant.p3": 2.5175e-5, "simulation.t_end": 300},
        [2.315825e-03, 5.334493e-04, 1.452513e-01, 1.437671e04, 1.529616e-04],
    ),
    (
        {"plant.type": "bergman", "initial.M": 3.0, "model.w": 0.0, "simulation.t_end": 300},
        [1.380444e-02, 2.349912e-03, 2.254044e01, 1.935165e04, 1.508519e-02],
    ),
    (
        {"plant.m2": 1.5, "controller.law": "rfpt", "simulation.t_end": 3.0},
        [2.607025e-03, 2.607048e-04, 1.093390e-05, 5.182552e00, 0.0],
    ),
]
CHECKED = ["sigma_d_max", "sigma_q_max", "error_max", "force_max", "phi_max"]


@pytest.mark.parametrize("overrides, expected", SPEC_CHECKS)
def test_spec_check_values(overrides, expected):
    s = fpijax.run(None, **overrides).summary
    for name, value in zip(CHECKED, expected):
        if value == 0.0:
            assert s[name] == 0.0
        else:
            # SPEC prints 7 significant digits: agreement to ~1e-6 relative.
            assert rel(s[name], value) < 1e-6, (name, s[name], value)
    assert not s["diverged"] and np.isnan(s["t_diverged"]) and s["overflow"] == 0


@pytest.fixture(scope="module")
def exact():
    return fpijax.run("sweeps/exact.yaml")


def test_exact_model_tracks_and_sits_at_the_floor(exact):
    s = exact.summary
    assert s["error_max"] < 3e-5  # "tracks to about 1e-5 m"
    assert 1e-5 < s["sigma_d_max"] < 1e-3  # small, not zero: the discretisation floor
    assert s["sigma_q_max"] < s["sigma_d_max"]
    assert not s["diverged"]


def test_summaries_equal_reductions_of_the_traces(exact):
    # The summary comes from the sweep's batched program (so that run and sweep agree bitwise
    # at a point) and the traces from the traced program: fused differently, they agree to
    # rounding (4.6e-14 relative measured on sigma_d_max), not bit for bit.
    tr, s = exact.traces, exact.summary
    np.testing.assert_allclose(s["sigma_d_max"], np.max(tr["sigma_d"]), rtol=1e-12)
    np.testing.assert_allclose(s["sigma_d_rms"], np.sqrt(np.mean(tr["sigma_d"] ** 2)), rtol=1e-12)
    np.testing.assert_allclose(s["error_rms"], np.sqrt(np.mean(tr["error"] ** 2)), rtol=1e-12)
    np.testing.assert_allclose(s["force_max"], np.max(np.abs(tr["force"])), rtol=1e-12)
    np.testing.assert_allclose(s["phi_max"], np.max(np.abs(tr["phi"])), rtol=1e-12)
    # Traces follow SPEC: t_n = n τ, the plant starts on the nominal trajectory, e0 = q2N − q2.
    np.testing.assert_allclose(tr["t"], np.arange(tr["t"].size) * 1e-3, atol=1e-15)
    assert tr["q2"][0] == tr["q2_nominal"][0]
    np.testing.assert_allclose(tr["error"], tr["q2_nominal"] - tr["q2"], atol=1e-15)
    np.testing.assert_allclose(tr["spring1_elongation"], tr["q1"] - tr["q2"] - 0.1, atol=1e-15)
    assert tr["phi"][0] == 0.0  # adaptation starts at cycle 1


def test_t_skip_restricts_the_summaries(exact):
    s = fpijax.run("sweeps/exact.yaml", simulation__t_skip=5.0).summary
    tr = exact.traces
    late = tr["t"] >= 5.0
    np.testing.assert_allclose(
        s["sigma_d_rms"], np.sqrt(np.mean(tr["sigma_d"][late] ** 2)), rtol=1e-12
    )
    np.testing.assert_allclose(s["error_max"], np.max(np.abs(tr["error"][late])), rtol=1e-12)


def test_free_motion_leaves_the_nominal_trajectory(exact):
    tr = exact.traces
    assert tr["q2_free"][0] == tr["q2"][0]
    assert np.max(np.abs(tr["q2_free"] - tr["q2_nominal"])) > 0.05


def test_adaptive_control_reduces_the_m2_error_tenfold():
    adaptive = fpijax.run(None, plant__m2=2.0).summary
    plain = fpijax.run(None, plant__m2=2.0, controller__adaptive=False).summary
    assert adaptive["error_max"] * 10 <= plain["error_max"]
    assert plain["phi_max"] == 0.0 and adaptive["phi_max"] > 0.0


def test_friction_diverges_without_adaptation_and_is_tracked_with_it():
    plain = fpijax.run(None, plant__b1=1.0, plant__b2=1.0, controller__adaptive=False)
    adaptive = fpijax.run(None, plant__b1=1.0, plant__b2=1.0).summary
    s = plain.summary
    assert s["diverged"] is True and 0.0 < s["t_diverged"] < 10.0
    assert not adaptive["diverged"] and adaptive["error_max"] < 1e-3
    # After the divergence, the traces hold NaN and the summaries only earlier cycles.
    n = int(round(s["t_diverged"] / 1e-3))
    tr = plain.traces
    assert np.all(np.isnan(tr["error"][n:])) and np.all(np.isfinite(tr["error"][:n]))
    # The summary is the sweep's batched program, the traces the traced one: a few ulp apart.
    assert s["error_max"] == pytest.approx(np.max(np.abs(tr["error"][:n])), rel=1e-12)
    assert s["error_max"] <= 1.0


def test_m2_matters_more_than_m1():
    """The paper's §4.1.2–3: the same relative error in m2 is more significant than in m1."""
    m1 = fpijax.run(None, plant__m1=2.0, simulation__t_end=5.0).summary
    m2 = fpijax.run(None, plant__m2=2.0, simulation__t_end=5.0).summary
    floor = fpijax.run(None, simulation__t_end=5.0).summary
    assert m2["sigma_d_max"] > 2 * m1["sigma_d_max"] > 2 * floor["sigma_d_max"]
    assert m2["sigma_q_max"] > 2 * m1["sigma_q_max"]


def test_divergence_is_flagged_not_raised():
    """A plant far from the model with a tight error limit: flagged, with NaN statistics
    only if nothing was counted."""
    s = fpijax.run(
        None,
        plant__m2=2.0,
        controller__adaptive=False,
        simulation__error_limit=2e-5,
        simulation__t_end=3.0,
    ).summary
    assert s["diverged"] and np.isfinite(s["t_diverged"])
    assert np.isfinite(s["sigma_d_max"])


def test_a_diverged_run_summarises_exactly_the_cycles_before_divergence():
    """SPEC §4: from the diverging cycle n on the point's carry is frozen. fpijax freezes
    what the outputs read (accumulators, traces) and lets the dead memory run on; the
    summaries must equal, bit for bit, those of the same run stopped before cycle n, and
    the traces must be NaN from cycle n on."""
    kw = dict(plant__m2=2.0, controller__adaptive=False, simulation__error_limit=2e-5)
    full = fpijax.run(None, simulation__t_end=3.0, **kw)
    assert full.summary["diverged"]
    n = int(round(full.summary["t_diverged"] / 1e-3))
    assert 10 < n < 3000
    cut = fpijax.run(None, simulation__t_end=n * 1e-3, **kw)
    assert not cut.summary["diverged"]
    for name in ("sigma_d_max", "sigma_d_rms", "sigma_q_max", "sigma_q_rms", "error_max",
                 "error_rms", "force_max", "phi_max", "overflow"):
        assert full.summary[name] == cut.summary[name], name
    q2 = np.asarray(full.traces["q2"])
    assert np.isfinite(q2[:n]).all() and np.isnan(q2[n:]).all()


def test_initial_overrides_and_response_start():
    r = fpijax.run(None, initial__v2=0.01, simulation__t_end=0.5)
    assert r.traces["v2"][0] == 0.01
    start = fpijax.run(None, controller__response="start", plant__m2=1.5, simulation__t_end=3.0)
    average = fpijax.run(None, plant__m2=1.5, simulation__t_end=3.0)
    # Both realize the same law, measured two ways: close, but not identical.
    assert start.summary["sigma_d_max"] != average.summary["sigma_d_max"]
    assert rel(start.summary["error_max"], average.summary["error_max"]) < 0.5


def test_five_lambdas_equal_one_common_lambda():
    common = fpijax.run(None, controller__Lambda=15.0, simulation__t_end=1.0).summary
    five = fpijax.run(None, controller__Lambda=[15.0] * 5, simulation__t_end=1.0).summary
    assert common["sigma_d_max"] == five["sigma_d_max"]
