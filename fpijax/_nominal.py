"""The nominal trajectory: a shifted van der Pol oscillator (SPEC §2).

    m·x'' + μ·(x² − a²)·x' + k·x = 0,    q2N(t) = l2 + shift + x(t)

It starts near its unstable equilibrium and grows into a limit cycle of about 0.02 m.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from fpijax._lie import lie_chain


class NominalParams(NamedTuple):
    """van der Pol parameters (SI)."""

    m: jnp.ndarray  # kg
    k: jnp.ndarray  # N/m
    a: jnp.ndarray  # m
    mu: jnp.ndarray  # N s/m^3
    x0: jnp.ndarray  # m
    v0: jnp.ndarray  # m/s
    shift: jnp.ndarray  # m


class NominalState(NamedTuple):
    x: jnp.ndarray  # m
    v: jnp.ndarray  # m/s


def initial_state(p: NominalParams) -> NominalState:
    """z(0) = (x0, v0)."""
    return NominalState(p.x0, p.v0)


def vector_field(z, p: NominalParams) -> NominalState:
    """dz/dt for z = (x, x')."""
    x, v = z[0], z[1]
    return NominalState(v, -(p.mu * (x * x - p.a * p.a) * v + p.k * x) / p.m)


def trajectory_derivatives(z, p: NominalParams, l2):
    """q2N and its first four time derivatives at oscillator state z, shape (5,).

    These are Lie derivatives of the oscillator's vector field, exact to rounding.
    """
    z = NominalState(*z)
    chain = lie_chain(lambda z: z[0], lambda z: vector_field(z, p), z, 4)
    return chain.at[0].add(l2 + p.shift)
