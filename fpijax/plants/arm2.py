"""``arm2``: a planar two-link arm with point masses at the link ends (docs/method.md).

    M(q)·q'' + c(q, q') + g(q) + (b1·w1, b2·w2) = u,    y = (q1, q2)

Relative order 2 in each of the two joint torques u (N m). State (q1, q2, w1, w2) in rad
and rad/s; q1 from the horizontal, q2 relative to link 1.
"""

from __future__ import annotations

from fpijax._jnp import jnp
from fpijax._plant import Param, Plant


def _trig(q1, q2):
    """cos q1, sin q2, cos q2, cos(q1 + q2) from two vectorised reductions (XLA's CPU sine
    and cosine are calls it cannot vectorise, issue 18; see docs/notes/perf.md, plants/arm2.py)."""
    from fpijax._fastmath import sincos  # imports JAX: declaring the plant must not

    sin1, cos1 = sincos(q1)
    sin2, cos2 = sincos(q2)
    return cos1, sin2, cos2, cos1 * cos2 - sin1 * sin2


def dynamics(s, u, p, coriolis: bool = True):
    """The arm's equations of motion, M(q)·q'' = u − c(q, q') − g(q) − (b1·w1, b2·w2).

    **Arguments:**

    - `s`: the state (q1, q2, w1, w2) (rad, rad/s).
    - `u`: the joint torques, shape (2,) (N m).
    - `p`: the parameters (``arm2``'s keys).
    - `coriolis`: keep the velocity-product vector c; False drops it (the
        arm2_no_coriolis form).

    **Returns:**

    (q1', q2', w1', w2') (rad/s, rad/s²).
    """
    q1, q2, w1, w2 = s
    cos1, sin2, cos2, c12 = _trig(q1, q2)
    m11 = (p.m1 + p.m2) * p.a1**2 + p.m2 * p.a2**2 + 2.0 * p.m2 * p.a1 * p.a2 * cos2
    m12 = p.m2 * p.a2**2 + p.m2 * p.a1 * p.a2 * cos2
    m22 = p.m2 * p.a2**2
    h = p.m2 * p.a1 * p.a2 * sin2
    g1 = (p.m1 + p.m2) * p.g * p.a1 * cos1 + p.m2 * p.g * p.a2 * c12
    g2 = p.m2 * p.g * p.a2 * c12
    if coriolis:
        rhs1 = u[0] + h * (2.0 * w1 * w2 + w2 * w2) - g1 - p.b1 * w1
        rhs2 = u[1] - h * w1 * w1 - g2 - p.b2 * w2
    else:
        rhs1 = u[0] - g1 - p.b1 * w1
        rhs2 = u[1] - g2 - p.b2 * w2
    det = m11 * m22 - m12 * m12
    # Both accelerations by one division (one kernel per RK4 stage; see docs/notes/perf.md,
    # _once.py): the same numbers as (m22·rhs1 − m12·rhs2)/det and (m11·rhs2 − m12·rhs1)/det.
    from fpijax._once import divide_pair

    acc1, acc2 = divide_pair(m22 * rhs1 - m12 * rhs2, m11 * rhs2 - m12 * rhs1, det)
    return (w1, w2, acc1, acc2)


def vector_field(s, u, p):
    """arm2's vector field: :func:`dynamics` with the Coriolis and centrifugal terms."""
    return dynamics(s, u, p)


PLANT = Plant(
    name="arm2",
    doc="planar two-link arm with point masses, two joint torques",
    states=("q1", "q2", "w1", "w2"),
    outputs=("q1", "q2"),
    inputs=2,
    order=2,
    params={
        "m1": Param(1.0, "kg", 0.0, 1e4, "mass at the end of link 1", positive=True),
        "m2": Param(1.0, "kg", 0.0, 1e4, "mass at the end of link 2", positive=True),
        "a1": Param(1.0, "m", 0.0, 100.0, "length of link 1", positive=True),
        "a2": Param(1.0, "m", 0.0, 100.0, "length of link 2", positive=True),
        "g": Param(9.81, "m/s^2", 0.0, 100.0, "gravitational acceleration"),
        "b1": Param(0.0, "N m s", 0.0, 1e4, "viscous friction of joint 1"),
        "b2": Param(0.0, "N m s", 0.0, 1e4, "viscous friction of joint 2"),
    },
    vector_field=vector_field,
    output=lambda s, p: jnp.stack([s[0], s[1]]),
    units={"q1": "rad", "q2": "rad", "w1": "rad/s", "w2": "rad/s", "y": "rad", "u": "N m",
           "t": "s"},
    defaults={
        "nominal": {"kind": "sine", "amplitude": [0.5, 0.8], "omega": [1.0, 1.5],
                    "phase": [0.0, 0.0], "offset": [0.3, 0.5]},
        "controller": {"Lambda": 10.0, "D": 100.0, "D_q": 3000.0,
                       "sliding_K": 20.0, "sliding_phi": 0.5},
        "simulation": {"t_end": 10.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 10.0},
    },
)
