"""``bergman_linear``: bergman with its bilinear term linearised at the basal level, a model
*form* (docs/method.md, Model forms).

    G' = −p1·(G − Gb) − X·Gb + w·M      (X, I and M as in bergman)

Same states, parameters and section defaults as bergman. Used as ``model.type:
bergman_linear`` under a bergman plant, or as a plant of its own (its own floor).
"""

from __future__ import annotations

import dataclasses

from fpijax.plants import bergman


def vector_field(s, u, p):
    """bergman's vector field with X·G replaced by X·Gb in G' (per minute)."""
    G, X, I, M = s
    return (-p.p1 * (G - p.Gb) - X * p.Gb + p.w * M, *bergman.vector_field(s, u, p)[1:])


PLANT = dataclasses.replace(
    bergman.PLANT,
    name="bergman_linear",
    doc="bergman with X·G linearised to X·Gb (a model form)",
    vector_field=vector_field,
)
