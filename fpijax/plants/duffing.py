"""``duffing``: a forced Duffing oscillator (docs/method.md), relative order 2, one input.

    m·x'' = u − b·x' − k·x − k3·x³,    y = x

State (x, v) in m and m/s; u is a force (N).
"""

from __future__ import annotations

from fpijax._plant import Param, Plant


def vector_field(s, u, p):
    """The oscillator's equations.

    **Arguments:**

    - `s`: the state (x, v) (m, m/s).
    - `u`: the force (N).
    - `p`: the parameters (``m``, ``b``, ``k``, ``k3``).

    **Returns:**

    (x', v') = (v, (u − b·v − k·x − k3·x³)/m) (m/s, m/s²).
    """
    x, v = s
    return (v, (u - p.b * v - p.k * x - p.k3 * x**3) / p.m)


PLANT = Plant(
    name="duffing",
    doc="forced Duffing oscillator, m x'' = u - b x' - k x - k3 x^3",
    states=("x", "v"),
    outputs=("x",),
    order=2,
    params={
        "m": Param(1.0, "kg", 0.0, 1e6, "mass", positive=True),
        "b": Param(0.1, "N s/m", 0.0, 1e6, "viscous damping"),
        "k": Param(1.0, "N/m", -1e6, 1e6, "linear stiffness (negative: double well)"),
        "k3": Param(10.0, "N/m^3", -1e6, 1e6, "cubic stiffness"),
    },
    vector_field=vector_field,
    output=lambda s, p: s[0],
    units={"x": "m", "v": "m/s", "y": "m", "u": "N", "t": "s"},
    defaults={
        "nominal": {"kind": "sine", "amplitude": 1.0, "omega": 1.0, "phase": 0.0, "offset": 0.0},
        "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 1000.0,
                       "sliding_K": 10.0, "sliding_phi": 0.1},
        "simulation": {"t_end": 20.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 10.0},
    },
)
