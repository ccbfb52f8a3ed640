"""The underactuated two-mass system of the paper's Figure 5 (SPEC §1).

    wall (x = 0) — spring 2 — m2 at q2 — spring 1 — m1 at q1  ← control force Q

State s = (q1, q2, v1, v2) in m and m/s; the output is y = q2. These equations are the single
source for both the exact plant (with friction b1, b2) and the controller's approximate
model (the same :class:`PlantParams` with b1 = b2 = 0).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp


class PlantState(NamedTuple):
    """s = (q1, q2, v1, v2) in m and m/s. A tuple of scalars rather than a (4,) array, so
    that a batch is four contiguous arrays (structure of arrays), which XLA vectorises."""

    q1: jnp.ndarray
    q2: jnp.ndarray
    v1: jnp.ndarray
    v2: jnp.ndarray


class PlantParams(NamedTuple):
    """Plant parameters (SI). Each field is a scalar array; batch by vmapping over fields."""

    m1: jnp.ndarray  # kg
    m2: jnp.ndarray  # kg
    k1: jnp.ndarray  # N/m, spring 1 in tension
    k2: jnp.ndarray  # N/m, spring 2
    kc: jnp.ndarray  # N/m, spring 1 in compression
    k6: jnp.ndarray  # N/m^6, order-6 hardening of spring 1 against compression
    eps: jnp.ndarray  # m, smoothing width of σ
    l1: jnp.ndarray  # m, natural length of spring 1
    l2: jnp.ndarray  # m, natural length of spring 2
    b1: jnp.ndarray  # N s/m, damping of spring 1's elongation rate
    b2: jnp.ndarray  # N s/m, damping of v2 against the wall

    def frictionless(self) -> PlantParams:
        """The model form: the same parameters with b1 = b2 = 0."""
        zero = jnp.zeros_like(self.b1)
        return self._replace(b1=zero, b2=zero)


def smooth_min0(d, eps):
    """σ(Δ) = ½(Δ − √(Δ² + ε²)): a smooth min(Δ, 0), in m."""
    return 0.5 * (d - jnp.sqrt(d * d + eps * eps))


def spring1_force(d, p: PlantParams):
    """Pulling force of the asymmetric spring 1 at elongation d (N)."""
    sig = smooth_min0(d, p.eps)
    return p.k1 * d + (p.kc - p.k1) * sig - p.k6 * sig**6


def spring2_force(d, p: PlantParams):
    """Pulling force of the linear spring 2 at elongation d (N)."""
    return p.k2 * d


def elongations(s, p: PlantParams):
    """(Δ1, Δ2) = (q1 − q2 − l1, q2 − l2), in m."""
    q1, q2 = s[0], s[1]
    return q1 - q2 - p.l1, q2 - p.l2


def vector_field(s, force, p: PlantParams) -> PlantState:
    """ds/dt for state s (a PlantState, or any sequence q1, q2, v1, v2) under the held
    control force ``force`` (N)."""
    v1, v2 = s[2], s[3]
    d1, d2 = elongations(s, p)
    f1 = spring1_force(d1, p) + p.b1 * (v1 - v2)
    a1 = (force - f1) / p.m1
    a2 = (f1 - spring2_force(d2, p) - p.b2 * v2) / p.m2
    return PlantState(v1, v2, a1, a2)
