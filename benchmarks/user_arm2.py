"""arm2 written again as a user's ``Plant``, from its equations in docs/method.md alone.

What a user with a MIMO plant of their own writes: the mass matrix as a matrix, the
velocity products, gravity and friction as vectors, the accelerations by ``jnp.linalg.solve``,
XLA's own sine and cosine, no closed forms (fpijax derives the Lie chain and the force need
by automatic differentiation). ``benchmarks/throughput.py`` times it beside the shipped arm2.
"""

from __future__ import annotations

import fpijax
from fpijax._jnp import jnp


def vector_field(s, u, p):
    """M(q)·q'' + c(q, q') + g(q) + (b1·w1, b2·w2) = u, solved for q''."""
    q1, q2, w1, w2 = s
    c2 = jnp.cos(q2)
    m11 = (p.m1 + p.m2) * p.a1**2 + p.m2 * p.a2**2 + 2 * p.m2 * p.a1 * p.a2 * c2
    m12 = p.m2 * p.a2**2 + p.m2 * p.a1 * p.a2 * c2
    m22 = p.m2 * p.a2**2
    mass = jnp.array([[m11, m12], [m12, m22]])
    h = p.m2 * p.a1 * p.a2 * jnp.sin(q2)
    coriolis = jnp.array([-h * (2 * w1 * w2 + w2**2), h * w1**2])
    gravity = jnp.array([
        (p.m1 + p.m2) * p.g * p.a1 * jnp.cos(q1) + p.m2 * p.g * p.a2 * jnp.cos(q1 + q2),
        p.m2 * p.g * p.a2 * jnp.cos(q1 + q2),
    ])
    friction = jnp.array([p.b1 * w1, p.b2 * w2])
    acc = jnp.linalg.solve(mass, u - coriolis - gravity - friction)
    return (w1, w2, acc[0], acc[1])


PLANT = fpijax.Plant(
    name="user_arm2",
    doc="arm2 as a user writes it from docs/method.md (no closed forms, jnp.linalg.solve)",
    states=("q1", "q2", "w1", "w2"),
    outputs=("q1", "q2"),
    inputs=2,
    order=2,
    params={
        "m1": fpijax.Param(1.0, "kg", 0.0, 1e4, "mass at the end of link 1", positive=True),
        "m2": fpijax.Param(1.0, "kg", 0.0, 1e4, "mass at the end of link 2", positive=True),
        "a1": fpijax.Param(1.0, "m", 0.0, 100.0, "length of link 1", positive=True),
        "a2": fpijax.Param(1.0, "m", 0.0, 100.0, "length of link 2", positive=True),
        "g": fpijax.Param(9.81, "m/s^2", 0.0, 100.0, "gravitational acceleration"),
        "b1": fpijax.Param(0.0, "N m s", 0.0, 1e4, "viscous friction of joint 1"),
        "b2": fpijax.Param(0.0, "N m s", 0.0, 1e4, "viscous friction of joint 2"),
    },
    vector_field=vector_field,
    output=lambda s, p: jnp.stack([s[0], s[1]]),
    units={"q1": "rad", "q2": "rad", "w1": "rad/s", "w2": "rad/s", "y": "rad", "u": "N m",
           "t": "s"},
    defaults={
        "nominal": {"kind": "sine", "amplitude": [0.5, 0.8], "omega": [1.0, 1.5],
                    "phase": [0.0, 0.0], "offset": [0.3, 0.5]},
        "controller": {"Lambda": 10.0, "D": 100.0, "D_q": 3000.0},
        "simulation": {"t_end": 10.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 10.0},
    },
)
