"""Model forms (SPEC §9.2): ``model.type``, the shipped forms against SPEC §9.3's check
values, the form floor (the model controlling itself), the refusals, and the README's
arm2 finding."""

import dataclasses

import numpy as np
import pytest
from helpers import rel

import fpijax
from fpijax._errors import ConfigError
from fpijax._plant import Param, Plant
from fpijax.config._load import load_config
from fpijax.plants import duffing

# SPEC §9.3, the three form rows: sigma_d_max, error_max, mismatch_max, mismatch_rel.
NAMES = ("sigma_d_max", "error_max", "mismatch_max", "mismatch_rel")
ARM2_FORM = {"plant.type": "arm2", "model.type": "arm2_no_coriolis"}
BERGMAN_FORM = {"plant.type": "bergman", "model.type": "bergman_linear", "initial.M": 3.0}
ARM2_FORM_FLOOR = {"plant.type": "arm2_no_coriolis"}
SPEC_ROWS = {
    "arm2 form": (ARM2_FORM, (2.854730e-02, 1.123136e-04, 2.854437e00, 1.541458e00)),
    "bergman form": (BERGMAN_FORM, (1.098441e-03, 2.159229e01, 1.098414e-03, 4.412564e00)),
    "arm2_no_coriolis alone": (
        ARM2_FORM_FLOOR, (1.429986e-04, 1.065608e-05, 1.429967e-02, 7.722130e-03)),
}


@pytest.fixture(scope="module")
def runs():
    return {label: fpijax.run(None, **over).summary for label, (over, _) in SPEC_ROWS.items()}


@pytest.mark.parametrize("label", list(SPEC_ROWS))
def test_spec_9_3_form_rows(runs, label):
    s = runs[label]
    for name, value in zip(NAMES, SPEC_ROWS[label][1]):
        assert rel(s[name], value) < 1e-6, (label, name, s[name], value)
    assert not s["diverged"] and s["overflow"] == 0


def test_form_floor_is_the_model_controlling_itself(runs):
    """σ_d ratio of a form error = its σ_d max over the run of plant.type := model.type."""
    form, floor = runs["arm2 form"], runs["arm2_no_coriolis alone"]
    np.testing.assert_allclose(form["sigma_d_ratio"] * floor["sigma_d_max"],
                               form["sigma_d_max"], rtol=1e-12)
    np.testing.assert_allclose(form["sigma_q_ratio"] * floor["sigma_q_max"],
                               form["sigma_q_max"], rtol=1e-12)
    assert floor["sigma_d_ratio"] == 1.0  # a form that is its own plant sits at its floor


def test_readme_arm2_finding(runs):
    """σ_d max ≈ 200× its own floor; adaptation holds the error at 1.1e-4 rad against
    6.7e-3 without it (SPEC §9.3's closing sentence)."""
    form = runs["arm2 form"]
    assert 150 < form["sigma_d_ratio"] < 250
    fixed = fpijax.run(None, **ARM2_FORM, **{"controller.adaptive": False}).summary
    assert abs(form["error_max"] - 1.1e-4) < 0.05e-4
    assert abs(fixed["error_max"] - 6.7e-3) < 0.1e-3
    assert fixed["error_max"] > 50 * form["error_max"]


def test_model_parameters_default_to_the_model_types_defaults():
    cfg = load_config({"plant": {"type": "arm2", "m2": 1.5},
                       "model": {"type": "arm2_no_coriolis"}})
    assert cfg.model_type.name == "arm2_no_coriolis" and cfg.plant_type.name == "arm2"
    assert cfg.model["m2"] == 1.0 and cfg.plant["m2"] == 1.5
    # Saved and loaded, the config is the same; a new model.type drops the old one's values.
    again = load_config(cfg.to_dict())
    assert again.to_dict() == cfg.to_dict()
    back = load_config(cfg, {"model.type": "arm2", "model.m2": 1.2})
    assert back.model_type is back.plant_type and back.model["m2"] == 1.2


LINEAR = Plant(
    name="test_forms_linear_spring",
    doc="duffing without its cubic spring, and with other parameter names",
    states=("x", "v"),
    outputs=("y",),
    order=2,
    params={"mass": Param(1.0, "kg", 0.0, 100.0, positive=True),
            "stiffness": Param(1.0, "N/m", 0.0, 100.0)},
    vector_field=lambda s, u, p: (s[1], (u - p.stiffness * s[0]) / p.mass),
    output=lambda s, p: s[0],
    defaults=duffing.PLANT.defaults,
)


def test_model_keys_are_the_model_types():
    cfg = load_config({"plant": {"type": "duffing"}, "model": {"type": LINEAR}})
    assert dict(cfg.model) == {"type": LINEAR.name, "mass": 1.0, "stiffness": 1.0}
    with pytest.raises(ConfigError, match=r"model\.k3: unknown key.*mass, stiffness"):
        load_config({"plant": {"type": "duffing"}, "model": {"type": LINEAR.name, "k3": 1.0}})


def _reordered():
    """duffing with its states declared in the other order: (v, x)."""
    base = duffing.PLANT

    def field(s, u, p):
        dx, dv = base.vector_field((s[1], s[0]), u, p)
        return (dv, dx)

    return dataclasses.replace(
        base, name="test_forms_duffing_vx", states=("v", "x"), vector_field=field,
        output=lambda s, p: s[1], initial_state=lambda nominal, p: (nominal[1], nominal[0]),
        closed_form=None,
    )


def test_the_model_reads_the_plant_state_by_name():
    """A model that is duffing with its states in another order controls duffing exactly
    as duffing's own model does: each model state is the plant state of the same name."""
    short = {"plant.type": "duffing", "plant.k3": 15.0, "simulation.t_end": 0.5,
             "model.k3": 12.0}
    own = fpijax.run(None, **short).summary
    form = fpijax.run(None, **{**short, "model.type": _reordered()}).summary
    for name in NAMES:
        np.testing.assert_allclose(form[name], own[name], rtol=1e-9)


@pytest.mark.parametrize(
    "plant, model, says",
    [
        ("arm2", "duffing", r"model\.type: got 'duffing'.*1 input\(s\).*arm2.* has 2"),
        ("bergman", "duffing",
         r"model\.type: got 'duffing'.*relative order is 2, that of plant\.type 'bergman' is 3"),
        ("duffing", "no_such_plant", r"model\.type: got 'no_such_plant'; allowed: one of"),
        ("two_mass", "bergman",
         r"model\.type: got 'bergman'.*relative order is 3, that of plant\.type 'two_mass' is 4"),
    ],
)
def test_a_model_of_another_shape_is_refused_naming_it(plant, model, says):
    with pytest.raises(ConfigError, match=says):
        load_config({"plant": {"type": plant}, "model": {"type": model}})


def test_a_model_state_the_plant_lacks_is_refused_naming_it():
    odd = dataclasses.replace(LINEAR, name="test_forms_odd_state", states=("x", "speed"))
    with pytest.raises(ConfigError, match=r"model\.type.*state 'speed' is no state of plant"):
        load_config({"plant": {"type": "duffing"}, "model": {"type": odd}})


@pytest.mark.slow  # arm2 sweeps of three shapes; the form check values stay fast
def test_a_sweep_runs_one_form_floor_per_distinct_model():
    from fpijax.batch._sweep import evaluate_with_floors

    base = {"plant": {"type": "arm2"}, "model": {"type": "arm2_no_coriolis"},
            "simulation": {"t_end": 0.2}}
    cfg = load_config(base)
    m2 = np.linspace(0.8, 1.3, 3)
    _, timings, _ = evaluate_with_floors(cfg, {"plant.m2": m2}, progress=False)
    assert timings["form_floor"]["floors"] == 1
    out, timings, _ = evaluate_with_floors(cfg, {"model.m2": m2}, progress=False)
    assert timings["form_floor"]["floors"] == 3
    # Each point's ratio is over its own model's floor: that model controlling itself.
    at = fpijax.run({**base, "plant": {"type": "arm2_no_coriolis", "m2": 1.3},
                     "model": {"type": "arm2_no_coriolis", "m2": 1.3}}).summary
    alone = fpijax.run({**base, "model": {"type": "arm2_no_coriolis", "m2": 1.3}}).summary
    np.testing.assert_allclose(out["sigma_d_ratio"][2], alone["sigma_d_max"] / at["sigma_d_max"],
                               rtol=1e-12)
    np.testing.assert_allclose(out["sigma_d_max"][2], alone["sigma_d_max"], rtol=1e-12)
    # Through fpijax.sweep, the same points.
    swept = fpijax.sweep({**base, "sweep": {"model.m2": {"start": 0.8, "stop": 1.3, "num": 3}}})
    np.testing.assert_allclose(swept.summary["sigma_d_ratio"], out["sigma_d_ratio"], rtol=1e-12)
