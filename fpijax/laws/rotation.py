"""``rotation``: the rotational adaptive deformation of the paper (docs/method.md).

Rotate the augmented previous realized response A(r_real,n−1) toward A(r_des,n), in the
plane the two span, by λ times their angle; apply the same rotation to A(r_def,n−1) and keep
its physical components: that is r_def,n. The rotation is a generalised Rodrigues formula
(:func:`rotate_in_plane`), for signals of any length m.

For scalar signals (m = 1) the same operation is, in angle coordinates θ(x) = arcsin(x/D),

    r_def,n = D·sin(θ(r_def,n−1) + λ·(θ(r_des,n) − θ(r_real,n−1))),

the fast path of the hot loop; the tests hold it equal to the general form. φ is the signed
angle θ(r_des,n) − θ(r_real,n−1) for m = 1 and the unsigned ∠(A(r_real,n−1), A(r_des,n))
for m > 1, both before λ.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from fpijax._fastmath import sin
from fpijax._law import AdaptiveLaw
from fpijax._metrics import angle_between, angle_coordinate, augment

# Unit vectors closer than this (sin of their angle) count as parallel.
PARALLEL = 1e-13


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
    """One rotational deformation for signals of shape (..., m).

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


def deform_scalar(theta_real_prev, theta_des, theta_def_prev, lam, D):
    """r_def,n = D·sin(θ(r_def,n−1) + λ·(θ(r_des,n) − θ(r_real,n−1))).

    Each θ lies in [−π/2, π/2] and λ in [0, 1], so the angle stays within ±3π/2, the range
    of :func:`fpijax._fastmath.sin`.
    """
    return D * sin(theta_def_prev + lam * (theta_des - theta_real_prev))


class RotationState(NamedTuple):
    """For m = 1 the angle coordinates θ(r_real,n−1), θ(r_def,n−1) and whether either was
    clipped; for m > 1 the signals r_real,n−1 and r_def,n−1 themselves (clipped on use).
    r_real,−1 = r_def,−1 = 0."""

    real: jnp.ndarray
    deformed: jnp.ndarray
    clipped: jnp.ndarray


def init(zero) -> RotationState:
    return RotationState(zero, zero, jnp.zeros((), bool))


def update(state: RotationState, r_des, ctrl):
    if jnp.ndim(r_des) == 0:
        theta_des, des_clipped = angle_coordinate(r_des, ctrl.D)
        r_def = deform_scalar(state.real, theta_des, state.deformed, ctrl.lam, ctrl.D)
        return r_def, theta_des - state.real, des_clipped | state.clipped
    return deform(state.real, r_des, state.deformed, ctrl.lam, ctrl.D)


def observe(state: RotationState, r_real, r_def, ctrl) -> RotationState:
    if jnp.ndim(r_real) == 0:
        # The cycle's σ_d is read from these two (fpijax._cycle): they must stay the metric's
        # angle coordinates, angle_coordinate(·, D).
        theta_real, real_clipped = angle_coordinate(r_real, ctrl.D)
        theta_def, def_clipped = angle_coordinate(r_def, ctrl.D)
        return RotationState(theta_real, theta_def, real_clipped | def_clipped)
    return RotationState(r_real, r_def, state.clipped)


ROTATION = AdaptiveLaw("rotation", init, update, observe)
