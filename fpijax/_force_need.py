"""The approximate model's inverse: the force Q̂(s, r) that makes the model's q2'''' equal r.

For the frictionless model form, q2'''' is affine in Q (relative order 4), so the inverse is
exact. :func:`force_need` is SPEC §3's hand-derived closed form; :func:`force_need_autodiff`
derives the same from :func:`fpijax.plants.two_mass.vector_field` alone, and the tests hold them equal.
"""

from __future__ import annotations

import jax

from fpijax._lie import output_derivatives
from fpijax.plants.two_mass import PlantParams, elongations, spring1_force, spring2_force


def force_need(s, r, model: PlantParams):
    """Q̂ (N) with model parameters (friction ignored), at state s for desired q2'''' r (m/s⁴).

    Q̂ = F1 + m1·( q2'' + (m2·r − F1''·Δ1'² + k2·q2'') / F1' ),  q2'' = (F1 − F2)/m2
    """
    d1, d2 = elongations(s, model)
    rate1 = s[2] - s[3]
    f1_of = lambda d: spring1_force(d, model)  # noqa: E731
    df1_of = jax.grad(f1_of)
    f1 = f1_of(d1)
    df1 = df1_of(d1)
    ddf1 = jax.grad(df1_of)(d1)
    acc2 = (f1 - spring2_force(d2, model)) / model.m2
    return f1 + model.m1 * (acc2 + (model.m2 * r - ddf1 * rate1**2 + model.k2 * acc2) / df1)


def force_need_autodiff(s, r, model: PlantParams):
    """Q̂ by autodiff: solve α + β·Q = r with α, β from the model's own Lie-derivative chain."""
    model = model.frictionless()
    fourth = lambda q: output_derivatives(s, q, model)[4]  # noqa: E731
    alpha, beta = jax.jvp(fourth, (0.0 * r,), (1.0 + 0.0 * r,))
    return (r - alpha) / beta
