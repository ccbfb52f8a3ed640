"""``arm2_no_coriolis``: arm2 without the velocity-product terms, a model *form*.

    M(q)·q'' = u − g(q) − (b1·w1, b2·w2),    y = (q1, q2)

The Coriolis/centrifugal vector c(q, q') is dropped; M(q), g(q), the states, parameters and
section defaults are arm2's. Used as ``model.type: arm2_no_coriolis`` under an arm2 plant,
or as a plant of its own (its own floor).
"""

from __future__ import annotations

import dataclasses

from fpijax.plants import arm2


def vector_field(s, u, p):
    """arm2's :func:`~fpijax.plants.arm2.dynamics` without c(q, q') (rad/s, rad/s²)."""
    return arm2.dynamics(s, u, p, coriolis=False)


PLANT = dataclasses.replace(
    arm2.PLANT,
    name="arm2_no_coriolis",
    doc="arm2 without the Coriolis and centrifugal terms (a model form)",
    vector_field=vector_field,
)
