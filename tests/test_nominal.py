"""Nominal trajectories: exact derivatives against finite differences in time; the Nominal
declaration, its registry and config keys; a nominal from a function of t and its C^r check."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_contract import fd_derivatives

import fpijax
from fpijax._errors import ConfigError
from fpijax._lie import lie_chain
from fpijax._nominal import derivative_mismatch
from fpijax._params import from_config
from fpijax._rk4 import rk4
from fpijax.config._keys_table import describe_keys
from fpijax.config._load import load_config
from fpijax.nominals import get_nominal
from fpijax.nominals.vdp import vdp_closed_chain, vdp_field


def params(kind, **values):
    return get_nominal(kind).param_type(**{k: jnp.asarray(v) for k, v in values.items()})


VDP = dict(m=5.0, k=500.0, a=0.01, mu=1.0e5, x0=1.0e-4, v0=0.0, shift=0.05)


@pytest.mark.parametrize("order", [2, 3, 4, 6])
def test_vdp_chain_matches_finite_differences_of_the_oscillator(order):
    p = params("vdp", **VDP)
    z = (jnp.asarray(0.012), jnp.asarray(-0.15))
    flow = lambda t: rk4(lambda x: vdp_field(x, p), z, t, 400)[0]  # noqa: E731
    reference = fd_derivatives(flow, 2e-3, min(order, 4))
    chain = np.array(get_nominal("vdp").chain(z, 0.0, p, order, 0.0))
    chain[0] -= VDP["shift"]
    scale = np.maximum(np.abs(reference), 1e-3)
    np.testing.assert_array_less(np.abs(chain[: len(reference)] - reference) / scale, 1e-4)


def test_vdp_closed_chain_equals_the_nested_jvp_chain():
    p = params("vdp", **VDP)
    z = (jnp.asarray(0.012), jnp.asarray(-0.15))
    auto = lie_chain(lambda z: z[0], lambda z: vdp_field(z, p), z, 4)
    np.testing.assert_allclose(vdp_closed_chain(z, p), auto, rtol=1e-12)


@pytest.mark.parametrize(
    "kind, values, order",
    [
        ("sine", dict(amplitude=0.7, omega=1.3, phase=0.4, offset=0.2), 4),
        ("approach", dict(start=140.0, target=100.0, tau=30.0), 3),
        ("approach", dict(start=0.0, target=1.0, tau=0.5), 4),
    ],
)
def test_analytic_kinds_match_finite_differences_in_time(kind, values, order):
    p = params(kind, **values)
    t0 = 0.7 * float(values.get("tau", 1.0))
    h = 2e-2 * float(values.get("tau", 1.0))
    chain = np.array(get_nominal(kind).chain((), jnp.asarray(t0), p, order, 0.0))
    reference = fd_derivatives(
        lambda dt: get_nominal(kind).chain((), t0 + dt, p, order, 0.0)[0], h, order
    )
    scale = np.maximum(np.abs(reference), 1e-6 * np.max(np.abs(reference)))
    np.testing.assert_array_less(np.abs(chain - reference) / scale, 1e-5)


def test_approach_starts_at_rest_and_ends_at_the_target():
    p = params("approach", start=140.0, target=100.0, tau=30.0)
    at0 = get_nominal("approach").chain((), jnp.asarray(0.0), p, 3, 0.0)
    assert float(at0[0]) == 140.0
    np.testing.assert_allclose(at0[1:], 0.0, atol=1e-15)  # derivatives 1..r vanish at t = 0
    late = get_nominal("approach").chain((), jnp.asarray(3000.0), p, 3, 0.0)
    assert abs(float(late[0]) - 100.0) < 1e-9


def test_jit_and_vmap_over_time():
    p = params("sine", amplitude=1.0, omega=2.0, phase=0.0, offset=0.0)
    ts = jnp.linspace(0.0, 1.0, 5)
    ys = jax.jit(jax.vmap(lambda t: get_nominal("sine").chain((), t, p, 2, 0.0)[2]))(ts)
    np.testing.assert_allclose(ys, -4.0 * np.sin(2.0 * np.asarray(ts)), rtol=1e-12, atol=1e-15)


# --- declarations, the registry and the config -------------------------------------------

P = fpijax.Param


def glucose_line(name, t_kink=60.0):
    """A piecewise-linear glucose target: 180 → 100 mg/dL by t_kink, then a hold (a kink)."""
    return fpijax.Nominal.from_function(
        name,
        lambda t, p: jnp.where(t < p.t1, p.g0 + (p.g1 - p.g0) * t / p.t1, p.g1),
        {"g0": P(180.0, "{y}", 0.0, 500.0), "g1": P(100.0, "{y}", 0.0, 500.0),
         "t1": P(t_kink, "{t}", 0.0, 1e3, positive=True)},
    )


def c1_spline(name):
    """C^1 but not C^2 at t1: a parabola continued by its tangent line (y'' jumps 2c → 0)."""
    return fpijax.Nominal.from_function(
        name,
        lambda t, p: p.g0 - p.c * jnp.where(t < p.t1, t**2, p.t1**2 + 2.0 * p.t1 * (t - p.t1)),
        {"g0": P(180.0, "{y}", 0.0, 500.0), "c": P(0.004, "{y}/{t}^2", 0.0, 1.0),
         "t1": P(100.0, "{t}", 0.0, 1e3, positive=True)},
    )


def smooth_descent(name):
    return fpijax.Nominal.from_function(
        name,
        lambda t, p: p.low + (p.high - p.low) / (1.0 + jnp.exp((t - p.t_mid) / p.width)),
        {"high": P(1.0, "{y}", 0.0, 100.0), "low": P(0.2, "{y}", 0.0, 100.0),
         "t_mid": P(2.0, "{t}", 0.0, 1e3), "width": P(0.5, "{t}", 0.0, 1e3, positive=True)},
        doc="a logistic descent",
    )


def test_from_function_derivatives_are_the_closed_form_ones():
    nom = smooth_descent("t_smooth_derivatives")
    p = nom.param_type(*(jnp.asarray(v.default) for v in nom.params.values()))
    t = 2.3
    e = np.exp((t - 2.0) / 0.5)
    s = 1.0 / (1.0 + e)  # y = 0.2 + 0.8 s, s' = -s(1 - s)/w, s'' = s(1 - s)(1 - 2s)/w²
    want = (0.2 + 0.8 * s, -0.8 * s * (1 - s) / 0.5, 0.8 * s * (1 - s) * (1 - 2 * s) / 0.25)
    np.testing.assert_allclose(nom.chain((), jnp.asarray(t), p, 2, 0.0), want, rtol=1e-12)


def test_a_smooth_user_nominal_passes_the_check_and_runs():
    nom = smooth_descent("t_smooth_runs")
    s = fpijax.run({"plant": {"type": "duffing"}, "nominal": {"kind": nom},
                    "simulation": {"t_end": 4.0}}).summary
    assert not s["diverged"] and s["sigma_d_ratio"] == 1.0


def test_a_piecewise_linear_glucose_target_is_refused_at_its_kink():
    nom = glucose_line("t_glucose_line")
    with pytest.raises(fpijax.NominalError) as info:
        fpijax.run({"plant": {"type": "bergman"}, "nominal": {"kind": nom},
                    "simulation": {"t_end": 300.0}})
    text = str(info.value)
    found = re.search(r"derivative of order (\d) jumps between t = ([\d.]+) and ([\d.]+) min",
                      text)
    assert found and found.group(1) == "1", text
    assert float(found.group(2)) <= 60.0 <= float(found.group(3)), text
    assert "t_glucose_line" in text and "C^3" in text


def test_a_c1_spline_is_refused_at_order_3_naming_its_second_derivative():
    nom = c1_spline("t_c1_spline")
    with pytest.raises(fpijax.NominalError) as info:
        fpijax.run({"plant": {"type": "bergman"}, "nominal": {"kind": nom},
                    "simulation": {"t_end": 300.0}})
    found = re.search(r"derivative of order (\d) jumps between t = ([\d.]+) and ([\d.]+)",
                      str(info.value))
    assert found and found.group(1) == "2", str(info.value)
    assert float(found.group(2)) <= 100.0 <= float(found.group(3))
    # C^1 is all that order 1 needs: the same profile passes there.
    p = nom.param_type(*(jnp.asarray(v.default) for v in nom.params.values()))
    assert derivative_mismatch(nom, p, 1, 300.0) is None


def test_a_kink_after_t_end_is_not_refused():
    nom = glucose_line("t_glucose_late", t_kink=500.0)
    p = nom.param_type(*(jnp.asarray(v.default) for v in nom.params.values()))
    assert derivative_mismatch(nom, p, 3, 300.0) is None


def test_a_nominal_under_a_taken_name_is_the_same_by_content_and_replaced_otherwise():
    first = smooth_descent("t_taken")
    fpijax.register(first)
    assert fpijax.register(first) is first  # the same object again is fine
    assert fpijax.register(smooth_descent("t_taken")) is first  # the same content: that one
    other = dataclasses.replace(smooth_descent("t_taken"), doc="another descent")
    with pytest.warns(fpijax.RedeclarationWarning, match="'t_taken'"):
        assert load_config({"nominal": {"kind": other}}).nominal_kind is other
    assert fpijax.register(other) is other
    with pytest.raises(ValueError, match="shipped"):
        fpijax.register(smooth_descent("sine"))  # a shipped name


def test_a_registered_nominal_is_selected_by_name_with_its_units_and_ranges():
    nom = fpijax.register(smooth_descent("t_by_name"))
    cfg = load_config({"plant": {"type": "bergman"}, "nominal": {"kind": "t_by_name"}})
    assert cfg.nominal_kind is nom and cfg.nominal["width"] == 0.5
    assert cfg.unit("nominal.high") == "mg/dL" and cfg.unit("nominal.width") == "min"
    _, static = from_config(cfg)
    assert static.nominal is nom  # the program is keyed on the declaration
    with pytest.raises(ConfigError, match=r"nominal.width: got -1.*\(0, 1000\]"):
        load_config({"plant": {"type": "bergman"}, "nominal": {"kind": nom, "width": -1.0}})
    assert "t_by_name" in fpijax.nominal_kinds()
    table = describe_keys("bergman")
    row = next(line for line in table.splitlines() if line.startswith("nominal.width"))
    assert "min" in row and "(0, 1000]" in row


def test_an_unknown_kind_names_the_known_ones():
    with pytest.raises(ConfigError, match="nominal.kind: got 'spline'.*'vdp', 'sine'"):
        load_config({"nominal": {"kind": "spline"}})


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: fpijax.Nominal("t_bad", {"a": P(1.0, "{u}", 0.0, 2.0)}, lambda *a: a),
         "placeholders"),
        (lambda: fpijax.Nominal("t_bad", {"kind": P(1.0, "", 0.0, 2.0)}, lambda *a: a),
         "'kind' is taken"),
        (lambda: fpijax.Nominal("t_bad", {"a": 1.0}, lambda *a: a), "not a fpijax.Param"),
        (lambda: fpijax.Nominal("t_bad", {}, lambda *a: a, required=("a",)), "required"),
    ],
)
def test_a_malformed_declaration_is_refused(build, match):
    with pytest.raises((TypeError, ValueError), match=match):
        build()


def test_the_plant_offset_is_a_capability_of_the_declaration():
    """vdp adds two_mass's l2 because it declares uses_plant_offset, not by its name."""
    vdp = get_nominal("vdp")
    assert vdp.uses_plant_offset and not get_nominal("sine").uses_plant_offset
    two_mass = fpijax.plants.get_plant("two_mass")
    p = load_config({}).plant
    pp = two_mass.param_type(*(jnp.asarray(p[k]) for k in two_mass.params))
    assert float(vdp.plant_offset(two_mass, pp)) == p["l2"]
    assert get_nominal("sine").plant_offset(two_mass, pp) == 0.0


@pytest.mark.slow  # arm2 compiles slowly; the scalar user nominal stays fast
def test_a_vector_user_nominal_drives_both_joints_of_arm2_and_its_kink_names_the_component():
    def joints(t, p):  # (q1, q2) in rad: each joint its own smooth move to p.target
        return p.target * (1.0 - jnp.exp(-((t / p.tau) ** 2)))

    nom = fpijax.Nominal.from_function(
        "t_arm2_moves", joints,
        {"target": P(0.5, "{y}", -3.0, 3.0), "tau": P(0.5, "{t}", 0.0, 10.0, positive=True)},
    )
    cfg = load_config({"plant": {"type": "arm2"}, "simulation": {"t_end": 1.0},
                       "nominal": {"kind": nom, "target": [0.3, 0.6]}})
    run = fpijax.run(cfg)
    t = run.traces["t"]
    for name, target in (("q1", 0.3), ("q2", 0.6)):
        want = target * (1.0 - np.exp(-((t / 0.5) ** 2)))
        np.testing.assert_allclose(run.traces[f"{name}_nominal"], want, rtol=1e-13, atol=1e-16)
    assert not run.summary["diverged"] and run.summary["sigma_d_ratio"] == 1.0
    kinked = fpijax.Nominal.from_function(
        "t_arm2_kinked",
        lambda t, p: jnp.stack([0.3 * jnp.sin(t), 0.2 * jnp.abs(t - 0.4)]),
    )
    with pytest.raises(fpijax.NominalError, match=r"order 1 .*t = 0\.3.*component 1"):
        fpijax.run({"plant": {"type": "arm2"}, "simulation": {"t_end": 1.0},
                    "nominal": {"kind": kinked}})


# ---------------------------------------------------------------------------------------
# The nominal's ranges follow the plant's scale; units of a powered output unit
# ---------------------------------------------------------------------------------------


def _tumour(start: float = 20000.0):
    """A growth model in mm³ over days: x' = a·x − u, its output the volume."""
    return fpijax.Plant(
        name=f"test_nominal_tumour_{int(start)}",
        doc="a tumour volume under treatment",
        states=("V",),
        outputs=("V",),
        order=1,
        params={"a": fpijax.Param(0.01, "1/day", 0.0, 10.0, "growth rate")},
        vector_field=lambda s, u, p: (p.a * s[0] - u,),
        output=lambda s, p: s[0],
        units={"V": "mm^3", "y": "mm^3", "u": "mm^3/day", "t": "day"},
        defaults={
            "nominal": {"kind": "approach", "start": start, "target": 5000.0, "tau": 30.0},
            "controller": {"Lambda": 0.05, "D": 1e6, "D_q": 1e6},
            "simulation": {"t_end": 100.0, "dt": 1.0, "error_limit": 1e5},
        },
    )


def test_the_approach_range_follows_the_plants_scale():
    plant = _tumour()
    spec = load_config({"plant": {"type": plant}}).keys["nominal.start"]
    # the plant's own values reach 1e5 mm³ (its error_limit): the range is 1e4 times that
    assert spec.check.high == pytest.approx(1e4 * 1e5) and spec.check.low == -spec.check.high
    cfg = load_config({"plant": {"type": plant}, "nominal": {"start": 10001.0}})
    assert cfg.nominal["start"] == 10001.0  # refused before the range followed the plant
    with pytest.raises(ConfigError, match=r"nominal\.start: got 10000000000\.0; allowed"):
        load_config({"plant": {"type": plant}, "nominal": {"start": 1e10}})


def test_a_unit_scale_plant_keeps_the_declared_ranges_and_omega_follows_the_cycle():
    from fpijax.nominals._scale import scaled_range

    import dataclasses

    base = fpijax.plants.get_plant("arm2")
    sine = get_nominal("sine")
    # angles in rad, every default in the output's unit below 1: the declared ranges hold
    arm2 = dataclasses.replace(base, name="test_nominal_unit_arm", closed_form=None, defaults={
        **base.defaults, "simulation": {"error_limit": 0.5, "dt": 1e-3}})
    assert scaled_range(sine.params["amplitude"], arm2, sine) == (-1e4, 1e4)
    assert scaled_range(sine.params["omega"], arm2, sine) == (-1e5, 1e5)
    assert scaled_range(sine.params["phase"], arm2, sine) == (-1e3, 1e3)  # not a {y} key
    fast = dataclasses.replace(arm2, name="test_nominal_fast_arm",
                               defaults={**arm2.defaults, "simulation": {"dt": 1e-5}},
                               closed_form=None)
    assert scaled_range(sine.params["omega"], fast, sine) == (-1e7, 1e7)  # 1e5 × 1e-3/1e-5


def test_the_keys_table_squares_a_powered_unit():
    from fpijax.nominals.vdp import _coefficient_units

    assert _coefficient_units("mm^3", "day")["mu"] == "1/(mm^6 day)"
    assert _coefficient_units("mg/dL", "min")["mu"] == "1/((mg/dL)^2 min)"
    assert _coefficient_units("rad", "s")["mu"] == "1/(rad^2 s)"
    table = describe_keys(_tumour(30000.0))
    assert "mm^3^2" not in table and "1/(mm^6 day)" in table
