"""``approach``: y_N = target + (start − target)·e^{−t/tau}·Σ_{k=0..r}(t/tau)^k/k!, a smooth
move whose derivatives 1..r vanish at t = 0; derivatives by nested jvp in t (exact)."""

from __future__ import annotations

from fpijax._jnp import jnp
from fpijax._nominal import Nominal, jvp_chain
from fpijax._plant import Param


def _chain(_, t, p, order, offset):
    def y(t):
        x = t / p.tau
        term, total = 1.0 + 0.0 * x, 1.0 + 0.0 * x
        for k in range(1, order + 1):
            term = term * x / k
            total = total + term
        return p.target + (p.start - p.target) * jnp.exp(-x) * total

    return jvp_chain(y, t, order)


NOMINAL = Nominal(
    name="approach",
    params={
        "start": Param(0.0, "{y}", -1e4, 1e4, "approach start"),
        "target": Param(1.0, "{y}", -1e4, 1e4, "approach target"),
        "tau": Param(1.0, "{t}", 1e-9, 1e9, "approach tau"),
    },
    chain=_chain,
    required=("start", "target", "tau"),
    doc="a smooth move from start to target with time constant tau",
)
