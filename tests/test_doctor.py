"""The plant doctor: a broken declaration is a clear fpijax error, never a JAX internal error
or a silent "diverged at t = 0".

Every broken plant below is hand-written with a known defect; each goes through the Python
API (``fpijax.run`` with the Plant object as ``plant.type``) and through the CLI (``fpijax
check`` and ``fpijax run``, exit 2, the plant and the problem named, no traceback). The
healthy references are independent facts: a chain of four integrators has relative order 4
with gain g, an oscillator m x'' = u − … has order 2 with gain 1/m, and the shipped plants'
gains follow from their equations (two_mass: F1'/(m1 m2); arm2: M(q)⁻¹; bergman: −G p3/VI).
"""

import warnings
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import fpijax
from fpijax._doctor import ORDER_RTOL, diagnose
from fpijax._errors import ConfigError, OrderWarning, PlantError
from fpijax.cli import main
from fpijax.config._load import load_config
from fpijax.plants import SHIPPED

QUICK = {"simulation": {"t_end": 0.05}}


def _param(default, low=0.0, high=100.0, **kw):
    return fpijax.Param(default, "", low, high, **kw)


def _sine(amplitude=0.1):
    return {
        "nominal": {"kind": "sine", "amplitude": amplitude, "omega": 1.0, "offset": 0.0},
        "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 100.0},
        "simulation": {"t_end": 0.05, "error_limit": 10.0},
    }


UNITS = {"y": "m", "u": "N", "t": "s"}


def chain4(name, *, order=4, field=None, initial_state=None):
    """x'''' = g·u: four integrators, true relative order 4, gain g (m/(N s^4))."""

    def default_field(s, u, p):
        x, v, a, j = s
        return (v, a, j, p.g * u - p.c * j)

    return fpijax.Plant(
        name=name,
        states=("x", "v", "a", "j"),
        outputs=("x",),
        order=order,
        params={"g": _param(2.0, positive=True), "c": _param(0.5)},
        vector_field=field or default_field,
        output=lambda s, p: s[0],
        initial_state=initial_state,
        units=UNITS,
        defaults=_sine(),
    )


def oscillator(name, *, order=2, field=None, output=None, initial_state=None, params=None):
    """m x'' = u − c x' − k x: true relative order 2, gain 1/m (m/(N s^2))."""

    def default_field(s, u, p):
        x, v = s
        return (v, (u - p.c * v - p.k * x) / p.m)

    return fpijax.Plant(
        name=name,
        states=("x", "v"),
        outputs=("x",),
        order=order,
        params=params or {"m": _param(2.0, positive=True), "c": _param(0.2), "k": _param(4.0)},
        vector_field=field or default_field,
        output=output or (lambda s, p: s[0]),
        initial_state=initial_state,
        units=UNITS,
        defaults=_sine(),
    )


def _rest_start(nominal, p):
    """At rest under the load F: x = F/k (no rest position when k = 0), v = 0."""
    return (p.F / p.k, 0.0 * p.F)


def _loaded_field(s, u, p):
    x, v = s
    return (v, (u + p.F - p.c * v - p.k * x) / p.m)


# A loaded spring that starts at its rest position F/k: with k = 0 there is none.
LOADED = oscillator(
    "doc_loaded_spring",
    field=_loaded_field,
    initial_state=_rest_start,
    params={"m": _param(1.0, positive=True), "c": _param(0.5), "k": _param(1.0), "F": _param(0.05)},
)
GOOD_CHAIN = chain4("doc_chain4")
GOOD_OSC = oscillator("doc_oscillator")


def _three_of_four(s, u, p):
    x, v, a, j = s
    return (v, a, p.g * u)


def _as_array(s, u, p):
    x, v = s
    return jnp.stack([v, (u - p.k * x) / p.m])


def _int_component(s, u, p):
    x, v = s
    return (v, 0)


def _vector_component(s, u, p):
    x, v = s
    return (v, jnp.reshape((u - p.k * x) / p.m, (1,)))


def _unpacks_three(s, u, p):
    x, v, w = s  # a field written for three states
    return (v, w, u)


def _ignores_u(s, u, p):
    x, v = s
    return (v, (p.g * u - p.k * x) / p.m)


def _twin_field(s, u, p):
    x1, x2, v1, v2 = s
    push = u[0] + u[1]  # both inputs act only through their sum: B is singular
    return (v1, v2, push, push - x2)


TWIN = fpijax.Plant(
    name="doc_twin",
    states=("x1", "x2", "v1", "v2"),
    outputs=("x1", "x2"),
    inputs=2,
    order=2,
    params={"k": _param(1.0)},
    vector_field=_twin_field,
    output=lambda s, p: jnp.stack([s[0], s[1]]),
    units=UNITS,
    defaults=_sine(),
)

# (plant, config overrides, words the message must contain)
BROKEN = {
    "state count": (
        chain4("doc_three_of_four", field=_three_of_four),
        {},
        ["returns 3 values for the 4 declared states", "vector_field"],
    ),
    "field unpacking": (
        oscillator("doc_unpacks_three", field=_unpacks_three),
        {},
        ["vector_field raised ValueError", "state of 2 scalars"],
    ),
    "order too low": (
        chain4("doc_order_low", order=3, initial_state=lambda n, p: (n[0], n[1], n[2], 0.0)),
        {},
        ["declares relative order 3", "first appears in x''''", "relative order is 4"],
    ),
    "order too high": (
        oscillator("doc_order_high", order=3, initial_state=lambda n, p: (n[0], n[1])),
        {},
        ["declares relative order 3", "already appears in x''", "relative order is 2"],
    ),
    "zero input gain": (
        oscillator(
            "doc_zero_gain",
            field=_ignores_u,
            params={"m": _param(1.0, positive=True), "k": _param(1.0), "g": _param(1.0)},
        ),
        {"model": {"g": 0.0}},
        ["the input does not reach the output", "input gain is zero", "model.*"],
    ),
    "singular gain matrix": (TWIN, {}, ["singular", "condition number"]),
    "initial state not finite": (
        LOADED,
        {"plant": {"k": 0.0}},
        ["the exact plant cannot start", "initial state is not finite", "x = inf"],
    ),
    "model initial state not finite": (
        LOADED,
        {"model": {"k": 0.0}},
        ["the model's initial state is not finite", "model.*"],
    ),
    "output count": (
        oscillator("doc_two_outputs", output=lambda s, p: jnp.stack([s[0], s[1]])),
        {},
        ["its output returns shape (2,)", "one component per input"],
    ),
    "field returns an array": (
        oscillator("doc_array_field", field=_as_array),
        {},
        ["vector_field returns shape (2,)", "not a tuple"],
    ),
    "field component is an integer": (
        oscillator("doc_int_field", field=_int_component),
        {},
        ["gives 'v' as shape () and dtype int", "write 0.0"],
    ),
    "field component is a vector": (
        oscillator("doc_vector_field", field=_vector_component),
        {},
        ["gives 'v' as shape (1,)", "real float scalar"],
    ),
}


def _config(plant, overrides):
    config = {"plant": {"type": plant}}
    for section, values in overrides.items():
        config.setdefault(section, {}).update(values)
    return config


@pytest.mark.parametrize("case", list(BROKEN))
def test_a_broken_plant_is_refused_by_the_python_api(case):
    plant, overrides, words = BROKEN[case]
    with pytest.raises(PlantError) as info:
        fpijax.run(_config(plant, overrides))
    message = str(info.value)
    assert isinstance(info.value, ConfigError)
    assert f"plant {plant.name!r}" in message
    for word in words:
        assert word in message, message
    assert "check" in message  # what to check


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize("case", list(BROKEN))
def test_a_broken_plant_is_refused_by_the_cli(case, command, tmp_path, capsys):
    plant, overrides, words = BROKEN[case]
    fpijax.register(plant)  # a YAML file names a registered plant.type
    lines = [f"plant:\n  type: {plant.name}\n"]
    for section, values in overrides.items():
        body = "".join(f"  {k}: {v}\n" for k, v in values.items())
        lines.append(f"{section}:\n{body}" if section != "plant" else body)
    config = tmp_path / "broken.yaml"
    config.write_text("".join(lines))
    extra = ["--out", str(tmp_path / "out")] if command == "run" else []
    assert main([command, str(config), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"fpijax: error: plant {plant.name!r}"), err
    for word in words:
        assert word in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_the_healthy_references_pass_with_their_known_order_and_gain():
    chain = diagnose(load_config(_config(GOOD_CHAIN, {})))
    assert chain.model.orders == (4,) and chain.exact.orders == (4,)
    assert float(chain.model.gains[4]) == pytest.approx(2.0, rel=1e-12)  # g
    assert np.all(np.asarray(chain.model.gains[:4]) == 0.0)
    osc = diagnose(load_config(_config(GOOD_OSC, {"plant": {"m": 4.0}})))
    assert float(osc.model.gains[2]) == pytest.approx(1 / 2.0, rel=1e-12)  # 1/model.m
    assert float(osc.exact.gains[2]) == pytest.approx(1 / 4.0, rel=1e-12)  # 1/plant.m
    assert osc.exact_can_start and np.isfinite(osc.force)


def _arm2_inverse_mass(q2, p):
    M11 = (
        (p["m1"] + p["m2"]) * p["a1"] ** 2
        + p["m2"] * p["a2"] ** 2
        + 2 * p["m2"] * p["a1"] * p["a2"] * np.cos(q2)
    )
    M12 = p["m2"] * p["a2"] ** 2 + p["m2"] * p["a1"] * p["a2"] * np.cos(q2)
    M22 = p["m2"] * p["a2"] ** 2
    return np.linalg.inv(np.array([[M11, M12], [M12, M22]]))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_plant_passes_the_doctor_at_its_defaults(name):
    config = load_config({"plant": {"type": name}})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no order warning either
        d = diagnose(config)
    plant = config.plant_type
    assert d.model.orders == (plant.order,) * plant.inputs == d.exact.orders
    assert d.model.finite and d.exact.finite and d.exact_can_start
    assert 1.0 <= d.model.condition < 1e3
    B = np.asarray(d.model.gains[plant.order])
    p, s = config.model, d.model.state
    expected = {
        # F1' = k1 on a stretched spring 1 (the smooth min contributes under 1e-8 there)
        "two_mass": lambda: p["k1"] / (p["m1"] * p["m2"]),
        "duffing": lambda: 1.0 / p["m"],
        "arm2": lambda: _arm2_inverse_mass(s["q2"], p),
        "bergman": lambda: -s["G"] * p["p3"] / p["VI"],
        # The model forms (SPEC §9.2): M(q) is kept; X·G linearised to X·Gb.
        "arm2_no_coriolis": lambda: _arm2_inverse_mass(s["q2"], p),
        "bergman_linear": lambda: -p["Gb"] * p["p3"] / p["VI"],
    }[name]()
    np.testing.assert_allclose(B, expected, rtol=1e-8)
    lines = d.lines()
    assert len(lines) == 7 and "relative order: " + str(plant.order) in lines[3]


def test_every_registered_plant_passes_the_doctor():
    # Whatever else the tests registered: the shipped ones, by name, through the registry.
    for name in fpijax.plant_types():
        if name in SHIPPED:
            diagnose(load_config({"plant": {"type": name}}))


def test_friction_changes_the_exact_order_a_warning_and_the_run_goes_on():
    with pytest.warns(OrderWarning, match=r"relative order is 3 .* declared \(model's\) is 4"):
        result = fpijax.run({"plant": {"b1": 0.5}, **QUICK})
    assert result.summary["diverged"] is False and result.summary["start_failed"] is False
    assert result.summary["sigma_d_max"] > 0


def test_the_cli_prints_the_order_warning_and_every_check(capsys):
    exact = str(Path(__file__).resolve().parents[1] / "sweeps" / "exact.yaml")
    assert main(["check", exact, "--set", "plant.b1=0.5"]) == 0
    out, err = capsys.readouterr()
    assert "fpijax: warning: plant 'two_mass': the exact plant's relative order is 3" in err
    for what in (
        "states: 4 (q1, q2, v1, v2)",
        "outputs: 1 (q2)",
        "relative order: 4",
        "gain B = dq2''''/du = 100",
        "condition number of B: 1",
        "initial state finite:",
        "first force need finite: Q_0 =",
    ):
        assert what in out, out


def test_a_tiny_gain_below_the_tolerance_is_no_order_change():
    # ∂y'''/∂u = b1/(m1 m2) against B = 100 m/(N s^4) at Λ = 20: scaled ratio b1·Λ/k1.
    tiny = 0.1 * ORDER_RTOL * 100.0 / 20.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = diagnose(load_config({"plant": {"b1": tiny}}))
    assert d.exact.orders == (4,)
    with pytest.warns(OrderWarning):
        d = diagnose(load_config({"plant": {"b1": 100 * tiny}}))
    assert d.exact.orders == (3,)
    # SPEC §1: any b1 > 0 gives order 3; a scaled ratio of 1e-6 must not pass for zero.
    with pytest.warns(OrderWarning):
        assert diagnose(load_config({"plant": {"b1": 5e-6}})).exact.orders == (3,)


def _loaded_sweep(**simulation):
    config = {
        "plant": {"type": LOADED},
        "simulation": {"t_end": 0.05, **simulation},
        "sweep": {"plant.k": {"values": [1.0, 0.0, 2.0]}},
    }
    return fpijax.sweep(config)


def test_a_sweep_marks_the_point_whose_plant_cannot_start_and_completes(tmp_path):
    result = _loaded_sweep()
    assert result.summary["start_failed"].tolist() == [False, True, False]
    assert result.summary["diverged"].tolist() == [False, True, False]
    assert np.all(np.isfinite(result.summary["sigma_d_max"][[0, 2]]))
    back = fpijax.load(result.save(tmp_path / "swept"))
    assert back.summary["start_failed"].tolist() == [False, True, False]


def test_start_failed_is_not_every_divergence_at_t0():
    # error_limit below |e0| at t = 0 (the spring starts at F/k, the nominal at 0): every
    # point diverges at t = 0, only k = 0 cannot start.
    result = _loaded_sweep(error_limit=1e-3)
    assert result.summary["diverged"].tolist() == [True, True, True]
    assert result.summary["t_diverged"].tolist() == [0.0, 0.0, 0.0]
    assert result.summary["start_failed"].tolist() == [False, True, False]


def test_a_run_reports_start_failed_false():
    result = fpijax.run(_config(GOOD_OSC, {}))
    assert result.summary["start_failed"] is False


def _feedthrough_field(s, u, p):
    x, v = s
    return (v + p.e * u, (u - p.k * x) / p.m)


# With the plant-only e > 0 the input reaches x' directly: the exact plant has order 1.
FEEDTHROUGH = oscillator(
    "doc_feedthrough",
    field=_feedthrough_field,
    params={"m": _param(1.0, positive=True), "k": _param(1.0), "e": _param(0.0, plant_only=True)},
)


def test_a_sweep_warns_of_an_exact_order_change_at_its_farthest_point():
    # The config's own point (e = 0) has the declared order; the grid's e = 0.1 does not.
    config = {"plant": {"type": FEEDTHROUGH}, "sweep": {"plant.e": {"values": [0.0, 0.1]}}}
    with pytest.warns(OrderWarning, match=r"already appears in x': dx'/du = 0.1"):
        result = fpijax.sweep(config)
    assert result.summary["start_failed"].tolist() == [False, False]


def test_check_of_a_sweep_whose_own_point_cannot_start_warns_and_passes(tmp_path, capsys):
    fpijax.register(LOADED)
    config = tmp_path / "loaded.yaml"
    config.write_text(
        f"plant:\n  type: {LOADED.name}\n  k: 0.0\nsweep:\n  plant.k: {{values: [0.0, 1.0]}}\n"
    )
    assert main(["check", str(config)]) == 0
    out, err = capsys.readouterr()
    assert "fpijax: warning: fpijax run would refuse this config" in err
    assert "marked start_failed" in err and "Traceback" not in err
    assert "initial state finite: model (x = 0.05, v = 0); exact plant NOT finite" in out


def test_the_doctor_is_public():
    assert fpijax.PlantError is PlantError and issubclass(fpijax.PlantError, fpijax.ConfigError)
    d = fpijax.diagnose(load_config(_config(GOOD_OSC, {})))
    assert d.model.orders == (2,)
