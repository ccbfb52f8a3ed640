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

from fpijax._fastmath import asin, atan2, component_sum

# |x| ≥ D cannot be augmented; such inputs are clipped to this fraction of D (docs/method.md).
CLIP = 1.0 - 1e-12


def safe_norm(v):
    """The Euclidean norm with a zero (not NaN) gradient at v = 0.

    **Arguments:**

    - `v`: an array of shape (..., m).

    **Returns:**

    |v| over the last axis, shape (...).
    """
    sq = component_sum(v * v)  # term by term: no reduction kernel (fpijax/_fastmath.py)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def augment(x, D):
    """The augmentation A(x) = [x, √(D² − |x|²)], a vector of norm D.

    Where |x| ≥ D, x is first clipped to CLIP·D in norm.

    **Arguments:**

    - `x`: the signal, shape (..., m) (unit of D).
    - `D`: the augmentation norm, > 0.

    **Returns:**

    (A(x), overflowed): shape (..., m + 1), and whether x was clipped, shape (...).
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
    """The angle between two vectors of equal norm, 2·atan2(|u − w|, |u + w|).

    Accurate for tiny angles, where arccos of the dot product loses all digits.

    **Arguments:**

    - `u`, `w`: arrays of shape (..., k) and equal norm.

    **Returns:**

    The angle (rad) in [0, π], shape (...).
    """
    return 2.0 * atan2(safe_norm(u - w), safe_norm(u + w))


def angle_metric(a, b, D):
    """The metric ∠_D(a, b): the angle between the augmentations of a and b.

    **Arguments:**

    - `a`, `b`: signals of shape (..., m) (unit of D).
    - `D`: the augmentation norm, > 0.

    **Returns:**

    (angle, overflowed): ∠_D(a, b) (rad), shape (...), and whether either input was
    clipped at D.
    """
    ua, oa = augment(a, D)
    ub, ob = augment(b, D)
    return angle_between(ua, ub), oa | ob


def angle_coordinate(x, D):
    """The angle coordinate of a scalar signal, θ(x) = arcsin(x/D), after the clip.

    **Arguments:**

    - `x`: a scalar signal (or an array of them) (unit of D).
    - `D`: the augmentation norm, > 0.

    **Returns:**

    (θ, overflowed): θ (rad) in [−π/2, π/2], and whether |x| ≥ D was clipped to CLIP·D.
    """
    overflowed = jnp.abs(x) >= D
    x = jnp.where(overflowed, jnp.sign(x) * CLIP * D, x)
    return asin(x / D), overflowed


def significance(a, b, D):
    """σ = ∠_D(a, b), the significance metric of a cycle (docs/method.md).

    For scalars |θ(a) − θ(b)|, exactly the angle of the augmentations and more accurate.

    **Arguments:**

    - `a`, `b`: scalars, or vectors of shape (m,) (unit of D).
    - `D`: the augmentation norm, > 0.

    **Returns:**

    ∠_D(a, b) (rad), a scalar. Clipping is applied but not counted.
    """
    if jnp.ndim(a) == 0:
        return jnp.abs(angle_coordinate(a, D)[0] - angle_coordinate(b, D)[0])
    return angle_metric(a, b, D)[0]
