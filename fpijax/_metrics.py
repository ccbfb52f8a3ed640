"""Augmentation and the angle metric ∠_D (docs/method.md): independent of the adaptive law.

Signals of any length m are *augmented* to m + 1 components of common norm D,

    A(x) = [x, √(D² − |x|²)],

so that any two of them differ by a rotation, whose angle is ∠_D. For scalar signals,
A(x)/D = (sin θ, cos θ) with θ(x) = arcsin(x/D), and ∠_D(a, b) = |θ(a) − θ(b)| exactly; this
is also the more accurate form for tiny angles (the augmented component near 1 carries 1e-16
absolute rounding, θ only 1e-16 relative). All functions are NaN-free, gradients included,
where the two vectors coincide (the double-``where`` pattern guards each √ and division).
"""

from __future__ import annotations

import jax.numpy as jnp

from fpijax._fastmath import asin

# |x| ≥ D cannot be augmented; such inputs are clipped to this fraction of D (docs/method.md).
CLIP = 1.0 - 1e-12


def safe_norm(v):
    """|v| over the last axis, with a zero (not NaN) gradient at v = 0."""
    sq = jnp.sum(v * v, axis=-1)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def augment(x, D):
    """A(x) = [x, √(D² − |x|²)] for x of shape (..., m); returns (A(x), overflowed).

    Where |x| ≥ D, x is first clipped to CLIP·D in norm and ``overflowed`` is True.
    """
    x = jnp.asarray(x)
    norm = safe_norm(x)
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
    return 2.0 * jnp.arctan2(safe_norm(u - w), safe_norm(u + w))


def angle_metric(a, b, D):
    """∠_D(a, b) (rad) between the augmentations of a and b, shape (..., m) each.

    Returns (angle, overflowed) where ``overflowed`` says whether either input was clipped.
    """
    ua, oa = augment(a, D)
    ub, ob = augment(b, D)
    return angle_between(ua, ub), oa | ob


def angle_coordinate(x, D):
    """θ(x) = arcsin(x/D) (rad) of a scalar signal, after the clip; returns (θ, overflowed)."""
    overflowed = jnp.abs(x) >= D
    x = jnp.where(overflowed, jnp.sign(x) * CLIP * D, x)
    return asin(x / D), overflowed


def significance(a, b, D):
    """∠_D(a, b) (rad) for scalar signals or vectors of shape (m,). Clipping is not counted."""
    if jnp.ndim(a) == 0:
        return jnp.abs(angle_coordinate(a, D)[0] - angle_coordinate(b, D)[0])
    return angle_metric(a, b, D)[0]
