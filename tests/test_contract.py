"""The plant contract, for every registered plant and the README's example plant.

Each plant's derived Lie chain is checked against finite differences of its simulated
trajectory, its force need against its own r-th derivative, its closed forms (where it has
them) against autodiff, and its closed loop against the paper's qualitative findings: the
exact model sits at a small floor, and at a parameter error adaptive tracking beats the
non-adaptive controller by at least 10× in error_max.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from readme_example import example_plant

import fpijax
from fpijax._lie import derivations, force_need, output_derivatives
from fpijax._rk4 import rk4
from fpijax.config._load import load_config
from fpijax.plants import get_plant

# An error of one significant parameter per plant, where the paper's claim is tested (for
# two_mass the paper's m2 = 2 kg over 10 s: at 1.5 kg over 3 s the gain is only 3.8×).
ERRORS = {
    "two_mass": {"plant.m2": 2.0},
    "duffing": {"plant.k3": 15.0},
    "arm2": {"plant.m2": 1.5},
    "bergman": {"plant.p3": 0.5 * 5.035e-5},
    "pendulum": {"plant.m": 1.5},
}
# Horizons that keep each closed-loop test short (time units of the plant).
T_END = {"two_mass": 10.0, "duffing": 5.0, "arm2": 3.0, "bergman": 300.0, "pendulum": 5.0}
# Every registered plant type (the model forms included) and the README's example plant.
PLANTS = [*fpijax.plant_types(), "pendulum"]


def plant_named(name):
    return example_plant() if name == "pendulum" else get_plant(name)


def _tabled(name: str) -> str:
    """The plant whose settings above ``name`` takes: its own, else those of a tabled plant
    it can stand in for both ways (a model form of it: same states, inputs, outputs, order,
    parameters), else two_mass's."""
    if name in T_END:
        return name
    from fpijax._form import form_problem

    plant = plant_named(name)
    for other in T_END:
        base = plant_named(other)
        if (form_problem(base, plant) is None and form_problem(plant, base) is None
                and set(base.params) == set(plant.params)):
            return other
    return "two_mass"


def config_for(name, **overrides):
    plant = plant_named(name)
    raw = {"plant": {"type": plant}, "simulation": {"t_end": T_END[_tabled(name)]}}
    return load_config(raw, overrides)


def stencil_weights(offsets, order):
    """Finite-difference weights for the ``order``-th derivative at 0 from samples at
    ``offsets`` (exact for polynomials of degree < len(offsets))."""
    k = len(offsets)
    vander = np.vander(offsets, k, increasing=True).T
    rhs = np.zeros(k)
    rhs[order] = math.factorial(order)
    return np.linalg.solve(vander, rhs)


def fd_derivatives(sample, h, max_order):
    """Derivatives 0..max_order at t = 0 of t ↦ sample(t), from a 9-point stencil of step h."""
    offsets = np.arange(-4, 5, dtype=float)
    values = np.asarray(jax.jit(jax.vmap(sample))(jnp.asarray(offsets * h)))
    return np.array(
        [np.tensordot(stencil_weights(offsets, j), values, axes=1) / h**j for j in range(max_order + 1)]
    )


def state_and_input(name):
    """A state on the nominal start (moved off it a little) and a held input."""
    from fpijax._loop import _nominal_chain, initial_state
    from fpijax._params import from_config

    cfg = config_for(name)
    params, static = from_config(cfg)
    kind = cfg.nominal_kind
    chain = _nominal_chain(kind, params, static)
    s0 = initial_state(params, static, chain(kind.init(params.nominal), jnp.zeros(())))
    rng = np.random.default_rng(3)
    scale = [1e-3 * (abs(float(x)) + 1e-2) for x in s0]
    s = tuple(jnp.asarray(float(x) + rng.normal() * sc) for x, sc in zip(s0, scale))
    m = static.plant.inputs
    u = jnp.asarray(rng.normal(size=m) if m > 1 else rng.normal())
    return static.plant, s, u, params


# The stencil step balances truncation against rounding for each plant's time scale.
STEP = {"two_mass": 4e-3, "duffing": 2e-2, "arm2": 2e-2, "bergman": 2.0, "pendulum": 1e-2}


@pytest.mark.parametrize("name", PLANTS)
def test_lie_chain_matches_finite_differences_of_the_trajectory(name):
    plant, s, u, params = state_and_input(name)
    p = params.plant
    r = plant.order

    def flow(t):
        end = rk4(lambda x: plant.vector_field(x, u, p), s, t, 400)
        return plant.output(end, p)

    reference = fd_derivatives(flow, STEP[_tabled(name)], r)
    chain = np.asarray(output_derivatives(plant, s, u, p, r))
    scale = np.maximum(np.abs(reference), 1e-6 * np.max(np.abs(reference)))
    np.testing.assert_array_less(np.abs(chain - reference) / scale, 1e-4)


@pytest.mark.parametrize("name", PLANTS)
def test_force_need_inverts_the_models_rth_derivative(name):
    plant, s, _, params = state_and_input(name)
    rng = np.random.default_rng(5)
    for _ in range(3):
        r_des = jnp.asarray(rng.normal(size=plant.inputs) if plant.inputs > 1 else rng.normal())
        a, b = force_need(plant, s, params.model)
        q = a + (b * r_des if jnp.ndim(b) == 0 else b @ r_des)
        realized = output_derivatives(plant, s, q, params.model, plant.order)[-1]
        np.testing.assert_allclose(realized, r_des, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("friction", [{}, {"plant.b1": 0.3, "plant.b2": 0.2}])
def test_two_mass_closed_forms_equal_autodiff(friction):
    cfg = config_for("two_mass", **friction)
    from fpijax._params import from_config

    params, static = from_config(cfg)
    plant = static.plant
    closed, auto = derivations(plant, True), derivations(plant, False)
    rng = np.random.default_rng(7)
    for q1 in (0.3003, 0.2402, 0.2504):  # stretched, compressed (hardening), near the kink
        s = (jnp.asarray(q1), jnp.asarray(0.1501), jnp.asarray(0.05), jnp.asarray(-0.04))
        u = jnp.asarray(rng.normal(scale=3.0))
        np.testing.assert_allclose(
            closed.output_chain(s, u, params.plant), auto.output_chain(s, u, params.plant),
            rtol=1e-11, atol=1e-12,
        )
        np.testing.assert_allclose(
            closed.output_top(s, u, params.plant), auto.output_top(s, u, params.plant),
            rtol=1e-10,
        )
        for got, want in zip(closed.force_need(s, params.model), auto.force_need(s, params.model)):
            np.testing.assert_allclose(got, want, rtol=1e-10)
        # y3 is affine in u with the closed form's constant slope.
        slope = jax.grad(lambda v: auto.output_chain(s, v, params.plant)[3])(u)
        np.testing.assert_allclose(slope, closed.chain_slope(params.plant), rtol=1e-12, atol=1e-15)


@pytest.mark.slow  # test_two_mass_closed_forms_equal_autodiff compares the same paths, unmarked.
def test_two_mass_run_is_the_same_on_the_closed_form_and_autodiff_paths():
    from fpijax._loop import closed_loop_jit
    from fpijax._params import from_config

    cfg = config_for("two_mass", **{"plant.m2": 1.5, "plant.b1": 0.3})
    params, static = from_config(cfg, closed_form=True)
    closed, _ = closed_loop_jit(params, static)
    params, static = from_config(cfg, closed_form=False)
    auto, _ = closed_loop_jit(params, static)
    for key in ("sigma_d_max", "sigma_q_max", "error_max", "force_max", "phi_max"):
        np.testing.assert_allclose(closed[key], auto[key], rtol=1e-8)


@pytest.mark.parametrize("name", PLANTS)
def test_exact_model_floor_is_small_and_adaptation_beats_no_adaptation(name):
    cfg = config_for(name)
    floor = fpijax.run(cfg).summary
    error = ERRORS[_tabled(name)]
    wrong = fpijax.run(cfg, **error).summary
    fixed = fpijax.run(cfg, **error, **{"controller.adaptive": False}).summary
    for s in (floor, wrong):
        assert not s["diverged"] and s["overflow"] == 0
    # The floor is the discretisation's: a parameter error stands well above it.
    assert wrong["sigma_d_max"] > 10 * floor["sigma_d_max"]
    assert fixed["diverged"] or fixed["error_max"] > 10 * wrong["error_max"]


def test_every_shipped_plant_is_registered():
    assert {"two_mass", "duffing", "arm2", "bergman"} <= set(fpijax.plant_types())
