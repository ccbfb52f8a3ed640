"""``sine``: y_N = offset + amplitude·sin(omega·t + phase), derivatives in closed form."""

from __future__ import annotations

from fpijax._jnp import jnp
from fpijax._nominal import Nominal
from fpijax._plant import Param


def _chain(_, t, p, order, offset):
    angle = p.omega * t + p.phase
    s, c = jnp.sin(angle), jnp.cos(angle)
    cycle = (s, c, -s, -c)  # d^j/dθ^j sin θ
    out = [p.offset + p.amplitude * s]
    scale = p.amplitude
    for j in range(1, order + 1):
        scale = scale * p.omega
        out.append(scale * cycle[j % 4])
    return tuple(out)


NOMINAL = Nominal(
    name="sine",
    params={
        "amplitude": Param(1.0, "{y}", -1e4, 1e4, "sine amplitude"),
        "omega": Param(1.0, "rad/{t}", -1e5, 1e5, "sine omega"),
        "phase": Param(0.0, "rad", -1e3, 1e3, "sine phase"),
        "offset": Param(0.0, "{y}", -1e4, 1e4, "sine offset"),
    },
    chain=_chain,
    required=("amplitude", "omega", "offset"),
    doc="offset + amplitude·sin(omega·t + phase)",
)
