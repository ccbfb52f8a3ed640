"""``two_mass``: the underactuated two-mass system of the paper's Figure 5 (docs/method.md).

    wall (x = 0) — spring 2 — m2 at q2 — spring 1 — m1 at q1  ← control force Q

State (q1, q2, v1, v2) in m and m/s, output y = q2, input the force Q (N) on m1. Relative
order 4 in Q for the frictionless model form; friction b1, b2 exists in the exact plant only.
The hand-derived closed forms below (one square root per spring evaluation instead of the
nested-jvp tower) are tested equal to the autodiff derivations.

Notation: Δ1 = q1 − q2 − l1, w = Δ1' = v1 − v2, Δ2 = q2 − l2; F, F', F'' are spring 1's
force and its Δ-derivatives.
"""

from __future__ import annotations

from fpijax._jnp import jnp
from fpijax._once import computed_once
from fpijax._plant import ClosedForm, Param, Plant


def smooth_min0(d, eps):
    """σ(Δ) = ½(Δ − √(Δ² + ε²)): a smooth min(Δ, 0), in m."""
    return 0.5 * (d - jnp.sqrt(d * d + eps * eps))


def spring1_force(d, p):
    """Pulling force of the asymmetric spring 1 at elongation d (N)."""
    sig = smooth_min0(d, p.eps)
    return p.k1 * d + (p.kc - p.k1) * sig - p.k6 * sig**6


def elongations(s, p):
    """(Δ1, Δ2) = (q1 − q2 − l1, q2 − l2), in m."""
    return s[0] - s[1] - p.l1, s[1] - p.l2


def vector_field(s, force, p):
    """ds/dt for s = (q1, q2, v1, v2) under the held control force ``force`` (N)."""
    v1, v2 = s[2], s[3]
    d1, d2 = elongations(s, p)
    # Computed once per RK4 stage: both accelerations read it (fpijax/_once.py).
    f1 = computed_once(spring1_force(d1, p) + p.b1 * (v1 - v2))
    return (v1, v2, (force - f1) / p.m1, (f1 - p.k2 * d2 - p.b2 * v2) / p.m2)


def output(s, p):
    return s[1]


def equilibrium_elongation(target_force, p, iterations: int = 60):
    """Δ1* with F1(Δ1*) = target_force (N), by Newton's method from target/k1 (docs/method.md).

    F1 is strictly increasing, so Newton converges; a fixed count keeps it jit- and
    vmap-friendly (it reaches rounding level within a handful of iterations).
    """
    import jax

    f = lambda d: spring1_force(d, p) - target_force  # noqa: E731
    df = jax.grad(f)
    d, _ = jax.lax.scan(lambda d, _: (d - f(d) / df(d), None), target_force / p.k1, None,
                        length=iterations)
    return d


def initial_state(nominal, p):
    """q2 = q2N(0), v1 = v2 = q2N'(0), q1 = q2 + l1 + Δ1* with F1(Δ1*) = F2(q2 − l2)."""
    q2, v = nominal[0], nominal[1]
    d1 = equilibrium_elongation(p.k2 * (q2 - p.l2), p)
    return (q2 + p.l1 + d1, q2, v, v)


# ---------------------------------------------------------------------------------------
# Closed forms.
# ---------------------------------------------------------------------------------------


def spring1_derivatives(d, p):
    """(F1, F1', F1'') at elongation d (N, N/m, N/m²)."""
    root = jnp.sqrt(d * d + p.eps * p.eps)
    sig = 0.5 * (d - root)
    dsig = 0.5 * (1.0 - d / root)
    ddsig = -0.5 * p.eps * p.eps / (root * root * root)
    soft = p.kc - p.k1
    sig4 = sig**4
    f = p.k1 * d + soft * sig - p.k6 * sig4 * sig * sig
    df = p.k1 + soft * dsig - 6.0 * p.k6 * sig4 * sig * dsig
    ddf = soft * ddsig - 6.0 * p.k6 * sig4 * (5.0 * dsig * dsig + sig * ddsig)
    return f, df, ddf


def output_chain(s, force, p):
    """(y0, y1, y2, y3): q2 and its first three time derivatives under the held force.

    y3 depends on the force only through friction: ∂y3/∂Q = b1/(m1·m2).
    """
    q1, q2, v1, v2 = s
    d1, d2, w = q1 - q2 - p.l1, q2 - p.l2, v1 - v2
    f, df, _ = spring1_derivatives(d1, p)
    a1 = (force - f - p.b1 * w) / p.m1
    a2 = (f + p.b1 * w - p.k2 * d2 - p.b2 * v2) / p.m2
    y3 = (df * w + p.b1 * (a1 - a2) - p.k2 * v2 - p.b2 * a2) / p.m2
    return (q2, v2, a2, y3)


def output_fourth(s, force, p):
    """y4 = q2'''' under the held force (m/s⁴)."""
    q1, q2, v1, v2 = s
    d1, d2, w = q1 - q2 - p.l1, q2 - p.l2, v1 - v2
    f, df, ddf = spring1_derivatives(d1, p)
    a1 = (force - f - p.b1 * w) / p.m1
    a2 = (f + p.b1 * w - p.k2 * d2 - p.b2 * v2) / p.m2
    dw = a1 - a2
    y3 = (df * w + p.b1 * dw - p.k2 * v2 - p.b2 * a2) / p.m2
    ddw = (-df * w - p.b1 * dw) / p.m1 - y3
    return (ddf * w * w + df * dw + p.b1 * ddw - p.k2 * a2 - p.b2 * y3) / p.m2


def force_need(s, model):
    """(a, b) with Q̂(s, r) = a + b·r for the frictionless model (N, N s⁴/m).

    docs/method.md: Q̂ = F1 + m1·( q2'' + (m2·r − F1''·Δ1'² + k2·q2'') / F1' ), q2'' = (F1 − F2)/m2.
    """
    q1, q2, v1, v2 = s
    d1, d2, w = q1 - q2 - model.l1, q2 - model.l2, v1 - v2
    f, df, ddf = spring1_derivatives(d1, model)
    acc2 = (f - model.k2 * d2) / model.m2
    slope = model.m1 * model.m2 / df
    return f + model.m1 * (acc2 + (model.k2 * acc2 - ddf * w * w) / df), slope


def chain_slope(p):
    """∂y3/∂Q = b1/(m1·m2) (1/(kg s))."""
    return p.b1 / (p.m1 * p.m2)


PLANT = Plant(
    name="two_mass",
    doc="the paper's underactuated two-mass system with an asymmetric spring (docs/method.md)",
    states=("q1", "q2", "v1", "v2"),
    outputs=("q2",),
    order=4,
    params={
        "m1": Param(1.0, "kg", 0.0, 1e6, "mass 1", positive=True),
        "m2": Param(1.0, "kg", 0.0, 1e6, "mass 2", positive=True),
        "k1": Param(100.0, "N/m", 0.0, 1e9, "spring 1 tension stiffness", positive=True),
        "k2": Param(100.0, "N/m", 0.0, 1e9, "spring 2 stiffness", positive=True),
        "kc": Param(100.0, "N/m", 0.0, 1e9, "spring 1 compression stiffness", positive=True),
        "k6": Param(1.0e12, "N/m^6", 0.0, 1e20, "spring 1 order-6 hardening in compression"),
        "eps": Param(1.0e-4, "m", 0.0, 1.0, "smoothing width of the min(., 0) kink",
                     positive=True),
        "l1": Param(0.1, "m", 0.0, 100.0, "spring 1 natural length"),
        "l2": Param(0.1, "m", 0.0, 100.0, "spring 2 natural length"),
        "b1": Param(0.0, "N s/m", 0.0, 1e6, "viscous friction on spring 1's elongation rate",
                    plant_only=True),
        "b2": Param(0.0, "N s/m", 0.0, 1e6, "viscous friction of mass 2 against the wall",
                    plant_only=True),
    },
    vector_field=vector_field,
    output=output,
    initial_state=initial_state,
    units={"q1": "m", "q2": "m", "v1": "m/s", "v2": "m/s", "y": "m", "u": "N", "t": "s"},
    defaults={
        "nominal": {"kind": "vdp"},
        "controller": {"Lambda": 20.0, "D": 1.0e4, "D_q": 1.0e3,
                       "sliding_K": 100.0, "sliding_phi": 0.1},
        "simulation": {"t_end": 10.0, "dt": 1.0e-3, "substeps": 4, "error_limit": 1.0},
    },
    vdp_offset=lambda p: p.l2,
    traces={"spring1_elongation": lambda s, p: elongations(s, p)[0]},
    closed_form=ClosedForm(output_chain, output_fourth, force_need, chain_slope),
)
