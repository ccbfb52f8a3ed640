"""Lie-derivative chains: exact time derivatives of an output along a vector field.

For dx/dt = f(x) and an output h(x), the j-th time derivative of h along the flow is
L_f^j h(x), with L_f h = ∇h · f. Nested ``jax.jvp`` computes these exactly (to rounding),
never by finite differences.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from fpijax.plants.two_mass import PlantState, vector_field


def lie_derivative(h: Callable, f: Callable) -> Callable:
    """x ↦ L_f h(x) = dh/dx · f(x)."""

    def lf_h(x):
        return jax.jvp(h, (x,), (f(x),))[1]

    return lf_h


def lie_chain(h: Callable, f: Callable, x, order: int):
    """[h(x), L_f h(x), ..., L_f^order h(x)], stacked into shape (order + 1,) + h's shape."""
    funcs = [h]
    for _ in range(order):
        funcs.append(lie_derivative(funcs[-1], f))
    return jnp.stack([g(x) for g in funcs])


def output_derivatives(s, force, p, order: int = 4):
    """Time derivatives of the output q2, orders 0..order, at plant state s under the held
    force (N). Units: m, m/s, m/s², m/s³, m/s⁴. Shape (order + 1,)."""
    s = PlantState(*s)
    return lie_chain(lambda x: x[1], lambda x: vector_field(x, force, p), s, order)
