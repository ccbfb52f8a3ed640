"""Rotational adaptive deformation and the angle metric (SPEC §3 step 4, §4).

Signals of any length n are *augmented* to n + 1 components of common norm D,

    A(x) = [x, √(D² − |x|²)],

so that any two of them differ by a rotation. The rotation acts in the plane spanned by the
two augmented vectors (a generalised Rodrigues formula); every other direction is left alone.
The full angle of that rotation is the metric ∠_D of SPEC §4.

All functions are NaN-free, gradients included, where the two vectors coincide (the
double-``where`` pattern guards each √ and each division).
"""

from __future__ import annotations

import jax.numpy as jnp

from fpijax._fastmath import asin, sin

# |x| ≥ D cannot be augmented; such inputs are clipped to this fraction of D (SPEC §3).
CLIP = 1.0 - 1e-12
# Unit vectors closer than this (sin of their angle) count as parallel.
PARALLEL = 1e-13


def _safe_norm(v):
    """|v| with a zero (not NaN) gradient at v = 0."""
    sq = jnp.sum(v * v, axis=-1)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def augment(x, D):
    """A(x) = [x, √(D² − |x|²)] for x of shape (..., n); returns (A(x), overflowed).

    Where |x| ≥ D, x is first clipped to CLIP·D in norm and ``overflowed`` is True.
    """
    x = jnp.asarray(x)
    norm = _safe_norm(x)
    overflowed = norm >= D
    scale = jnp.where(overflowed, CLIP * D / jnp.where(overflowed, norm, 1.0), 1.0)
    x = x * scale[..., None]
    # D² − |x|² > 0 after clipping; written as (D − |x|)(D + |x|) to keep digits near |x| ≈ D.
    n = norm * scale
    rest = jnp.sqrt((D - n) * (D + n))
    return jnp.concatenate([x, rest[..., None]], axis=-1), overflowed


def angle_between(u, w):
    """Angle (rad) between vectors u and w of equal norm: 2·atan2(|u − w|, |u + w|).

    Accurate for tiny angles, where arccos of the dot product loses all digits.
    """
    return 2.0 * jnp.arctan2(_safe_norm(u - w), _safe_norm(u + w))


def angle_metric(a, b, D):
    """∠_D(a, b) (rad) between the augmentations of a and b, shape (..., n) each.

    Returns (angle, overflowed) where ``overflowed`` says whether either input was clipped.
    """
    ua, oa = augment(a, D)
    ub, ob = augment(b, D)
    return angle_between(ua, ub), oa | ob


def rotate_in_plane(u, w, alpha, z):
    """R(α)·z: rotate z by α (rad) in the plane of unit vectors u and w, from u toward w.

        R(α)z = z + (cos α − 1)[(u·z)u + (v̂·z)v̂] + sin α [(u·z)v̂ − (v̂·z)u],
        v = w − (u·w)u,  v̂ = v/|v|.

    R(φ) maps u onto w when φ = ∠(u, w). Where u ∥ w the plane is undefined and R is the
    identity (see PARALLEL). Shapes: u, w, z (..., m); alpha (...).
    """
    # Gram–Schmidt twice: after one pass, rounding leaves a component along u of relative
    # size 1e-16/|v|, which for nearly parallel u, w would make R visibly non-orthogonal.
    v = w - jnp.sum(u * w, axis=-1, keepdims=True) * u
    v = v - jnp.sum(u * v, axis=-1, keepdims=True) * u
    vv = jnp.sum(v * v, axis=-1, keepdims=True)
    # |v| = sin∠(u, w). Below 1e-13 it is rounding noise of u ∥ w, with no plane to rotate
    # in: R is the identity there (an angle error of at most 1e-13 rad).
    defined = vv > PARALLEL**2
    v_hat = jnp.where(defined, v / jnp.sqrt(jnp.where(defined, vv, 1.0)), 0.0)
    uz = jnp.sum(u * z, axis=-1, keepdims=True)
    vz = jnp.sum(v_hat * z, axis=-1, keepdims=True)
    alpha = jnp.asarray(alpha)[..., None]
    rotated = (
        z + (jnp.cos(alpha) - 1.0) * (uz * u + vz * v_hat) + jnp.sin(alpha) * (uz * v_hat - vz * u)
    )
    return jnp.where(defined, rotated, z)


def deform(r_real_prev, r_des, r_def_prev, lam, D):
    """One rotational adaptive deformation (SPEC §3 step 4), for signals of shape (..., n).

    Rotates A(r_real_prev) toward A(r_des) by λ times their full angle, applies the same
    rotation to A(r_def_prev), and keeps the physical components.

    Returns (r_def, full_angle, overflowed): the new deformed input, the full angle
    ∠_D(r_real_prev, r_des) in rad (before λ), and whether any input was clipped.
    """
    a, oa = augment(r_real_prev, D)
    b, ob = augment(r_des, D)
    c, oc = augment(r_def_prev, D)
    u, w = a / D, b / D
    full = angle_between(u, w)
    rotated = rotate_in_plane(u, w, lam * full, c)
    return rotated[..., :-1], full, oa | ob | oc


# ---------------------------------------------------------------------------------------
# Scalar signals (the paper's plant): the same operations in angle coordinates.
#
# For a scalar x, A(x)/D = (sin θ, cos θ) with θ(x) = arcsin(x/D). The rotation of
# :func:`deform` then adds λ(θ(r_des) − θ(r_real,n−1)) to θ(r_def,n−1), and ∠_D(a, b) is
# |θ(a) − θ(b)| exactly. The tests hold these equal to the general functions above. For tiny
# angles |θ(a) − θ(b)| is also the more accurate form: the augmented component near 1 carries
# 1e-16 absolute rounding, θ itself only 1e-16 relative.
# ---------------------------------------------------------------------------------------


def angle_coordinate(x, D):
    """θ(x) = arcsin(x/D) (rad) of a scalar signal, after the clip; returns (θ, overflowed)."""
    overflowed = jnp.abs(x) >= D
    x = jnp.where(overflowed, jnp.sign(x) * CLIP * D, x)
    return asin(x / D), overflowed


def deform_scalar(theta_real_prev, theta_des, theta_def_prev, lam, D):
    """r_def,n = D·sin(θ(r_def,n−1) + λ·(θ(r_des,n) − θ(r_real,n−1))) (SPEC §3 step 4).

    Each θ lies in [−π/2, π/2] and λ in [0, 1], so the angle stays within ±3π/2, the range
    of :func:`fpijax._fastmath.sin`.
    """
    return D * sin(theta_def_prev + lam * (theta_des - theta_real_prev))
