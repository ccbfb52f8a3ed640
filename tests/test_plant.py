"""The plant's equations of motion against physics: energy conservation and dissipation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import params_for

from fpijax._rk4 import rk4
from fpijax.plants import get_plant
from fpijax.plants.two_mass import elongations, smooth_min0, spring1_force, vector_field


def spring1_potential(d, p, nodes=64):
    """U1(Δ) = ∫_0^Δ F1, by Gauss–Legendre quadrature (independent of any closed form)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    xs = 0.5 * d * (x + 1.0)
    return 0.5 * d * jnp.sum(w * spring1_force(xs, p))


def energy(s, p):
    d1, d2 = elongations(s, p)
    return (
        0.5 * p.m1 * s[2] ** 2
        + 0.5 * p.m2 * s[3] ** 2
        + spring1_potential(d1, p)
        + 0.5 * p.k2 * d2**2
    )


def simulate_free(s0, p, dt, n, substeps=4):
    zero = jnp.zeros(())
    s0 = tuple(s0)

    def step(s, _):
        s = rk4(lambda x: vector_field(x, zero, p), s, dt, substeps)
        return s, s

    return jax.lax.scan(step, s0, None, length=n)[1]


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # order-6 hardening: spring 1 compresses in the free motion from rest
        {"plant.k6": 0.0, "plant.kc": 1.0e4, "plant.eps": 1.0e-3},  # bilinear spring
    ],
)
def test_free_frictionless_plant_conserves_energy(overrides):
    params, _ = params_for(**overrides)
    p = params.plant
    # Released with spring 1 compressed by 2 cm: the motion crosses the kink every swing.
    s0 = jnp.array([0.2 - 0.02, 0.1, 0.0, 0.0])
    states = simulate_free(s0, p, 1e-3, 3000)
    e0 = energy(s0, p)
    energies = jax.vmap(lambda s: energy(s, p))(states)
    drift = float(jnp.max(jnp.abs(energies - e0)) / e0)
    assert drift < 1e-6, drift
    # The motion really does visit compression (otherwise the test would not test kc, k6).
    assert float(jnp.min(states[0] - states[1] - p.l1)) < -1e-3


def test_friction_dissipates_energy_monotonically():
    params, _ = params_for(**{"plant.b1": 0.5, "plant.b2": 0.3})
    p = params.plant
    s0 = jnp.array([0.25, 0.12, 0.0, 0.3])
    states = simulate_free(s0, p, 1e-3, 2000)
    energies = np.asarray(jax.vmap(lambda s: energy(s, p))(states))
    assert np.all(np.diff(energies) < 1e-12)
    assert energies[-1] < 0.5 * energies[0]


def test_smooth_min_approaches_min():
    d = jnp.linspace(-0.1, 0.1, 201)
    for eps in (1e-3, 1e-5):
        err = jnp.max(jnp.abs(smooth_min0(d, eps) - jnp.minimum(d, 0.0)))
        assert float(err) <= eps / 2 + 1e-15


def test_rk4_is_fourth_order():
    """Halving the step divides the error on a harmonic oscillator by about 16."""
    f = lambda x: jnp.array([x[1], -x[0]])  # noqa: E731
    x0 = jnp.array([1.0, 0.0])
    errs = []
    for sub in (8, 16):
        x = rk4(f, x0, 2.0, sub)
        errs.append(float(jnp.linalg.norm(x - jnp.array([jnp.cos(2.0), -jnp.sin(2.0)]))))
    assert 14 < errs[0] / errs[1] < 18


# --- arm2 and its model forms against SPEC §7.4 / §9.2 written out in NumPy ---------------


def _arm2_numpy(s, u, p, coriolis=True, b=(0.0, 0.0)):
    """SPEC §7.4's M(q)·q'' + c(q, q') + g(q) + b∘q' = u, solved for q'' with np.linalg."""
    q1, q2, w1, w2 = s
    m1, m2, a1, a2, g = p
    M = np.array([[(m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * np.cos(q2),
                   m2 * a2**2 + m2 * a1 * a2 * np.cos(q2)],
                  [m2 * a2**2 + m2 * a1 * a2 * np.cos(q2), m2 * a2**2]])
    h = m2 * a1 * a2 * np.sin(q2)
    c = np.array([-h * (2 * w1 * w2 + w2**2), h * w1**2]) if coriolis else np.zeros(2)
    grav = np.array([(m1 + m2) * g * a1 * np.cos(q1) + m2 * g * a2 * np.cos(q1 + q2),
                     m2 * g * a2 * np.cos(q1 + q2)])
    acc = np.linalg.solve(M, np.asarray(u) - c - grav - np.asarray(b) * np.array([w1, w2]))
    return np.array([w1, w2, *acc])


@pytest.mark.parametrize("name, coriolis", [("arm2", True), ("arm2_no_coriolis", False)])
def test_arm2_and_its_form_equal_the_spec_equations(name, coriolis):
    plant = get_plant(name)
    rng = np.random.default_rng(3)
    p = plant.param_type(m1=1.3, m2=0.7, a1=0.9, a2=1.1, g=9.81, b1=0.2, b2=0.1)
    for _ in range(50):
        # Angles far outside ±π too: the vectorised sine and cosine reduce them.
        s = rng.uniform(-40.0, 40.0, 4)
        u = rng.uniform(-20.0, 20.0, 2)
        got = np.array(plant.vector_field(tuple(jnp.asarray(s)), jnp.asarray(u), p))
        want = _arm2_numpy(s, u, (1.3, 0.7, 0.9, 1.1, 9.81), coriolis, (0.2, 0.1))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_bergman_linear_is_bergman_with_x_g_at_the_basal_level():
    lin, full = get_plant("bergman_linear"), get_plant("bergman")
    assert lin.states == full.states and dict(lin.params) == dict(full.params)
    assert lin.defaults == full.defaults and lin.order == full.order == 3
    p = lin.param_type(**{k: v.default for k, v in lin.params.items()})
    s, u = (180.0, 0.01, 30.0, 2.0), 5000.0
    got = np.array(lin.vector_field(s, u, p), float)
    G, X, I, M = s
    want = [-p.p1 * (G - p.Gb) - X * p.Gb + p.w * M, -p.p2 * X + p.p3 * (I - p.Ib),
            -p.n * (I - p.Ib) + u / p.VI, -M / p.meal_tau]
    np.testing.assert_allclose(got, want, rtol=1e-15)
