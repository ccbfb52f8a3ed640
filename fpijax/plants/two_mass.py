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
    """σ(Δ) = ½(Δ − √(Δ² + ε²)), a smooth min(Δ, 0).

    **Arguments:**

    - `d`: the elongation Δ (m).
    - `eps`: the smoothing width ε (m), > 0.

    **Returns:**

    σ(Δ) (m): ≈ Δ for Δ ≪ −ε, ≈ 0 for Δ ≫ ε.
    """
    return 0.5 * (d - jnp.sqrt(d * d + eps * eps))


def spring1_force(d, p):
    """The pulling force of the asymmetric spring 1, F1(Δ) = k1·Δ + (kc − k1)·σ(Δ) − k6·σ(Δ)⁶.

    **Arguments:**

    - `d`: the elongation Δ1 (m).
    - `p`: the parameters (``k1``, ``kc``, ``k6``, ``eps``).

    **Returns:**

    F1 (N).
    """
    sig = smooth_min0(d, p.eps)
    return p.k1 * d + (p.kc - p.k1) * sig - p.k6 * sig**6


def elongations(s, p):
    """The springs' elongations.

    **Arguments:**

    - `s`: the state (q1, q2, v1, v2) (m, m/s).
    - `p`: the parameters (``l1``, ``l2``).

    **Returns:**

    (Δ1, Δ2) = (q1 − q2 − l1, q2 − l2) (m).
    """
    return s[0] - s[1] - p.l1, s[1] - p.l2


def vector_field(s, force, p):
    """The plant's vector field.

    **Arguments:**

    - `s`: the state (q1, q2, v1, v2) (m, m/s).
    - `force`: the held control force Q on m1 (N).
    - `p`: the parameters (``two_mass``'s keys).

    **Returns:**

    ds/dt = (v1, v2, v1', v2') (m/s, m/s²).
    """
    v1, v2 = s[2], s[3]
    d1, d2 = elongations(s, p)
    # Computed once per RK4 stage: both accelerations read it (see docs/notes/perf.md, _once.py).
    f1 = computed_once(spring1_force(d1, p) + p.b1 * (v1 - v2))
    return (v1, v2, (force - f1) / p.m1, (f1 - p.k2 * d2 - p.b2 * v2) / p.m2)


def output(s, p):
    """y = q2 (m), the position of mass 2."""
    return s[1]


def equilibrium_elongation(target_force, p, iterations: int = 60):
    """Spring 1's elongation at which it pulls with a given force (docs/method.md).

    Newton's method from target_force/k1: F1 is strictly increasing, so it converges; a
    fixed count keeps it jit- and vmap-friendly (it reaches rounding level within a handful
    of iterations).

    **Arguments:**

    - `target_force`: the force F1 must reach (N).
    - `p`: the parameters (spring 1's ``k1``, ``kc``, ``k6``, ``eps``).
    - `iterations`: the number of Newton steps (static).

    **Returns:**

    Δ1* (m) with F1(Δ1*) = target_force.
    """
    import jax

    f = lambda d: spring1_force(d, p) - target_force  # noqa: E731
    df = jax.grad(f)
    d, _ = jax.lax.scan(lambda d, _: (d - f(d) / df(d), None), target_force / p.k1, None,
                        length=iterations)
    return d


def initial_state(nominal, p):
    """The initial state on the nominal, at rest between the springs.

    **Arguments:**

    - `nominal`: (y_N, y_N', …) at t = 0 (m, m/s, …).
    - `p`: the exact plant's parameters.

    **Returns:**

    (q1, q2, v1, v2) with q2 = y_N(0), v1 = v2 = y_N'(0) and q1 = q2 + l1 + Δ1*, where
    spring 1's force balances spring 2's: F1(Δ1*) = k2·(q2 − l2).
    """
    q2, v = nominal[0], nominal[1]
    d1 = equilibrium_elongation(p.k2 * (q2 - p.l2), p)
    return (q2 + p.l1 + d1, q2, v, v)


# ---------------------------------------------------------------------------------------
# Closed forms.
# ---------------------------------------------------------------------------------------


def spring1_derivatives(d, p):
    """Spring 1's force and its first two derivatives in the elongation, with one √.

    **Arguments:**

    - `d`: the elongation Δ1 (m).
    - `p`: the parameters (``k1``, ``kc``, ``k6``, ``eps``).

    **Returns:**

    (F1, F1', F1'') at Δ1 (N, N/m, N/m²).
    """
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
    """The closed form of the output chain (``ClosedForm.output_chain``).

    **Arguments:**

    - `s`: the state (q1, q2, v1, v2) (m, m/s).
    - `force`: the held control force Q (N).
    - `p`: the parameters.

    **Returns:**

    (y0, y1, y2, y3): q2 and its first three time derivatives under the held force (m, m/s,
    m/s², m/s³). y3 depends on the force only through friction: ∂y3/∂Q = b1/(m1·m2).
    """
    q1, q2, v1, v2 = s
    d1, d2, w = q1 - q2 - p.l1, q2 - p.l2, v1 - v2
    f, df, _ = spring1_derivatives(d1, p)
    a1 = (force - f - p.b1 * w) / p.m1
    a2 = (f + p.b1 * w - p.k2 * d2 - p.b2 * v2) / p.m2
    y3 = (df * w + p.b1 * (a1 - a2) - p.k2 * v2 - p.b2 * a2) / p.m2
    return (q2, v2, a2, y3)


def output_fourth(s, force, p):
    """The closed form of y^(r) (``ClosedForm.output_top``).

    **Arguments:**

    - `s`: the state (q1, q2, v1, v2) (m, m/s).
    - `force`: the held control force Q (N).
    - `p`: the parameters.

    **Returns:**

    y4 = q2'''' under the held force (m/s⁴).
    """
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
    """The closed form of the frictionless model's force need (``ClosedForm.force_need``).

    docs/method.md: Q̂ = F1 + m1·( q2'' + (m2·r − F1''·Δ1'² + k2·q2'') / F1' ), q2'' = (F1 − F2)/m2.

    **Arguments:**

    - `s`: the measured state (q1, q2, v1, v2) (m, m/s).
    - `model`: the model's parameters (its friction, plant-only, is not read).

    **Returns:**

    (a, b) with Q̂(s, r) = a + b·r (N, N s⁴/m).
    """
    q1, q2, v1, v2 = s
    d1, d2, w = q1 - q2 - model.l1, q2 - model.l2, v1 - v2
    f, df, ddf = spring1_derivatives(d1, model)
    acc2 = (f - model.k2 * d2) / model.m2
    slope = model.m1 * model.m2 / df
    return f + model.m1 * (acc2 + (model.k2 * acc2 - ddf * w * w) / df), slope


def chain_slope(p):
    """The constant slope of y^(r−1) in the force (``ClosedForm.chain_slope``).

    **Arguments:**

    - `p`: the parameters (``b1``, ``m1``, ``m2``).

    **Returns:**

    ∂y3/∂Q = b1/(m1·m2) (1/(kg s)).
    """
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
