"""The significance ratios of SPEC §8: each point's metric over its own exact-model floor."""

import numpy as np
import oracle
import pytest

import fpijax

SHORT = {"simulation": {"t_end": 1.0}}


def test_sweep_ratios_equal_separate_floor_runs_over_plant_and_model_keys():
    """A grid over plant.m2 × model.m2 (× adaptive): every point's ratio is its metric over a
    separate run with the plant at that point's model, to 1e-12."""
    cfg = {
        **SHORT,
        "sweep": {
            "plant.m2": {"values": [0.8, 1.3]},
            "model.m2": {"values": [1.0, 1.2]},
            "controller.adaptive": {"values": [False, True]},
        },
    }
    result = fpijax.sweep(cfg)
    for i, pm2 in enumerate([0.8, 1.3]):
        for j, mm2 in enumerate([1.0, 1.2]):
            for k, adaptive in enumerate([False, True]):
                point = {"plant.m2": pm2, "model.m2": mm2, "controller.adaptive": adaptive}
                floor = fpijax.run(SHORT, **{**point, "plant.m2": mm2}).summary
                for ratio, metric in (
                    ("sigma_d_ratio", "sigma_d_max"),
                    ("sigma_q_ratio", "sigma_q_max"),
                ):
                    got = result.summary[ratio][i, j, k]
                    want = result.summary[metric][i, j, k] / floor[metric]
                    assert abs(got - want) <= 1e-12 * want, (point, ratio, got, want)


def test_run_ratio_equals_the_sweep_ratio_and_is_one_at_the_floor():
    run = fpijax.run(SHORT, **{"plant.m2": 1.3}).summary
    sweep = fpijax.sweep({**SHORT, "sweep": {"plant.m2": {"values": [1.0, 1.3]}}})
    np.testing.assert_allclose(sweep.summary["sigma_d_ratio"][1], run["sigma_d_ratio"], rtol=1e-12)
    assert sweep.summary["sigma_d_ratio"][0] == 1.0 and sweep.summary["sigma_q_ratio"][0] == 1.0


@pytest.mark.parametrize(
    "overrides",
    [
        {"plant.m2": 2.0, "simulation.t_end": 1.0},
        {"plant.m2": 1.4, "model.k1": 120.0, "simulation.t_end": 1.0},
        {"plant.type": "duffing", "plant.k3": 13.0, "model.m": 1.2, "simulation.t_end": 2.0},
        {"plant.type": "bergman", "plant.p3": 3.0e-5, "simulation.t_end": 120.0},
    ],
)
def test_ratios_agree_with_the_independent_implementation(overrides):
    ours = fpijax.run(None, **overrides).summary
    ref = oracle.simulate(overrides, ratios=True)
    for name in ("sigma_d_ratio", "sigma_q_ratio"):
        np.testing.assert_allclose(ours[name], ref[name], rtol=1e-6)


def test_ratio_is_nearly_independent_of_D():
    """SPEC §8: 287 at D = 1e4 and 284 at D = 1e5 for m2 = 2 (independent implementation)."""
    at = {
        D: fpijax.run("sweeps/exact.yaml", **{"plant.m2": 2.0, "controller.D": D}).summary
        for D in (1.0e4, 1.0e5)
    }
    assert abs(at[1.0e4]["sigma_d_ratio"] - 287) < 1 and abs(at[1.0e5]["sigma_d_ratio"] - 284) < 1
    # while the raw metric shrinks as 1/D
    assert 9 < at[1.0e4]["sigma_d_max"] / at[1.0e5]["sigma_d_max"] < 11


def test_a_diverging_floor_gives_nan_ratios_and_says_why():
    s = fpijax.run(SHORT, **{"plant.m2": 1.3, "simulation.error_limit": 1e-9}).summary
    assert s["floor_diverged"] is True
    assert np.isnan(s["sigma_d_ratio"]) and np.isnan(s["sigma_q_ratio"])
