"""The response mismatch (docs/method.md, "A reading that does not depend on dt or D"):
mismatch_max = max |r_real − r_def| and mismatch_rel = mismatch_max / max |y_N^(r)|,
against an independent implementation's check values, the traces, and its own scaling."""

import numpy as np
import pytest

import fpijax

# An independent implementation of the method, 10 s runs at the paper's defaults:
# (overrides, sigma_d_max, error_max, mismatch_max, mismatch_rel).
CHECK = [
    ({"plant.m2": 2.0}, 1.165506e-01, 4.522514e-05, 1.154874e03, 1.648050e00),
    ({"plant.m1": 1.1}, 4.216960e-03, 1.410933e-05, 4.213585e01, 6.012947e-02),
]


@pytest.mark.parametrize("case", CHECK, ids=[str(c[0]) for c in CHECK])
def test_check_values_of_the_independent_implementation(case):
    overrides, *want = case
    s = fpijax.run(None, **overrides).summary
    got = [s["sigma_d_max"], s["error_max"], s["mismatch_max"], s["mismatch_rel"]]
    np.testing.assert_allclose(got, want, rtol=1e-6)


@pytest.mark.parametrize(
    "overrides",
    [
        {"plant.m2": 1.3, "simulation.t_end": 0.5},
        {"plant.type": "arm2", "plant.m2": 1.5, "simulation.t_end": 0.5},  # Euclidean, m = 2
        {"plant.m2": 1.3, "controller.law": "rfpt", "simulation.t_end": 0.5},
        {"plant.m2": 1.3, "controller.adaptive": False, "simulation.t_end": 0.5},
    ],
    ids=["two_mass", "arm2", "rfpt", "fixed"],
)
def test_mismatch_max_is_the_largest_mispredicted_response_of_the_traces(overrides):
    result = fpijax.run(None, **overrides)
    tr, s = result.traces, result.summary
    diff = (tr["r_real"] - tr["r_def"]).reshape(len(tr["t"]), -1)  # (cycles, m)
    want = np.max(np.linalg.norm(diff, axis=1))
    np.testing.assert_allclose(s["mismatch_max"], want, rtol=1e-12)


def test_a_constant_setpoint_demands_nothing_so_mismatch_rel_is_nan():
    still = {
        "plant.type": "duffing",
        "nominal.kind": "sine",
        "nominal.amplitude": 0.0,
        "nominal.omega": 1.0,
        "nominal.offset": 0.5,
        "plant.k3": 15.0,
        "simulation.t_end": 1.0,
    }
    s = fpijax.run(None, **still).summary
    assert s["mismatch_max"] > 0 and np.isnan(s["mismatch_rel"])


# six runs at dt down to 5e-4; the check values stay fast in
# test_check_values_of_the_independent_implementation
@pytest.mark.slow
def test_the_floor_scales_with_dt_and_a_parameter_error_does_not():
    """The independent implementation: the floor's mismatch_rel is 5.79e-3 / 1.166e-2 /
    2.89e-3 at dt = 1e-3 / 2e-3 / 5e-4 (∝ τ); plant.m1 0.9 gives 0.0629 / 0.0650 / 0.0619."""
    floor, m1 = {}, {}
    for dt in (5e-4, 1e-3, 2e-3):
        s = fpijax.run(None, **{"plant.m1": 0.9, "simulation.dt": dt}).summary
        m1[dt] = s["mismatch_rel"]
        floor[dt] = fpijax.run(None, **{"simulation.dt": dt}).summary["mismatch_rel"]
    np.testing.assert_allclose(
        [floor[1e-3], floor[2e-3], floor[5e-4]], [5.79e-3, 1.166e-2, 2.89e-3], rtol=5e-3
    )
    np.testing.assert_allclose([m1[1e-3], m1[2e-3], m1[5e-4]], [0.0629, 0.0650, 0.0619], rtol=5e-3)
