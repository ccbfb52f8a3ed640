"""Local sensitivities: forward-mode derivatives through the whole scan against central
finite differences (two_mass, duffing, bergman), finiteness at the degenerate points, units
from the plant declaration, outputs and the CLI."""

import importlib
import json

import numpy as np
import pytest
from helpers import assert_drawn

import fpijax
import fpijax.cli
from fpijax._errors import ConfigError
from fpijax.batch._sweep import evaluate_points
from fpijax.config._load import load_config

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


def central_differences(config, keys=None, steps=STEPS):
    """FD[h][summary] (K,) of ∂summary/∂ln p (keys with value 0: ∂/∂p), by the sweep engine.
    ``keys`` defaults to every plant.* parameter of the config's plant type."""
    keys = S.plant_keys(config) if keys is None else keys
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
    return config, result, central_differences(config)


def agreeing(result, fd, steps=STEPS):
    """How many derivatives agree with the central differences within 1 % at one of the
    steps (tiny ones skipped); fails on the first that does not."""
    checked = 0
    for name in S.SMOOTH_SUMMARIES:
        row = result.d_log[name]
        big = max(abs(v) for v in row.values())
        for j, key in enumerate(result.keys):
            exact = row[key] if result.base[key] != 0 else result.d_abs[name][key]
            if abs(exact) < TINY * big:
                continue
            best = min(abs(fd[h][name][j] / exact - 1) for h in steps)
            assert best < 0.01, (name, key, exact, [fd[h][name][j] for h in steps])
            checked += 1
    return checked


def test_forward_mode_matches_central_differences(point):
    config, result, fd = point
    assert result.finite
    assert result.keys == S.plant_keys(config)
    assert agreeing(result, fd) >= 20  # m1, m2, k1, k2, l1, l2, b1, b2 for each summary
    if config.plant.m2 != config.model.m2:
        # Away from the floor, the m2 derivative is far from any cusp: h = 1e-5 alone
        # gives 1e-4.
        j = result.keys.index("plant.m2")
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


def test_zero_valued_keys_take_an_absolute_step_in_the_chart_and_the_ranking(point):
    """b1 = b2 = 0: not "no effect by definition" but ∂/∂p × 1 N s/m, named so."""
    _, result, _ = point
    assert result.absolute == ("plant.b1", "plant.b2")
    for name in S.SMOOTH_SUMMARIES:
        assert result.effect[name]["plant.b1"] == result.d_abs[name]["plant.b1"] * S.ZERO_SCALE
        assert result.effect[name]["plant.m2"] == result.d_log[name]["plant.m2"]
        assert result.reading(name)["plant.b1"] != 0.0
    ax = result.plot("sigma_d_rms")
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert "plant.b1: ∂/∂p × 1 N s/m (value 0)" in labels
    assert "plant.m2" in labels
    i = labels.index("plant.b1: ∂/∂p × 1 N s/m (value 0)")
    bar = ax.patches[i]
    assert bar.get_hatch() == "///"
    assert bar.get_width() == pytest.approx(result.reading("sigma_d_rms")["plant.b1"])
    assert "per 1 N s/m (value 0)" in result.table()
    data = result.to_dict()
    assert data["absolute_step"] == {"keys": ["plant.b1", "plant.b2"], "scale": 1.0}


def test_sigma_reads_in_floors_of_a_separate_floor_run(point):
    """d_ratio = ∂(rms σ / rms σ of the floor)/∂ln p; for plant keys the floor does not
    move, so it is the raw derivative over the floor run's value (that of a separate run
    with plant = model)."""
    config, result, _ = point
    floor_run = fpijax.run(fpijax.load_config(config, {"plant.m2": config.model.m2}))
    for name in ("sigma_d_rms", "sigma_q_rms"):
        assert result.floor[name] == pytest.approx(floor_run.summary[name], rel=1e-9)
        for key in result.keys:
            assert result.d_ratio[name][key] == pytest.approx(
                result.effect[name][key] / result.floor[name], rel=1e-12
            )
    assert "error_rms" not in result.d_ratio
    ax = result.plot("sigma_d_rms")
    assert ax.get_xlabel().endswith("(-)") and "floor" in ax.get_xlabel()
    assert "× its floor" in ax.get_title()
    assert "d(sigma_d_rms/floor)" in result.table()


def test_model_and_controller_keys_move_the_floor_too():
    """For model.* and other sections the floor run moves with the key: d_ratio subtracts
    its tangent, and equals central differences of the ratio itself."""
    base = {**SHORT, "plant.m2": 1.2}
    keys = ["model.m2", "controller.lam"]
    result = S.sensitivity(None, keys=keys, summaries=["sigma_d_rms"], **base)
    for key in keys:
        value, h = result.base[key], 1e-5
        ratios = []
        for sign in (1.0, -1.0):
            shifted = S.sensitivity(
                None,
                keys=["plant.m1"],
                summaries=["sigma_d_rms"],
                **{**base, key: value * np.exp(sign * h)},
            )
            ratios.append(shifted.values["sigma_d_rms"] / shifted.floor["sigma_d_rms"])
        fd = (ratios[0] - ratios[1]) / (2 * h)
        assert result.d_ratio["sigma_d_rms"][key] == pytest.approx(fd, rel=1e-4)
    # Without the floor's own tangent the model key would read differently.
    raw = result.effect["sigma_d_rms"]["model.m2"] / result.floor["sigma_d_rms"]
    assert abs(raw - result.d_ratio["sigma_d_rms"]["model.m2"]) > 0.01 * abs(raw)


def test_progress_says_what_is_done(capsys):
    result = S.sensitivity(None, progress=True, **{"simulation.t_end": 0.2})
    err = capsys.readouterr().err
    assert "sensitivity: compiling forward mode for 11 keys of two_mass" in err
    assert "sensitivity: running 11 tangents" in err
    assert {"compile_seconds", "run_seconds", "wall_seconds"} <= set(result.timings)
    S.sensitivity(None, **{"simulation.t_end": 0.2})
    assert capsys.readouterr().err == ""  # silent by default


DEGENERATE = [
    # The augmentation clip: |r| >= D on most cycles (overflow counted).
    ({"controller.D": 10.0}, "overflow"),
    # The divergence freeze: |e0| > error_limit after a few cycles.
    ({"simulation.error_limit": 1e-6, "plant.m2": 2.0}, "diverged"),
    # No adaptation: phi = 0, the rotation's plane is never used.
    ({"controller.adaptive": False}, None),
    # Exact model with the instantaneous response: sigma_q is 0 (to rounding) on every cycle,
    # so sigma_q_rms is √ of nearly 0.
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
        # σ_q is the angle between two forces equal up to a few ulps (Q and Q̂(r_real), with
        # r_real = r_def exactly in exact arithmetic): a few eps rad, whatever the fusion.
        assert result.values["sigma_q_rms"] < 64 * np.finfo(float).eps


def test_an_rms_of_exactly_zero_has_a_zero_tangent():
    """One cycle: e0 = 0 there (the plant starts on the nominal), so error_rms = √0, whose
    derivative is infinite. The tangents are jacfwd's own (nothing patches them): the double
    where in fpijax._loop.finalize makes them exactly 0, where a bare √ gives NaN."""
    result = S.sensitivity(None, **{"simulation.t_end": 1e-3})
    assert result.values["error_rms"] == 0.0
    assert result.finite
    assert all(v == 0.0 for v in result.d_abs["error_rms"].values())
    assert any(v != 0.0 for v in result.d_abs["sigma_d_rms"].values())


def test_ranking_at_m2_error_puts_m2_first_and_the_spring_details_last():
    """10 s runs at plant.m2 = 1.2 (the paper's §4.1.3): m2 dominates; kc, k6 and eps, which
    act only when spring 1 compresses (never, in the biased operation), come last."""
    result = S.sensitivity(None, **{"plant.m2": 1.2})
    ranking = [k for k, _ in result.ranking("sigma_d_rms")]
    assert ranking[0] == "plant.m2"
    # b1 and b2 (value 0) rank by their absolute step, above the spring details.
    assert set(ranking[-3:]) == {"plant.kc", "plant.k6", "plant.eps"}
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
    assert set(data["d_log"]["sigma_d_rms"]) == set(result.keys)
    assert data["units"]["summaries"] == {
        "sigma_d_rms": "rad",
        "sigma_q_rms": "rad",
        "error_rms": "m",
    }
    assert data["units"]["keys"]["plant.k1"] == "N/m"
    assert_drawn(out / "sensitivity.png")
    ax = result.plot("sigma_q_rms")
    assert len(ax.patches) == len(result.keys)


def test_bad_keys_are_refused():
    with pytest.raises(ConfigError, match="plant.mass"):
        S.sensitivity(None, keys=["plant.mass"])
    with pytest.raises(ConfigError, match="simulation.t_end"):
        S.sensitivity(None, keys=["simulation.t_end"])
    with pytest.raises(ConfigError, match="sigma_d_max"):
        S.sensitivity(None, summaries=["sigma_d_max"])


def test_vector_and_foreign_keys_are_refused():
    with pytest.raises(ConfigError, match="nominal.amplitude is a vector key"):
        S.sensitivity({"plant": {"type": "arm2"}}, keys=["nominal.amplitude"])
    with pytest.raises(ConfigError, match="plant.m2.*'duffing'"):
        S.sensitivity({"plant": {"type": "duffing"}}, keys=["plant.m2"])


# ---------------------------------------------------------------------------------------
# Other plant types: the keys and units come from the plant declaration
# ---------------------------------------------------------------------------------------


def test_duffing_matches_central_differences_at_the_exact_model():
    config = load_config({"plant": {"type": "duffing"}, "simulation": {"t_end": 2.0}})
    result = S.sensitivity(config)
    assert result.keys == ("plant.m", "plant.b", "plant.k", "plant.k3")
    assert result.finite and not result.summary["diverged"]
    assert agreeing(result, central_differences(config)) == 12  # 4 keys x 3 summaries
    table = result.table()
    assert "d error_rms (m)" in table and "N/m^3" in table


BERGMAN_P3 = {"plant": {"type": "bergman", "p3": 2.5175e-5}, "simulation": {"t_end": 300.0}}


def test_bergman_at_a_p3_error():
    """plant.p3 at half the model's value (SPEC §7.4). Measured: raising the plant's p3
    towards the model's lowers σ_d; the basal glucose Gb leads error_rms (a 1 % error in Gb
    is a 1.4 mg/dL offset); p3 ranks above p1 and p2 on sigma_d_rms; without a meal
    (M ≡ 0) w and meal_tau have no effect at all."""
    config = load_config(BERGMAN_P3)
    result = S.sensitivity(config)
    assert result.finite and not result.summary["diverged"]
    assert len(result.keys) == 9
    assert agreeing(result, central_differences(config)) == 21  # all but w and meal_tau
    d = result.d_log["sigma_d_rms"]
    assert d["plant.p3"] < 0
    sigma_rank = [k for k, _ in result.ranking("sigma_d_rms")]
    assert sigma_rank.index("plant.p3") < min(
        sigma_rank.index("plant.p1"), sigma_rank.index("plant.p2")
    )
    assert result.ranking("error_rms")[0][0] == "plant.Gb"
    for name in S.SMOOTH_SUMMARIES:
        assert result.d_abs[name]["plant.w"] == 0.0
        assert result.d_abs[name]["plant.meal_tau"] == 0.0
    assert result.unit("error_rms") == "mg/dL"
    table = result.table("error_rms")
    assert "d error_rms (mg/dL)" in table and "1/min^2 per uU/mL" in table
    ax = result.plot("error_rms")
    assert "(mg/dL)" in ax.get_xlabel() and ax.get_title().endswith("mg/dL")


def test_help_names_each_commands_own_example(capsys):
    for command, example in (
        ("sensitivity", "sweeps/exact.yaml"),
        ("identify", "sweeps/identify.yaml"),
        ("gsa", "sweeps/gsa.yaml"),
    ):
        with pytest.raises(SystemExit):
            fpijax.cli.main([command, "--help"])
        assert f"(e.g. {example})" in " ".join(capsys.readouterr().out.split())


def test_cli_sensitivity(tmp_path, capsys):
    main = fpijax.cli.main
    out = tmp_path / "cli"
    argv = ["sensitivity", "sweeps/m2.yaml", "--set", "simulation.t_end=0.2", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert text.startswith("sensitivity 'm2' (two_mass): computing d summary / d ln p")
    assert "rank" in text and "plant.m2" in text
    assert (out / "sensitivity.json").exists() and (out / "sensitivity.png").exists()
    assert main(argv) == 2  # refuses to overwrite without --force
    assert "--force" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 0


# ---------------------------------------------------------------------------------------
# A model form (SPEC §9.2): the floor is the model controlling itself
# ---------------------------------------------------------------------------------------

ARM2_FORM = {"plant": {"type": "arm2"}, "model": {"type": "arm2_no_coriolis", "m2": 1.1},
             "simulation": {"t_end": 0.3}}


def _form_floor_run(m2: float) -> dict:
    """The model controlling itself, run directly: arm2_no_coriolis as its own plant."""
    return fpijax.run({"plant": {"type": "arm2_no_coriolis", "m2": m2}, "model": {"m2": m2},
                       "simulation": ARM2_FORM["simulation"]}).summary


@pytest.mark.slow  # a model form's fit (or floor): a second program
def test_a_model_form_reads_against_the_model_controlling_itself():
    keys = ["plant.m2", "model.m2"]
    result = S.sensitivity(ARM2_FORM, keys=keys, summaries=["sigma_d_rms"])
    floor = _form_floor_run(1.1)["sigma_d_rms"]
    assert result.floor["sigma_d_rms"] == pytest.approx(floor, rel=1e-9)
    point = fpijax.run(ARM2_FORM).summary
    assert result.values["sigma_d_rms"] == pytest.approx(point["sigma_d_rms"], rel=1e-9)
    # plant.m2: the floor's plant is the model, so it does not move.
    d = result.d_ratio["sigma_d_rms"]
    assert d["plant.m2"] == pytest.approx(result.effect["sigma_d_rms"]["plant.m2"] / floor,
                                          rel=1e-12)
    # model.m2 moves both: central differences of the ratio over separate runs.
    h, ratios = 1e-5, []
    for sign in (1.0, -1.0):
        m2 = 1.1 * np.exp(sign * h)
        alone = fpijax.run(ARM2_FORM, **{"model.m2": m2}).summary["sigma_d_rms"]
        ratios.append(alone / _form_floor_run(m2)["sigma_d_rms"])
    assert d["model.m2"] == pytest.approx((ratios[0] - ratios[1]) / (2 * h), rel=1e-4)


# ---------------------------------------------------------------------------------------
# The result protocol
# ---------------------------------------------------------------------------------------


BOOKKEEPING = ("fpijax-", ".fpijax")  # the result directory's listing and lock


def test_the_result_protocol(tmp_path, point):
    from fpijax._result import Result

    _, result, _ = point
    assert isinstance(result, Result)
    data = result.to_dict()
    assert json.loads(json.dumps(data, allow_nan=False)) == data  # plain JSON-able data
    assert result.table().startswith("rank")
    fig = result.plot()
    assert len(fig.axes) == len(result.names)
    out = result.save(tmp_path / "protocol")
    assert json.loads((out / "sensitivity.json").read_text()) == data
    written = sorted(p.name for p in out.iterdir() if not p.name.startswith(BOOKKEEPING))
    assert written == ["sensitivity.json", "sensitivity.png"]
