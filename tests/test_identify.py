"""Identification with optax: m2 is recovered from the significance metric alone; kc, which
never acts in the biased operation, stays where it started and is reported as not
identifiable."""

import json

import numpy as np
import pytest
from helpers import assert_drawn

import fpijax.cli
from fpijax._errors import ConfigError
from fpijax.analysis._identify import identify, loss_doc, parse_identify
from fpijax.config._load import load_config

# The default preset's plant (m2 = 1 kg, kc = 100 N/m); the model starts 30 % off in both.
FIT = {
    "name": "fit",
    "model": {"m2": 1.3, "kc": 130.0},
    "simulation": {"t_end": 0.5},
    "identify": {"params": ["model.m2", "model.kc"], "steps": 150, "learning_rate": 0.05},
}


@pytest.fixture(scope="module")
def fit():
    return identify(FIT)


def test_recovers_m2_within_one_percent(fit):
    assert fit.start["model.m2"] == 1.3
    assert fit.true["model.m2"] == 1.0
    assert abs(fit.final["model.m2"] - 1.0) < 0.01
    assert fit.identifiable["model.m2"] is True
    assert fit.loss_final < 1e-3 * fit.loss_start
    assert fit.stopped is None


def test_insignificant_kc_stays_near_its_start_and_is_flagged(fit):
    assert abs(fit.final["model.kc"] / 130.0 - 1) < 0.01
    assert fit.identifiable["model.kc"] is False
    assert fit.detectable_error["model.kc"] > 1.0  # a >100 % error would not show
    assert fit.detectable_error["model.m2"] < 0.02
    report = fit.report()
    kc_line = next(line for line in report.splitlines() if line.strip().startswith("model.kc"))
    assert "not identifiable from this control situation" in kc_line
    m2_line = next(line for line in report.splitlines() if line.strip().startswith("model.m2"))
    assert "not identifiable" not in m2_line


def test_report_carries_the_sensitivity_ranking(fit):
    ranking = [k for k, _ in fit.sensitivity.ranking("sigma_d_rms")]
    assert ranking.index("plant.m2") < ranking.index("plant.kc")
    assert "<- fitted" in fit.report()


def test_history_and_json(tmp_path, fit):
    assert [h["step"] for h in fit.history] == list(range(151))
    assert fit.history[0]["model.m2"] == 1.3
    assert all(np.isfinite(h["loss"]) for h in fit.history)
    out = fit.save(tmp_path / "fit")
    data = json.loads((out / "identify.json").read_text())
    assert set(data) >= {"final", "start", "history"}
    assert data["final"]["model.m2"] == pytest.approx(fit.final["model.m2"])
    assert data["start"] == {"model.m2": 1.3, "model.kc": 130.0}
    assert set(data["history"][3]) == {"step", "loss", "model.m2", "model.kc"}
    assert data["identifiable"] == {"model.m2": True, "model.kc": False}
    assert_drawn(out / "identify.png")


def test_timings_account_for_the_wall_time(fit):
    t = fit.timings
    stages = ("compile_seconds", "first_gradient_seconds", "fit_seconds", "curvature_seconds")
    # The stages are disjoint spans of the wall time: each is counted once, none exceeds it
    # (a share of the wall time would measure the machine's load, not the accounting).
    assert all(t[k] >= 0 for k in (*stages, "sensitivity_seconds"))
    accounted = sum(t[k] for k in stages) + t["sensitivity_seconds"]
    assert accounted <= t["wall_seconds"]
    assert t["sensitivity_compile_seconds"] <= t["sensitivity_seconds"]


def test_loss_is_the_mean_square_of_sigma_d(fit):
    """mean σ_d² over the run = sigma_d_rms² (t_skip = 0)."""
    import fpijax

    s = fpijax.run(FIT).summary
    assert fit.loss_start == pytest.approx(s["sigma_d_rms"] ** 2, rel=1e-9)


BAD = [
    ({"params": ["model.m2"], "stepz": 3}, "identify.stepz"),
    ({"params": ["plant.m2"]}, "plant.m2"),
    ({"params": ["model.b1"]}, "model form of two_mass has no b1"),
    ({"params": ["model.k3"]}, r"model\.\* keys of plant.type 'two_mass' \(model.m1, "),
    ({"params": []}, "identify.params"),
    ({"params": ["model.m2", "model.m2"]}, "each key once"),
    ({"params": ["model.m2"], "steps": 0}, "identify.steps"),
    ({"params": ["model.m2"], "loss": "sigma_d_max"}, "identify.loss"),
    ({"params": ["model.m2"], "optimizer": "lbfgs"}, "identify.optimizer"),
    ({"params": ["model.m2"], "learning_rate": -1}, "identify.learning_rate"),
    ({"params": ["model.m2"], "log": "yes"}, "identify.log"),
]


@pytest.mark.parametrize("section, message", BAD)
def test_bad_identify_sections_are_refused(section, message):
    with pytest.raises(ConfigError, match=message):
        parse_identify(load_config({"identify": section}))


def test_log_parameters_need_a_positive_start():
    config = load_config({"model": {"k6": 0.0}, "identify": {"params": ["model.k6"]}})
    with pytest.raises(ConfigError, match="log: false"):
        parse_identify(config)


def test_a_plant_only_key_is_refused_by_name():
    """two_mass's friction exists in the exact plant only: the model form has no b2."""
    with pytest.raises(ConfigError) as info:
        identify({"identify": {"params": ["model.m2", "model.b2"]}})
    message = str(info.value)
    assert message.startswith("identify.params: got 'model.b2'")
    assert "approximate model form of two_mass has no b2" in message
    assert "exact plant only (plant.b2)" in message
    assert "model.m2" in message  # what is allowed


def test_the_keys_are_those_of_the_plant_type():
    bergman = {"plant": {"type": "bergman"}, "identify": {"params": ["model.p3", "model.Gb"]}}
    spec = parse_identify(load_config(bergman))
    assert spec.params == ("model.p3", "model.Gb")
    with pytest.raises(ConfigError, match=r"'duffing' \(model.m, model.b, model.k, model.k3\)"):
        parse_identify(
            load_config({"plant": {"type": "duffing"}, "identify": {"params": ["model.m2"]}})
        )


def test_loss_units_follow_the_plant():
    plants = {t: load_config({"plant": {"type": t}}).plant_type for t in ("two_mass", "bergman")}
    assert loss_doc("error", plants["two_mass"]) == "mean e0² (m²)"
    assert loss_doc("error", plants["bergman"]) == "mean e0² ((mg/dL)²)"
    assert loss_doc("sigma_d", plants["bergman"]) == "mean σ_d² (rad²)"


def test_duffing_fit_recovers_k3():
    """duffing with plant.k3 = 15 (SPEC §7.5); the model starts at the type's k3 = 10. Adam
    oscillates about the optimum and settles within 1 % after about 70 steps."""
    fit = identify(
        {
            "plant": {"type": "duffing", "k3": 15.0},
            "simulation": {"t_end": 1.0},
            "identify": {"params": ["model.k3"], "steps": 100, "learning_rate": 0.05},
        },
        with_sensitivity=False,
    )
    assert fit.start == {"model.k3": 10.0} and fit.true == {"model.k3": 15.0}
    assert abs(fit.relative_error("model.k3")) < 0.01, fit.report()
    assert fit.identifiable["model.k3"] is True
    assert "rad²" in fit.report()


def test_no_identify_section():
    with pytest.raises(ConfigError, match="no identify section"):
        identify(None)


@pytest.mark.slow  # the in-process identify tests are unmarked.
def test_cli_identify(tmp_path, capsys):
    main = fpijax.cli.main
    out = tmp_path / "cli"
    argv = [
        "identify",
        "sweeps/identify.yaml",
        "--set",
        "simulation.t_end=0.2",
        "--set",
        "identify.steps=3",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    captured = capsys.readouterr()
    text = captured.out
    assert text.startswith("identify 'identify' (two_mass): fitting model.m2, model.kc")
    # Each stage says what it does and how long it took, without a terminal too.
    err = captured.err
    for stage in (
        "identify: compiling the gradient",
        "identify: 3/3 steps",
        "identify: curvature along each key",
        "sensitivity: compiling forward mode",
        "identify: done in",
    ):
        assert stage in err, err
    assert "sensitivity ranking" in err and "other" in err
    assert "model.m2" in text and "sensitivity ranking" in text
    assert (out / "identify.json").exists() and (out / "identify.png").exists()
    # A bad section is refused before anything runs, with exit code 2.
    bad = [
        "identify",
        "sweeps/identify.yaml",
        "--set",
        "identify.optimizer=newton",
        "--out",
        str(tmp_path / "bad"),
    ]
    assert main(bad) == 2
    assert "identify.optimizer" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


# ---------------------------------------------------------------------------------------
# A model form (SPEC §9.2): its own keys, and the floor of the model controlling itself
# ---------------------------------------------------------------------------------------

FORM_FIT = {
    "name": "form_fit",
    "plant": {"type": "arm2"},
    "model": {"type": "arm2_no_coriolis", "m2": 1.2},
    "simulation": {"t_end": 0.3},
    "identify": {"params": ["model.m2"], "steps": 3},
}


@pytest.fixture(scope="module")
def form_fit():
    return identify(FORM_FIT)


@pytest.mark.slow  # a model form's fit (or floor): a second program
def test_a_form_fit_reads_its_ranking_against_the_model_controlling_itself(form_fit):
    import fpijax

    assert form_fit.true == {"model.m2": load_config(FORM_FIT).plant["m2"]}
    assert form_fit.loss_start == pytest.approx(
        fpijax.run(FORM_FIT).summary["sigma_d_rms"] ** 2, rel=1e-9)
    # The independent reference: arm2_no_coriolis at the model's values as its own plant.
    own = fpijax.run({"plant": {"type": "arm2_no_coriolis", "m2": 1.2}, "model": {"m2": 1.2},
                      "simulation": FORM_FIT["simulation"]}).summary
    sens = form_fit.sensitivity
    assert sens.floor["sigma_d_rms"] == pytest.approx(own["sigma_d_rms"], rel=1e-9)
    m2 = sens.d_ratio["sigma_d_rms"]["plant.m2"]
    assert m2 == pytest.approx(sens.effect["sigma_d_rms"]["plant.m2"] / own["sigma_d_rms"],
                               rel=1e-12)
    assert "floors of the model controlling itself" in form_fit.report()


@pytest.mark.slow  # a model form's fit (or floor): a second program
def test_the_result_protocol(tmp_path, form_fit):
    from fpijax._result import Result

    assert isinstance(form_fit, Result)
    assert form_fit.table() == form_fit.report()
    data = form_fit.to_dict()
    assert json.loads(json.dumps(data, allow_nan=False)) == data  # plain JSON-able data
    out = form_fit.save(tmp_path / "protocol")
    assert json.loads((out / "identify.json").read_text()) == data
    assert_drawn(out / "identify.png")
    fig = form_fit.plot()
    assert [ax.get_xlabel() for ax in fig.axes] == ["optimizer step"] * 2


def test_a_forms_keys_are_the_model_types():
    """A form with its own parameter names: identify fits those, the plant has no value for
    them (NaN), and the refusal names the model type's keys."""
    from fpijax._plant import Param, Plant
    from fpijax.plants import duffing

    linear = Plant(
        name="test_identify_linear_spring",
        doc="duffing without its cubic spring, with other parameter names",
        states=("x", "v"),
        outputs=("y",),
        order=2,
        params={"mass": Param(1.0, "kg", 0.0, 100.0, positive=True),
                "stiffness": Param(1.0, "N/m", 0.0, 100.0)},
        vector_field=lambda s, u, p: (s[1], (u - p.stiffness * s[0]) / p.mass),
        output=lambda s, p: s[0],
        defaults=duffing.PLANT.defaults,
    )
    raw = {"plant": {"type": "duffing"}, "model": {"type": linear},
           "simulation": {"t_end": 0.3}, "identify": {"params": ["model.k3"]}}
    with pytest.raises(ConfigError, match=r"model\.type 'test_identify_linear_spring' "
                                          r"\(model\.mass, model\.stiffness\)"):
        parse_identify(load_config(raw))
    fit = identify({**raw, "identify": {"params": ["model.mass"], "steps": 2}},
                   with_sensitivity=False)
    assert np.isnan(fit.true["model.mass"]) and np.isnan(fit.relative_error("model.mass"))
    ax = fit.plot(ax=None).axes[1]
    assert "no plant value" in ax.get_legend().get_texts()[0].get_text()
