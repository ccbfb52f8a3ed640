"""Nominal trajectories: exact derivatives against finite differences in time."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_contract import fd_derivatives

from fpijax._lie import lie_chain
from fpijax._nominal import get_nominal
from fpijax._rk4 import rk4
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
