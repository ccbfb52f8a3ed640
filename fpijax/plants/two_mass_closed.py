"""Hand-derived closed forms of the derivative chains and the model inverse, for speed.

They compute exactly what :mod:`fpijax._lie` and :func:`fpijax._force_need.
force_need_autodiff` derive by autodiff from :func:`fpijax.plants.two_mass.vector_field` (the tests
hold them equal to rounding), but with one square root per spring evaluation instead of the
nested-jvp tower.

Notation: Δ1 = q1 − q2 − l1, w = Δ1' = v1 − v2, Δ2 = q2 − l2; F, F', F'' are spring 1's force
and its Δ-derivatives.
"""

from __future__ import annotations

import jax.numpy as jnp

from fpijax.plants.two_mass import PlantParams


def spring1_derivatives(d, p: PlantParams):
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


def output_chain(s, force, p: PlantParams):
    """(y0, y1, y2, y3), a tuple: q2 and its first three time derivatives under the held force.

    y3 depends on the force only through friction: ∂y3/∂Q = b1/(m1·m2).
    """
    q1, q2, v1, v2 = s[0], s[1], s[2], s[3]
    d1, d2, w = q1 - q2 - p.l1, q2 - p.l2, v1 - v2
    f, df, _ = spring1_derivatives(d1, p)
    a1 = (force - f - p.b1 * w) / p.m1
    a2 = (f + p.b1 * w - p.k2 * d2 - p.b2 * v2) / p.m2
    y3 = (df * w + p.b1 * (a1 - a2) - p.k2 * v2 - p.b2 * a2) / p.m2
    return (q2, v2, a2, y3)


def output_fourth(s, force, p: PlantParams):
    """y4 = q2'''' under the held force (m/s⁴)."""
    q1, q2, v1, v2 = s[0], s[1], s[2], s[3]
    d1, d2, w = q1 - q2 - p.l1, q2 - p.l2, v1 - v2
    f, df, ddf = spring1_derivatives(d1, p)
    a1 = (force - f - p.b1 * w) / p.m1
    a2 = (f + p.b1 * w - p.k2 * d2 - p.b2 * v2) / p.m2
    dw = a1 - a2
    y3 = (df * w + p.b1 * dw - p.k2 * v2 - p.b2 * a2) / p.m2
    ddw = (-df * w - p.b1 * dw) / p.m1 - y3
    return (ddf * w * w + df * dw + p.b1 * ddw - p.k2 * a2 - p.b2 * y3) / p.m2


def force_need_affine(s, model: PlantParams):
    """(A, B) with Q̂(s, r) = A + B·r for the frictionless model (N, N s⁴/m).

    SPEC §3: Q̂ = F1 + m1·( q2'' + (m2·r − F1''·Δ1'² + k2·q2'') / F1' ), q2'' = (F1 − F2)/m2.
    """
    q1, q2, v1, v2 = s[0], s[1], s[2], s[3]
    d1, d2, w = q1 - q2 - model.l1, q2 - model.l2, v1 - v2
    f, df, ddf = spring1_derivatives(d1, model)
    acc2 = (f - model.k2 * d2) / model.m2
    slope = model.m1 * model.m2 / df
    return f + model.m1 * (acc2 + (model.k2 * acc2 - ddf * w * w) / df), slope


def nominal_chain(z, p):
    """(x, x', x'', x''', x''''): the van der Pol state z = (x, v) and its Lie derivatives."""
    x, v = z[0], z[1]
    gap = x * x - p.a * p.a
    acc = -(p.mu * gap * v + p.k * x) / p.m
    jerk = -(p.mu * (2.0 * x * v * v + gap * acc) + p.k * v) / p.m
    snap = -(p.mu * (2.0 * v**3 + 6.0 * x * v * acc + gap * jerk) + p.k * acc) / p.m
    return (x, v, acc, jerk, snap)
