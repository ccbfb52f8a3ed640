"""Derivations from a plant's declaration alone: Lie chains and the affine force need.

For ds/dt = f(s, u) with u held and an output h(s), the j-th time derivative of h along the
flow is L_f^j h(s), with L_f h = ∇h · f. Nested ``jax.jvp`` computes these exactly (to
rounding), never by finite differences. The model's r-th derivative is affine in u,
y^(r) = A(s) + B(s)·u, so its force need is Q̂(s, r) = B⁻¹·(r − A), with B the Jacobian in u
(docs/method.md). A plant's :class:`~fpijax._plant.ClosedForm` replaces these where present.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp


def lie_derivative(h: Callable, f: Callable) -> Callable:
    """The Lie derivative of h along f.

    **Arguments:**

    - `h`: ``h(s)``, a function of the state pytree ``s``.
    - `f`: ``f(s)``, the vector field, a pytree of the structure of ``s``.

    **Returns:**

    The function s ↦ L_f h(s) = dh/ds · f(s), by ``jax.jvp``.
    """

    def lf_h(s):
        return jax.jvp(h, (s,), (f(s),))[1]

    return lf_h


def lie_chain(h: Callable, f: Callable, s, order: int) -> tuple:
    """The Lie chain of h along f at s, by nested ``jax.jvp``.

    **Arguments:**

    - `h`, `f`: as for :func:`lie_derivative`.
    - `s`: the state, a pytree.
    - `order`: the highest derivative, an int ≥ 0.

    **Returns:**

    (h(s), L_f h(s), …, L_f^order h(s)), a tuple of order + 1 values shaped like h(s).
    """
    funcs = [h]
    for _ in range(order):
        funcs.append(lie_derivative(funcs[-1], f))
    return tuple(g(s) for g in funcs)


def output_derivatives(plant, s, u, p, order: int) -> tuple:
    """The output's time derivatives along the plant's flow, under a held input.

    **Arguments:**

    - `plant`: the :class:`~fpijax.Plant`.
    - `s`: the state, a sequence of scalars (one per state).
    - `u`: the held input, a scalar for m = 1, shape (m,) otherwise (input unit).
    - `p`: the plant's parameters (its ``param_type``).
    - `order`: the highest derivative.

    **Returns:**

    (y, y', …, y^(order)), each a scalar for m = 1, shape (m,) otherwise (output unit per
    time unit to the power of the order).
    """
    return lie_chain(
        lambda x: plant.output(x, p), lambda x: plant.vector_field(x, u, p), tuple(s), order
    )


def force_need(plant, s, model) -> tuple:
    """The model's force need, the input for which its y^(r) equals r, by autodiff.

    With y^(r) = A(s) + B(s)·u affine in u, Q̂(s, r) = B⁻¹·(r − A) = a + b·r.

    **Arguments:**

    - `plant`: the :class:`~fpijax.Plant` whose equations the model uses.
    - `s`: the measured state, a sequence of scalars.
    - `model`: the model's parameters (the plant's ``param_type``).

    **Returns:**

    (a, b): for m = 1 scalars (input unit, input unit per unit of y^(r)); for m > 1,
    a = −B⁻¹·A of shape (m,) and b = B⁻¹ of shape (m, m).
    """
    m = plant.inputs
    dtype = jnp.result_type(s[0])
    zero = jnp.zeros((), dtype) if m == 1 else jnp.zeros((m,), dtype)

    def top(u):
        return output_derivatives(plant, s, u, model, plant.order)[-1]

    if m == 1:
        A, B = jax.jvp(top, (zero,), (jnp.ones_like(zero),))
        return -A / B, 1.0 / B
    A = top(zero)
    B = jax.jacfwd(top)(zero)
    if m == 2:
        # Cramer's rule: elementwise, not a LAPACK call (see docs/notes/perf.md, _lie.py, inv2x2).
        det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
        gain = jnp.stack([jnp.stack([B[1, 1], -B[0, 1]]), jnp.stack([-B[1, 0], B[0, 0]])]) / det
    else:
        gain = jnp.linalg.inv(B)
    from fpijax._fastmath import matvec

    return -matvec(gain, A), gain


class Derivations(NamedTuple):
    """What the cycle needs from a plant, from its closed forms or derived by autodiff.

    - ``output_chain(s, u, p)``: (y, …, y^(r−1)) under the held input;
    - ``output_top(s, u, p)``: y^(r);
    - ``force_need(s, model)``: (a, b) with Q̂(s, r) = a + b·r (b a matrix for m > 1);
    - ``chain_slope``: ``p → ∂y^(r−1)/∂u`` where y^(r−1) is known to be affine in u with a
      constant slope, else None (then y^(r−1)(s_n, Q_n) is evaluated afresh).
    """

    output_chain: Callable
    output_top: Callable
    force_need: Callable
    chain_slope: Callable | None


def derivations(plant, closed_form: bool = True) -> Derivations:
    """What the cycle needs from a plant.

    **Arguments:**

    - `plant`: the :class:`~fpijax.Plant`.
    - `closed_form`: use the plant's :class:`~fpijax.ClosedForm` where it has one (False:
        autodiff always, as the tests compare).

    **Returns:**

    The :class:`Derivations`: the closed forms where present and asked for, else the
    nested-jvp ones (``chain_slope`` None).
    """
    if closed_form and plant.closed_form is not None:
        cf = plant.closed_form
        return Derivations(cf.output_chain, cf.output_top, cf.force_need, cf.chain_slope)
    r = plant.order
    return Derivations(
        lambda s, u, p: output_derivatives(plant, s, u, p, r - 1),
        lambda s, u, p: output_derivatives(plant, s, u, p, r)[-1],
        lambda s, model: force_need(plant, s, model),
        None,
    )
