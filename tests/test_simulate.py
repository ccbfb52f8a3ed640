"""fpijax.simulate, the value-level core API: the loop of fpijax.run at the same settings,
the defaults of a config, refusals that name the argument; and what a process is told when
fpijax switches float64 on (fpijax/_precision.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

import fpijax
from fpijax._params import from_config
from fpijax._simulate import build
from fpijax.kinematics import backstepping, sliding
from fpijax.laws import rfpt, rotation
from fpijax.nominals import approach, sine, vdp
from fpijax.plants import arm2, arm2_no_coriolis, bergman, duffing, two_mass

ROOT = Path(__file__).resolve().parents[1]
SUMMARY_RTOL = 1e-12  # run's summaries come from the sweep's batched program: a few ulp


def assert_same_as_run(sim, run, ratio_rtol=SUMMARY_RTOL):
    """Every summary of run (but the timing and the doctor's flag) and every trace."""
    for key, want in run.summary.items():
        if key in ("wall_seconds", "cycles", "start_failed"):
            continue
        got = np.asarray(sim.summary[key])
        want = np.nan if want is None else want
        if got.dtype.kind in "biu":
            assert got == want, key
        else:
            rtol = ratio_rtol if key.endswith("_ratio") else SUMMARY_RTOL
            np.testing.assert_allclose(got, want, rtol=rtol, atol=0, err_msg=key)
    assert sim.cycles == run.summary["cycles"]
    assert set(sim.traces) == set(run.traces)
    for key, want in run.traces.items():
        np.testing.assert_allclose(np.asarray(sim.traces[key]), want, rtol=SUMMARY_RTOL,
                                   atol=0, err_msg=key)


def test_two_mass_equals_run_and_keeps_its_declarations():
    sim = fpijax.simulate(two_mass.PLANT, vdp.NOMINAL, law=rotation.LAW,
                          kinematic=backstepping.KINEMATIC, plant_params={"m2": 1.5},
                          t_end=0.5)
    run = fpijax.run({"plant": {"m2": 1.5}, "simulation": {"t_end": 0.5}})
    assert_same_as_run(sim, run)
    assert sim.plant is two_mass.PLANT and sim.model is two_mass.PLANT
    assert sim.nominal is vdp.NOMINAL and sim.law is rotation.LAW
    assert sim.kinematic is backstepping.KINEMATIC
    assert float(sim.params.plant.m2) == 1.5 and float(sim.params.model.m2) == 1.0
    plain = sim.to_dict()
    assert plain["plant"] == "two_mass" and np.isnan(plain["summary"]["t_diverged"])
    assert plain["summary"]["sigma_d_ratio"] > 1.0 and plain["summary"]["diverged"] is False
    assert "sigma_d_max" in sim.table() and "two_mass" in repr(sim)


def ramped_update(state, r_des, p, n, tau):
    import jax.numpy as jnp

    lam = p.lam * jnp.minimum(1.0, (n + 1) / p.ramp_K)
    return rotation.update(state, r_des, rotation.LAW.param_type(lam=lam, D=p.D), n, tau)


RAMPED = fpijax.Law(
    name="simulate_test_ramped", init=rotation.init, update=ramped_update,
    observe=rotation.observe, sigma_d=rotation.sigma_d,
    params={"lam": rotation.LAW.params["lam"],
            "ramp_K": fpijax.Param(1.0, "cycles", 1.0, 1e9, "cycles over which lam ramps in")},
    uses=("D",),
)


def test_a_user_law_under_the_sliding_design_equals_run():
    sim = fpijax.simulate(two_mass.PLANT, vdp.NOMINAL, law=RAMPED, kinematic=sliding.KINEMATIC,
                          plant_params={"m2": 1.2}, law_params={"ramp_K": 50.0}, t_end=0.4)
    run = fpijax.run({"plant": {"m2": 1.2}, "simulation": {"t_end": 0.4},
                      "controller": {"law": RAMPED, "kinematic": "sliding", "ramp_K": 50.0}})
    assert_same_as_run(sim, run)
    assert float(sim.params.controller.kinematic.sliding_K) == 100.0  # two_mass's preset


@pytest.mark.slow  # a model form: two more programs (the form and its floor)
def test_a_model_form_equals_run():
    sim = fpijax.simulate(arm2.PLANT, sine.NOMINAL, law=rotation.LAW,
                          kinematic=backstepping.KINEMATIC, model=arm2_no_coriolis.PLANT,
                          t_end=0.3)
    run = fpijax.run({"plant": {"type": "arm2"}, "model": {"type": "arm2_no_coriolis"},
                      "simulation": {"t_end": 0.3}})
    # run's form floor is the model's own batched program, simulate's a single run of it:
    # the floor's sigma_q_max agrees to 2e-11 (the points' own summaries to 1e-12).
    assert_same_as_run(sim, run, ratio_rtol=1e-10)
    assert sim.model is arm2_no_coriolis.PLANT and sim.traces["q1"].shape == (300,)


def same_tree(a, b):
    leaves_a, tree_a = jax.tree.flatten(a)
    leaves_b, tree_b = jax.tree.flatten(b)
    assert tree_a == tree_b
    for x, y in zip(leaves_a, leaves_b):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f")


@pytest.mark.parametrize("raw", [
    {},
    {"controller": {"law": "rfpt"}},
    {"plant": {"type": "bergman"}},
    {"plant": {"type": "arm2"}},
    {"plant": {"type": "arm2"}, "model": {"type": "arm2_no_coriolis"}},
    {"plant": {"type": "duffing"}, "controller": {"kinematic": "sliding"}},
    {"plant": {"m2": 2.0, "b1": 0.5}, "model": {"k1": 90.0},
     "nominal": {"kind": "sine", "amplitude": 0.01, "omega": 2.0, "phase": 0.0, "offset": 0.1},
     "controller": {"law": "rfpt", "rfpt_B": 0.5, "Lambda": [10, 20, 30, 40, 50],
                    "adaptive": False, "start": 3, "response": "start"},
     "simulation": {"dt": 2e-3, "t_end": 1.0, "t_skip": 0.5, "substeps": 2},
     "initial": {"v1": 0.1}},
], ids=["two_mass", "rfpt", "bergman", "arm2", "arm2-form", "duffing-sliding", "given"])
def test_its_defaults_are_the_config_defaults(raw):
    config = fpijax.load_config(raw)
    model = None if config.model_type is config.plant_type else config.model_type
    law_keys, kinematic_keys = set(config.law.params), set(config.kinematic.params)
    controller = {k: v for k, v in raw.get("controller", {}).items()
                  if k not in law_keys | kinematic_keys | {"law", "kinematic"}}
    params, static = build(
        config.plant_type, config.nominal_kind, law=config.law, kinematic=config.kinematic,
        model=model, plant_params={k: v for k, v in raw.get("plant", {}).items() if k != "type"},
        model_params={k: v for k, v in raw.get("model", {}).items() if k != "type"},
        nominal_params={k: v for k, v in raw.get("nominal", {}).items() if k != "kind"},
        law_params={k: v for k, v in raw.get("controller", {}).items() if k in law_keys},
        controller=controller, initial=raw.get("initial"), **raw.get("simulation", {}))
    want_params, want_static = from_config(config)
    same_tree(params, want_params)
    assert static == want_static


BASE = dict(plant=two_mass.PLANT, nominal=vdp.NOMINAL, law=rotation.LAW,
            kinematic=backstepping.KINEMATIC)


@pytest.mark.parametrize("change, named", [
    ({"plant": "two_mass"}, "plant: got 'two_mass'; allowed: a fpijax.Plant"),
    ({"law": "rotation"}, "law: got 'rotation'; allowed: a fpijax.Law"),
    ({"nominal": vdp}, "nominal: got <module"),
    ({"model": duffing.PLANT}, "model: got plant 'duffing'; it cannot be the model"),
    ({"plant_params": {"m2": -1.0}}, "plant_params['m2']: got -1.0; allowed: a number in (0"),
    ({"plant_params": {"mass": 1.0}}, "plant_params['mass']: not a parameter of plant"),
    ({"plant_params": {"m2": "heavy"}}, "plant_params['m2']: got 'heavy'; allowed: a finite"),
    ({"plant_params": {"m2": float("nan")}}, "plant_params['m2']: got nan"),
    ({"model_params": {"b1": 0.1}}, "model_params['b1']: not a parameter of the model "
                                    "'two_mass' (it exists in the exact plant only"),
    ({"nominal_params": {"mu": [1.0, 2.0]}}, "nominal_params['mu']: got [1.0, 2.0]"),
    ({"law_params": {"rfpt_K": 1.0}}, "law_params['rfpt_K']: not a parameter of law 'rotation'"),
    ({"law": rfpt.LAW, "controller": {"rfpt_K": 1.0}},
     "controller['rfpt_K']: not a shared controller setting (a parameter of 'rfpt': pass it "
     "in law_params)"),
    ({"controller": {"Lambda": -1.0}}, "controller['Lambda']: got -1.0; allowed: a finite "
                                       "number > 0"),
    ({"controller": {"Lambda": [1.0, 2.0]}}, "controller['Lambda']: got [1.0, 2.0]; allowed: "
                                             "one number or a list of r + 1 = 5"),
    ({"kinematic": sliding.KINEMATIC, "controller": {"Lambda": [5.0] * 5}},
     "'sliding' takes no list"),
    ({"controller": {"adaptive": 1}}, "controller['adaptive']: got 1; allowed: True or False"),
    ({"controller": {"start": 1.5}}, "controller['start']: got 1.5"),
    ({"controller": {"response": "mean"}}, "controller['response']: got 'mean'"),
    ({"dt": 0.0}, "dt: got 0.0; allowed: a finite number > 0"),
    ({"t_end": 1e-4}, "t_end: got 0.0001; allowed: a number >= dt (0.001 s)"),
    ({"substeps": 0}, "substeps: got 0; allowed: a whole number >= 1"),
    ({"t_skip": 20.0}, "t_skip: got 20.0; allowed: a number >= 0 and <= the last cycle's time"),
    ({"error_limit": -1.0}, "error_limit: got -1.0"),
    ({"initial": {"q9": 0.0}}, "initial['q9']: not a state of plant 'two_mass'; allowed: q1"),
    ({"plant_params": [1.0]}, "plant_params: got [1.0]; allowed: a mapping"),
    ({"nominal": sine.NOMINAL}, "nominal_params['amplitude']: missing; nominal 'sine' has no "
                                "default for it"),
])
def test_bad_values_raise_a_clear_error_naming_the_argument(change, named):
    with pytest.raises(fpijax.ConfigError) as caught:
        fpijax.simulate(**{**BASE, **change})
    assert named in str(caught.value)


def test_a_law_parameter_without_any_default_is_refused_by_name():
    with pytest.raises(fpijax.ConfigError, match=r"kinematic_params\['sliding_K'\]: missing"):
        build(bergman.PLANT, approach.NOMINAL, law=rotation.LAW, kinematic=sliding.KINEMATIC)


# ---------------------------------------------------------------------------------------
# float64: switched on once, with a note at the caller's line (fpijax/_precision.py)
# ---------------------------------------------------------------------------------------

PROBE = """
import json, warnings
import jax
{setup}
import fpijax
from fpijax.plants import duffing
from fpijax.nominals import sine
from fpijax.laws import rotation
from fpijax.kinematics import backstepping
after_import = bool(jax.config.jax_enable_x64)
def simulate():
    return fpijax.simulate(duffing.PLANT, sine.NOMINAL, law=rotation.LAW,
                           kinematic=backstepping.KINEMATIC, t_end=0.01, traces=False,
                           floor=False, doctor=False)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    first = simulate()
    simulate()
notes = [dict(category=w.category.__name__, file=w.filename, text=str(w.message))
         for w in caught if "jax_enable_x64" in str(w.message)]
print(json.dumps(dict(after_import=after_import, after=bool(jax.config.jax_enable_x64),
                      notes=notes, dtype=str(first.summary["sigma_d_max"].dtype))))
"""


def probe(setup: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    done = subprocess.run([sys.executable, "-c", PROBE.format(setup=setup)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_x64_off_is_switched_on_once_and_the_caller_is_told_at_its_line():
    got = probe("")
    assert got["after_import"] is False  # importing fpijax changes nothing
    assert got["after"] is True and got["dtype"] == "float64"
    assert len(got["notes"]) == 1, got["notes"]  # two calls, one note
    note = got["notes"][0]
    assert note["category"] == "PrecisionWarning" and note["file"] == "<string>"
    assert "switched on jax_enable_x64 for this process" in note["text"]
    assert "jax.config.update('jax_enable_x64', True)" in note["text"]


def test_x64_set_by_the_caller_first_is_left_alone_and_nothing_is_said():
    got = probe('jax.config.update("jax_enable_x64", True)')
    assert got["after_import"] is True and got["after"] is True
    assert got["notes"] == [] and got["dtype"] == "float64"


def test_the_fpijax_command_switches_x64_on_without_a_note(tmp_path):
    config = tmp_path / "short.yaml"
    config.write_text("plant: {type: duffing}\nsimulation: {t_end: 0.01}\n")
    code = ("import sys, jax, fpijax.cli\n"
            f"code = fpijax.cli.main(['check', {str(config)!r}])\n"
            "print('X64', jax.config.jax_enable_x64)\n"
            "sys.exit(code)\n")
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "X64 True" in done.stdout  # the doctor of `check` switched it on ...
    assert "jax_enable_x64" not in done.stderr  # ... and said nothing
