"""``sliding``: a sliding-mode design with a smoothed switch (docs/method.md, Kinematic designs).

With one Λ > 0, the surface s = (d/dt + Λ)^(r−1) e = Σ_{j=0}^{r−1} C(r−1, j)·Λ^(r−1−j)·e^(j)
and the design ṡ = −K·tanh(s/φ) give

    r_des = y_N^(r) + Σ_{j=0}^{r−2} C(r−1, j)·Λ^(r−1−j)·e^(j+1) + K·tanh(s/φ),

componentwise for m > 1, with K = ``controller.sliding_K`` (unit of y^(r)) and
φ = ``controller.sliding_phi`` (unit of y^(r−1), like s). No integral state. Their scale is
the plant's, so they have no global default: a plant declares them in its controller
defaults, else the config gives them. The discrete loop needs roughly τ·K/φ ≲ 1.
"""

from __future__ import annotations

import math

from fpijax._jnp import jnp
from fpijax._kinematic import Kinematic
from fpijax._plant import Param


def _prepare(p, r):
    lam = p.Lambda[0]  # one Λ (a list is refused under sliding): every level holds it
    weights = tuple(math.comb(r - 1, j) * lam ** (r - 1 - j) for j in range(r))
    return weights, p.sliding_K, p.sliding_phi


def _desired(top, errors, integrated_error, aux, n, tau):
    weights, K, phi = aux
    r = len(errors)
    surface = weights[r - 1] * errors[r - 1]
    for j in range(r - 1):
        surface = surface + weights[j] * errors[j]
    out = top
    for j in range(r - 1):
        out = out + weights[j] * errors[j + 1]
    return out + K * jnp.tanh(surface / phi)


KINEMATIC = Kinematic(
    name="sliding",
    doc="sliding mode: s = (d/dt + Lambda)^(r-1) e, s' = -K tanh(s/phi); needs about "
        "dt*K/phi <= 1",
    prepare=_prepare,
    desired=_desired,
    params={
        "sliding_K": Param(math.nan, "{r}", 0.0, 1e12,
                           "sliding gain K; the loop needs about dt*K/phi <= 1", positive=True),
        "sliding_phi": Param(math.nan, "{s}", 0.0, 1e12,
                             "boundary layer phi of s; dt*K/phi <= ~1", positive=True),
    },
    lambda_list=False,
)
