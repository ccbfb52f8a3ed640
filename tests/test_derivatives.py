"""Lie-derivative chains against finite differences of simulated trajectories, and the
model's force need against its own 4th derivative."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import params_for

from fpijax import _nominal as nominal
from fpijax._lie import lie_chain, output_derivatives
from fpijax._force_need import force_need, force_need_autodiff
from fpijax.plants.two_mass import PlantState, vector_field
from fpijax._rk4 import rk4


def stencil_weights(offsets, order):
    """Finite-difference weights for the ``order``-th derivative at 0 from samples at
    ``offsets`` (exact for polynomials of degree < len(offsets))."""
    k = len(offsets)
    vander = np.vander(offsets, k, increasing=True).T  # row j: offsets**j
    rhs = np.zeros(k)
    rhs[order] = math.factorial(order)
    return np.linalg.solve(vander, rhs)


def fd_derivatives(sample, h, max_order):
    """Derivatives 0..max_order at t = 0 of t ↦ sample(t), from a 9-point stencil of step h.

    ``sample`` is a JAX function of t, evaluated on all stencil points at once."""
    offsets = np.arange(-4, 5, dtype=float)
    values = np.asarray(jax.jit(jax.vmap(sample))(jnp.asarray(offsets * h)))
    return np.array([stencil_weights(offsets, j) @ values / h**j for j in range(max_order + 1)])


@pytest.mark.parametrize(
    "overrides, q1, force, h",
    [
        # The stencil step h balances truncation against rounding for each case's stiffness.
        ({}, 0.3003, 3.0, 4e-3),  # relative order 4: y3 is independent of Q
        ({"plant.b1": 0.3, "plant.b2": 0.2}, 0.3003, 3.0, 4e-3),  # friction: y3 depends on Q
        ({}, 0.2402, 3.0, 1e-3),  # spring 1 compressed by 1 cm: the stiff hardening acts
        ({"plant.k6": 0.0, "plant.kc": 1.0e4, "plant.eps": 1.0e-3}, 0.2504, -2.0, 5e-4),  # kink
    ],
)
def test_output_derivatives_match_finite_differences(overrides, q1, force, h):
    params, _ = params_for(**overrides)
    p = params.plant
    s = jnp.array([q1, 0.1501, 0.05, -0.04])
    q = jnp.asarray(force)
    flow = lambda t: rk4(lambda x: vector_field(x, q, p), PlantState(*s), t, 400)[1]  # noqa: E731
    reference = fd_derivatives(flow, h, 4)
    chain = np.asarray(output_derivatives(s, q, p, order=4))
    scale = np.maximum(np.abs(reference), 1e-3)
    np.testing.assert_array_less(np.abs(chain - reference) / scale, 1e-4)


def test_nominal_derivatives_match_finite_differences():
    params, _ = params_for()
    no = params.nominal
    z = jnp.array([0.012, -0.15])
    flow = lambda t: rk4(lambda x: nominal.vector_field(x, no), nominal.NominalState(*z), t, 400)[0]  # noqa: E731
    reference = fd_derivatives(flow, 2e-3, 4)
    chain = np.array(nominal.trajectory_derivatives(z, no, params.plant.l2))
    chain[0] -= float(params.plant.l2 + no.shift)
    scale = np.maximum(np.abs(reference), 1e-3)
    np.testing.assert_array_less(np.abs(chain - reference) / scale, 1e-4)


def test_lie_chain_of_linear_system_is_matrix_power():
    """For f(x) = A x and h(x) = c·x, L_f^j h(x) = c A^j x exactly."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(4, 4))
    c = rng.normal(size=4)
    x = rng.normal(size=4)
    chain = lie_chain(lambda x: jnp.dot(c, x), lambda x: A @ x, x, 4)
    expected = [c @ np.linalg.matrix_power(A, j) @ x for j in range(5)]
    np.testing.assert_allclose(chain, expected, rtol=1e-12)


@pytest.mark.parametrize("overrides", [{}, {"model.k6": 0.0, "model.kc": 1.0e4, "model.eps": 1e-3}])
def test_force_need_inverts_the_models_fourth_derivative(overrides):
    params, _ = params_for(**overrides)
    model = params.model
    rng = np.random.default_rng(1)
    # Spring 1 stretched (the biased case) and compressed by about 1 mm.
    for q1 in [0.30, 0.30, 0.249, 0.249]:
        s = jnp.array([q1, 0.15, 0.0, 0.0]) + jnp.asarray(rng.normal(scale=[1e-4, 1e-4, 0.1, 0.1]))
        r = jnp.asarray(rng.normal(scale=300.0))
        q = force_need(s, r, model)
        realized = output_derivatives(s, q, model, order=4)[4]
        assert abs(float(realized - r)) < 1e-9 * max(1.0, abs(float(r)))
        assert abs(float(q - force_need_autodiff(s, r, model))) < 1e-10 * max(1.0, abs(float(q)))


def test_force_need_is_vmappable_and_differentiable():
    params, _ = params_for()
    s = jnp.array([0.3, 0.15, 0.01, -0.02])
    rs = jnp.linspace(-100, 100, 7)
    qs = jax.vmap(lambda r: force_need(s, r, params.model))(rs)
    # Affine in r with slope m1·m2/F1'.
    slope = jax.grad(lambda r: force_need(s, r, params.model))(0.0)
    np.testing.assert_allclose(np.diff(qs) / np.diff(rs), float(slope), rtol=1e-9)


# --- closed forms against the autodiff forms -----------------------------------------------

from fpijax.plants import two_mass_closed as closed_form  # noqa: E402

CASES = [
    ({}, 0.3003),
    ({"plant.b1": 0.3, "plant.b2": 0.2}, 0.3003),
    ({}, 0.2402),
    ({"plant.k6": 0.0, "plant.kc": 1.0e4, "plant.eps": 1.0e-3}, 0.2504),
]


@pytest.mark.parametrize("overrides, q1", CASES)
def test_closed_form_chain_equals_autodiff(overrides, q1):
    params, _ = params_for(**overrides)
    p = params.plant
    rng = np.random.default_rng(3)
    for _ in range(4):
        s = jnp.array([q1, 0.1501, 0.0, 0.0]) + jnp.asarray(
            rng.normal(scale=[1e-4, 1e-4, 0.1, 0.1])
        )
        q = jnp.asarray(rng.normal(scale=5.0))
        auto = output_derivatives(s, q, p, order=4)
        np.testing.assert_allclose(
            closed_form.output_chain(s, q, p), auto[:4], rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(closed_form.output_fourth(s, q, p), auto[4], rtol=1e-11)
        a, b = closed_form.force_need_affine(s, params.model)
        for r in (-300.0, 0.0, 250.0):
            np.testing.assert_allclose(
                a + b * r, force_need_autodiff(s, r, params.model), rtol=1e-11
            )
        d = s[0] - s[1] - p.l1
        f, df, ddf = closed_form.spring1_derivatives(d, p)
        from fpijax.plants.two_mass import spring1_force

        np.testing.assert_allclose(f, spring1_force(d, p), rtol=1e-14)
        np.testing.assert_allclose(df, jax.grad(spring1_force)(d, p), rtol=1e-12)
        np.testing.assert_allclose(ddf, jax.grad(jax.grad(spring1_force))(d, p), rtol=1e-10)


def test_closed_form_nominal_chain_equals_autodiff():
    params, _ = params_for()
    no = params.nominal
    for z in ([1e-4, 0.0], [0.012, -0.15], [-0.02, 0.3]):
        z = jnp.array(z)
        auto = nominal.trajectory_derivatives(z, no, 0.0).at[0].add(-no.shift)
        np.testing.assert_allclose(closed_form.nominal_chain(z, no), auto, rtol=1e-12, atol=1e-15)
