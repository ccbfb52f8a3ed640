"""The doctors of laws, kinematic designs and nominals: a broken declaration is the kind's
fpijax error (LawError, KinematicError, NominalError: ConfigErrors, exit 2 from the CLI)
naming the declaration and the function, never a raw JAX error from inside the loop.

Each broken declaration below is the shipped rotation, backstepping or sine with one known
defect; the healthy ones are every registered law, kinematic design and nominal, taken from
the registries. The doctor runs before anything is traced, so the refusals come from
``fpijax.run``, ``fpijax.simulate`` and ``fpijax check`` alike.
"""

import jax
import numpy as np
import pytest

import fpijax
from fpijax._errors import ConfigError, KinematicError, LawError, NominalError
from fpijax.cli import main
from fpijax.kinematics import backstepping, get_kinematic
from fpijax.laws import get_law, rotation
from fpijax.nominals import get_nominal

QUICK = {"simulation": {"t_end": 0.02}}


def _law(name, **functions):
    base = dict(init=rotation.init, update=rotation.update, observe=rotation.observe,
                params=rotation.LAW.params, uses=("D",))
    base.update(functions)
    return fpijax.Law(name=name, **base)


def _kinematic(name, desired):
    return fpijax.Kinematic(name=name, prepare=backstepping.KINEMATIC.prepare, desired=desired)


def _only_r_def(state, r_des, p, n, tau):
    return rotation.update(state, r_des, p, n, tau)[0]


def _wrong_shape(state, r_real, r_def, p):
    new = rotation.observe(state, r_real, r_def, p)
    return new._replace(real=jax.numpy.stack([new.real, new.real]))


def _reads_D(state, r_des, p, n, tau):
    return rotation.update(state, r_des, rotation.LAW.param_type(lam=p.lam, D=p.D), n, tau)


def _nan_phi(state, r_des, p, n, tau):
    r_def, phi, overflow = rotation.update(state, r_des, p, n, tau)
    return r_def, phi * np.nan, overflow


def _tuple_desired(top, errors, E, aux, n, tau):
    r_des = backstepping.KINEMATIC.desired(top, errors, E, aux, n, tau)
    return r_des, r_des


def _nan_desired(top, errors, E, aux, n, tau):
    return backstepping.KINEMATIC.desired(top, errors, E, aux, n, tau) / 0.0 * 0.0


BROKEN = {
    # name: (declaration, config section, its error, the function named, the cause's class)
    "update returns r_def only": (
        _law("doc_law_only_r_def", update=_only_r_def), "law", LawError, "update", None),
    "observe changes the carry's shape": (
        _law("doc_law_shape", observe=_wrong_shape), "law", LawError, "observe", None),
    "update reads p.D without uses": (
        _law("doc_law_reads_D", update=_reads_D, uses=()), "law", LawError, "update",
        AttributeError),
    "update gives a NaN phi": (
        _law("doc_law_nan_phi", update=_nan_phi), "law", LawError, "phi", None),
    "desired returns a tuple": (
        _kinematic("doc_kin_tuple", _tuple_desired), "kinematic", KinematicError, "desired",
        None),
    "desired returns NaN": (
        _kinematic("doc_kin_nan", _nan_desired), "kinematic", KinematicError, "desired", None),
    "NumPy inside a nominal": (
        fpijax.Nominal.from_function("doc_nom_numpy", lambda t, p: np.sin(t)), "nominal",
        NominalError, "chain", jax.errors.TracerArrayConversionError),
    "a nominal chain of the wrong length": (
        fpijax.Nominal("doc_nom_short", {}, lambda c, t, p, order, off: (jax.numpy.sin(t),)),
        "nominal", NominalError, "chain", None),
}


def _config(decl, section):
    if section == "nominal":
        return {"nominal": {"kind": decl}, **QUICK}
    return {"controller": {section: decl}, **QUICK}


@pytest.mark.parametrize("case", list(BROKEN))
def test_a_broken_declaration_is_its_kinds_error_naming_it_and_the_function(case):
    decl, section, error, function, cause = BROKEN[case]
    with pytest.raises(error) as info:
        fpijax.run(_config(decl, section))
    assert isinstance(info.value, ConfigError)  # the CLI's exit 2
    message = str(info.value)
    assert repr(decl.name) in message and function in message, message
    if cause is None:
        assert info.value.__cause__ is None
    else:  # the original error chained, never swallowed
        assert isinstance(info.value.__cause__, cause)


def test_reading_an_undeclared_key_names_the_key_and_the_uses_it_belongs_to():
    decl = BROKEN["update reads p.D without uses"][0]
    with pytest.raises(LawError) as info:
        fpijax.run(_config(decl, "law"))
    assert info.value.__cause__.name == "D"
    assert "p.D" in str(info.value) and "uses" in str(info.value)


@pytest.mark.parametrize("case", ["update returns r_def only", "desired returns a tuple"])
def test_simulate_refuses_as_run_does(case):
    decl, section, error, function, _ = BROKEN[case]
    kwargs = dict(law=rotation.LAW, kinematic=backstepping.KINEMATIC)
    kwargs[section] = decl
    from fpijax.nominals import vdp
    from fpijax.plants import two_mass

    with pytest.raises(error):
        fpijax.simulate(two_mass.PLANT, vdp.NOMINAL, t_end=0.02, **kwargs)


@pytest.mark.parametrize("case", ["update returns r_def only", "desired returns a tuple",
                                  "NumPy inside a nominal"])
def test_the_cli_exits_2_naming_the_declaration_without_a_traceback(case, tmp_path, capsys):
    decl, section, _, function, _ = BROKEN[case]
    fpijax.register(decl)  # a YAML file names a registered declaration
    key = "kind" if section == "nominal" else section
    where = "nominal" if section == "nominal" else "controller"
    config = tmp_path / "broken.yaml"
    config.write_text(f"{where}:\n  {key}: {decl.name}\nsimulation:\n  t_end: 0.02\n")
    assert main(["check", str(config)]) == 2
    err = capsys.readouterr().err
    assert repr(decl.name) in err and function in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("command", ["sensitivity", "identify"])
def test_the_analyses_that_trace_the_loop_themselves_refuse_it_too(command, tmp_path, capsys):
    decl = BROKEN["update returns r_def only"][0]
    fpijax.register(decl)
    config = tmp_path / "broken.yaml"
    identify = "identify:\n  params: [model.m2]\n  steps: 1\n" if command == "identify" else ""
    config.write_text(f"controller:\n  law: {decl.name}\nsimulation:\n  t_end: 0.02\n"
                      + identify)
    assert main([command, str(config), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert repr(decl.name) in err and "update" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("analysis", ["sensitivity", "identify", "identifiability"])
def test_the_python_api_of_the_analyses_refuses_it_before_tracing(analysis):
    decl = BROKEN["update returns r_def only"][0]
    config = {"controller": {"law": decl}, "simulation": {"t_end": 0.02}}
    if analysis == "identify":
        config["identify"] = {"params": ["model.m2"], "steps": 1}
    with pytest.raises(LawError) as info:
        getattr(fpijax, analysis)(config)
    assert repr(decl.name) in str(info.value) and "update" in str(info.value)


def _registered():
    return ([pytest.param("law", get_law(n), id=f"law-{n}") for n in fpijax.law_names()]
            + [pytest.param("kinematic", get_kinematic(n), id=f"kinematic-{n}")
               for n in fpijax.kinematic_names()]
            + [pytest.param("nominal", get_nominal(n), id=f"nominal-{n}")
               for n in fpijax.nominal_kinds()])


@pytest.mark.parametrize("section, decl", _registered())
def test_every_registered_declaration_passes_its_doctor(section, decl):
    # two_mass at its defaults with the declaration selected: the doctor raises nothing.
    # A nominal's required keys at their documented typical values (Param defaults).
    from fpijax.config._load import load_config

    config = _config(decl, section)
    if section == "nominal":
        config["nominal"].update({k: decl.params[k].default for k in decl.required})
    fpijax.diagnose(load_config(config))


def test_the_errors_are_exported():
    assert fpijax.LawError is LawError and fpijax.KinematicError is KinematicError
    assert issubclass(LawError, ConfigError) and issubclass(KinematicError, ConfigError)
