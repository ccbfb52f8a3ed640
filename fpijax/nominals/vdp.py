"""``vdp``: the shifted van der Pol oscillator of the paper, m·x'' + μ·(x² − a²)·x' + k·x = 0.

x is integrated by RK4 with the control cycle; y_N = offset + shift + x, where the offset is
the plant's (two_mass: its l2; others 0). Derivatives are Lie derivatives of the
oscillator's vector field (a closed form up to order 4, tested equal to the nested-jvp
chain). Its keys are scalars: with m > 1 every output follows one oscillator.
"""

from __future__ import annotations

import re

from fpijax._nominal import Nominal
from fpijax._plant import Param


def vdp_field(z, p):
    """The oscillator's vector field.

    **Arguments:**

    - `z`: the oscillator state (x, x') (output unit, output unit per time unit).
    - `p`: the parameters (``m``, ``k``, ``a``, ``mu``).

    **Returns:**

    dz/dt = (x', x'').
    """
    x, v = z
    return (v, -(p.mu * (x * x - p.a * p.a) * v + p.k * x) / p.m)


def vdp_closed_chain(z, p):
    """The oscillator's output chain in closed form, up to order 4.

    **Arguments:**

    - `z`: the oscillator state (x, v).
    - `p`: the parameters (``m``, ``k``, ``a``, ``mu``).

    **Returns:**

    (x, x', x'', x''', x'''') at z: the state and its Lie derivatives along
    :func:`vdp_field` (tested equal to the nested-jvp chain).
    """
    x, v = z
    gap = x * x - p.a * p.a
    acc = -(p.mu * gap * v + p.k * x) / p.m
    jerk = -(p.mu * (2.0 * x * v * v + gap * acc) + p.k * v) / p.m
    snap = -(p.mu * (2.0 * v**3 + 6.0 * x * v * acc + gap * jerk) + p.k * acc) / p.m
    return (x, v, acc, jerk, snap)


def _chain(z, t, p, order, offset):
    if order <= 4:
        chain = vdp_closed_chain(z, p)[: order + 1]
    else:
        from fpijax._lie import lie_chain

        chain = lie_chain(lambda z: z[0], lambda z: vdp_field(z, p), z, order)
    return (offset + p.shift + chain[0], *chain[1:])


def _advance(z, p, dt, substeps):
    from fpijax._rk4 import rk4

    return rk4(lambda x: vdp_field(x, p), z, dt, substeps)


def _coefficient_units(y: str, t: str) -> dict[str, str]:
    """Units of the oscillator's m, k and mu. Only their ratios shape x(t): with x in metres
    and t in seconds they read as a mass, a stiffness and a damping (kg, N/m, N s/m³); for
    any other output, m is a pure number, k is 1/t² and mu 1/(y²·t)."""
    if (y, t) == ("m", "s"):
        return {"m": "kg", "k": "N/m", "mu": "N s/m^3"}
    power = re.fullmatch(r"([A-Za-z]+)\^(\d+)", y)  # mm^3 squared is mm^6, not mm^3^2
    y2 = f"{power[1]}^{2 * int(power[2])}" if power else f"({y})^2" if "/" in y or " " in y \
        else f"{y}^2"
    return {"m": "1", "k": f"1/{t}^2" if t else "1", "mu": f"1/({y2} {t})" if y and t else "1"}


NOMINAL = Nominal(
    name="vdp",
    params={
        "m": Param(5.0, "", 0.0, 1e6, "vdp m", positive=True),
        "k": Param(500.0, "", 0.0, 1e9, "vdp k", positive=True),
        "a": Param(0.01, "{y}", 0.0, 1e3, "vdp a", positive=True),
        "mu": Param(1.0e5, "", 0.0, 1e12, "vdp mu"),
        "x0": Param(1.0e-4, "{y}", -1e3, 1e3, "vdp x0"),
        "v0": Param(0.0, "{y}/{t}", -1e6, 1e6, "vdp v0"),
        "shift": Param(0.05, "{y}", -1e4, 1e4, "vdp shift"),
    },
    chain=_chain,
    init=lambda p: (p.x0, p.v0),
    advance=_advance,
    vector_keys=False,
    uses_plant_offset=True,
    units=_coefficient_units,
    doc="a shifted van der Pol oscillator (the paper's nominal), offset by the plant's rest output",
)
