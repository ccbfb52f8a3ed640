"""Local sensitivities: forward-mode derivatives through the whole scan against central
finite differences, finiteness at the degenerate points, outputs and the CLI."""

import importlib
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fpijax.io._config import ConfigError, load_config
from fpijax._params import from_config
from fpijax.batch._sweep import evaluate_points

# The package re-exports the function `fpijax.analysis._sensitivity`, which shadows the module name.
S = importlib.import_module("fpijax.analysis._sensitivity")

SHORT = {"simulation.t_end": 0.5}
# Central-difference steps in ln p. Near the exact-model point the rms summaries are a cusp
# rounded at the scale of their floor (about 1e-4 relative here), so the step that resolves
# the derivative differs by key and summary: the test asks that the differences converge to
# the autodiff value, i.e. agree within 1 % at one of these steps.
STEPS = (1e-4, 1e-5, 1e-6, 1e-7)
# A derivative this far below the largest of its row is "tiny" (rounding level in FD).
TINY = 1e-5


def central_differences(config, keys, steps=STEPS):
    """FD[h][summary] (K,) of ∂summary/∂ln p (keys with value 0: ∂/∂p), by the sweep engine."""
    base = S.base_values(config, keys)
    values = {k: [] for k in keys}
    for h in steps:
        for j in range(len(keys)):
            for sign in (1.0, -1.0):
                for i, k in enumerate(keys):
                    if i != j:
                        values[k].append(base[i])
                    elif base[i] == 0:
                        values[k].append(sign * h)
                    else:
                        values[k].append(base[i] * np.exp(sign * h))
    values = {k: np.array(v) for k, v in values.items()}
    points = len(steps) * len(keys) * 2
    out, _ = evaluate_points(config, values, batch_size=points, progress=False)
    fd = {}
    for n_h, h in enumerate(steps):
        fd[h] = {}
        for name in S.SMOOTH_SUMMARIES:
            y = out[name][n_h * 2 * len(keys) : (n_h + 1) * 2 * len(keys)].reshape(len(keys), 2)
            fd[h][name] = (y[:, 0] - y[:, 1]) / (2 * h)
    return fd


@pytest.fixture(scope="module", params=[{}, {"plant.m2": 1.2}], ids=["exact", "m2=1.2"])
def point(request):
    config = load_config(None, {**SHORT, **request.param})
    result = S.sensitivity(config)
    return config, result, central_differences(config, S.PLANT_KEYS)


def test_forward_mode_matches_central_differences(point):
    config, result, fd = point
    assert result.finite
    checked = 0
    for name in S.SMOOTH_SUMMARIES:
        row = result.d_log[name]
        big = max(abs(v) for v in row.values())
        for j, key in enumerate(S.PLANT_KEYS):
            exact = row[key] if result.base[key] != 0 else result.d_abs[name][key]
            if abs(exact) < TINY * big:
                continue
            best = min(abs(fd[h][name][j] / exact - 1) for h in STEPS)
            assert best < 0.01, (name, key, exact, [fd[h][name][j] for h in STEPS])
            checked += 1
    assert checked >= 20  # m1, m2, k1, k2, l1, l2, b1, b2 for each summary
    if config.plant.m2 != config.model.m2:
        # Away from the floor, the m2 derivative is far from any cusp: h = 1e-5 alone
        # gives 1e-4.
        j = S.PLANT_KEYS.index("plant.m2")
        for name in S.SMOOTH_SUMMARIES:
            assert fd[1e-5][name][j] == pytest.approx(result.d_log[name]["plant.m2"], rel=1e-4)


def test_zero_valued_keys_have_zero_log_derivative_and_a_finite_absolute_one(point):
    _, result, _ = point
    for key in ("plant.b1", "plant.b2"):
        assert result.base[key] == 0.0
        for name in S.SMOOTH_SUMMARIES:
            assert result.d_log[name][key] == 0.0
            assert np.isfinite(result.d_abs[name][key])
    assert "plant.b1 is 0 here" in result.table()


DEGENERATE = [
    # The augmentation clip: |r| >= D on most cycles (overflow counted).
    ({"controller.D": 10.0}, "overflow"),
    # The divergence freeze: |e0| > error_limit after a few cycles.
    ({"simulation.error_limit": 1e-6, "plant.m2": 2.0}, "diverged"),
    # No adaptation: phi = 0, the rotation's plane is never used.
    ({"controller.adaptive": False}, None),
    # Exact model with the instantaneous response: sigma_q is 0 (to rounding) on every cycle,
    # so sigma_q_rms is √0 or nearly (the guarded NaN origin, simulate.finalize).
    ({"controller.response": "start"}, "zero_rms"),
]


@pytest.mark.parametrize("overrides, what", DEGENERATE, ids=[w or "plain" for _, w in DEGENERATE])
def test_gradients_finite_at_degenerate_points(overrides, what):
    result = S.sensitivity(None, **{**SHORT, **overrides})
    assert result.finite, result.d_abs
    if what == "overflow":
        assert result.summary["overflow"] > 0
    if what == "diverged":
        assert result.summary["diverged"]
    if what == "zero_rms":
        assert result.values["sigma_q_rms"] < 1e-15  # 0 up to the rounding of the fused jvp


def test_one_cycle_run_has_finite_gradients():
    """One cycle: e0 = 0 there (the plant starts on the nominal), so error_rms = sqrt(0)."""
    result = S.sensitivity(None, **{"simulation.t_end": 1e-3})
    assert result.values["error_rms"] == 0.0
    assert result.finite


def test_the_only_nan_origin_is_the_unguarded_sqrt_of_a_zero_rms():
    """Without the guard, a NaN tangent appears exactly where an rms summary is 0 (the
    √ in simulate.finalize), and nowhere else."""
    config = load_config(None, {**SHORT, "controller.response": "start"})
    params, static = from_config(config)
    keys, names = S.PLANT_KEYS, S.SMOOTH_SUMMARIES

    def f(values):
        return S.summaries_at(values, params, static, keys, names)[0]

    values = jnp.asarray(S.base_values(config, keys))
    raw = np.asarray(jax.jit(jax.jacfwd(f))(values))
    value = np.asarray(jax.jit(f)(values))
    nan_rows = np.isnan(raw).any(axis=1)
    assert np.all(nan_rows <= (value == 0))


def test_ranking_at_m2_error_puts_m2_first_and_the_spring_details_last():
    """10 s runs at plant.m2 = 1.2 (the paper's §4.1.3): m2 dominates; kc, k6 and eps, which
    act only when spring 1 compresses (never, in the biased operation), come last."""
    result = S.sensitivity(None, **{"plant.m2": 1.2})
    ranking = [k for k, _ in result.ranking("sigma_d_rms")]
    assert ranking[0] == "plant.m2"
    assert set(ranking[6:9]) == {"plant.kc", "plant.k6", "plant.eps"}
    assert abs(result.d_log["sigma_d_rms"]["plant.kc"]) < 1e-5 * abs(
        result.d_log["sigma_d_rms"]["plant.m2"]
    )


def test_save_writes_json_and_tornado(tmp_path, point):
    _, result, _ = point
    out = result.save(tmp_path / "s")
    data = json.loads((out / "sensitivity.json").read_text())
    assert set(data) >= {"point", "d_log"}
    assert data["point"]["simulation"]["t_end"] == 0.5
    assert set(data["d_log"]) == set(S.SMOOTH_SUMMARIES)
    assert set(data["d_log"]["sigma_d_rms"]) == set(S.PLANT_KEYS)
    assert (out / "sensitivity.png").stat().st_size > 10_000
    ax = result.plot("sigma_q_rms")
    assert len(ax.patches) == len(S.PLANT_KEYS)


def test_bad_keys_are_refused():
    with pytest.raises(ConfigError, match="plant.mass"):
        S.sensitivity(None, keys=["plant.mass"])
    with pytest.raises(ConfigError, match="simulation.t_end"):
        S.sensitivity(None, keys=["simulation.t_end"])
    with pytest.raises(ConfigError, match="sigma_d_max"):
        S.sensitivity(None, summaries=["sigma_d_max"])


def test_cli_sensitivity(tmp_path, capsys):
    from fpijax.cli._analysis import main

    out = tmp_path / "cli"
    argv = ["sensitivity", "sweeps/m2.yaml", "--set", "simulation.t_end=0.2", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "rank" in text and "plant.m2" in text
    assert (out / "sensitivity.json").exists() and (out / "sensitivity.png").exists()
    assert main(argv) == 2  # refuses to overwrite without --force
    assert "--force" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 0
