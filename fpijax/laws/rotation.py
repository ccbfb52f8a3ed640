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

from fpijax._jnp import jnp
from fpijax._law import Law
from fpijax._plant import Param

# Unit vectors closer than this (sin of their angle) count as parallel.
PARALLEL = 1e-13


def rotate_in_plane(u, w, alpha, z):
    """Rotate z in the plane of two unit vectors (a generalised Rodrigues formula).

        R(α)z = z + (cos α − 1)[(u·z)u + (v̂·z)v̂] + sin α [(u·z)v̂ − (v̂·z)u],
        v = w − (u·w)u,  v̂ = v/|v|.

    R(φ) maps u onto w when φ = ∠(u, w). Where u ∥ w the plane is undefined and R is the
    identity (see PARALLEL).

    **Arguments:**

    - `u`, `w`: unit vectors of shape (..., m) spanning the plane; the rotation goes from u
        toward w.
    - `alpha`: the angle α (rad), shape (...).
    - `z`: the vector to rotate, shape (..., m).

    **Returns:**

    R(α)·z, shape (..., m).
    """
    from fpijax._fastmath import component_sum, sincos  # JAX-importing: on first trace

    def dot(a, b):  # term by term: no reduction kernel (fpijax/_fastmath.py)
        return component_sum(a * b, keepdims=True)

    # Gram–Schmidt twice: after one pass, rounding leaves a component along u of relative
    # size 1e-16/|v|, which for nearly parallel u, w would make R visibly non-orthogonal.
    v = w - dot(u, w) * u
    v = v - dot(u, v) * u
    vv = dot(v, v)
    # |v| = sin∠(u, w). Below 1e-13 it is rounding noise of u ∥ w, with no plane to rotate
    # in: R is the identity there (an angle error of at most 1e-13 rad).
    defined = vv > PARALLEL**2
    v_hat = jnp.where(defined, v / jnp.sqrt(jnp.where(defined, vv, 1.0)), 0.0)
    uz = dot(u, z)
    vz = dot(v_hat, z)
    # Vectorised sine and cosine (XLA's are scalar calls); α ∈ [0, π] here.
    sin_a, cos_a = sincos(jnp.asarray(alpha)[..., None])
    rotated = z + (cos_a - 1.0) * (uz * u + vz * v_hat) + sin_a * (uz * v_hat - vz * u)
    return jnp.where(defined, rotated, z)


def deform(r_real_prev, r_des, r_def_prev, lam, D):
    """One rotational deformation, the general form for signals of any length m.

    **Arguments:**

    - `r_real_prev`: r_real,n−1, shape (..., m) (unit of y^(r)).
    - `r_des`: r_des,n, shape (..., m).
    - `r_def_prev`: r_def,n−1, shape (..., m).
    - `lam`: the fraction λ of the full angle, in [0, 1].
    - `D`: the augmentation norm (unit of y^(r)).

    **Returns:**

    (r_def, full_angle, overflowed): r_def,n (shape (..., m)), the full angle
    ∠_D(r_real_prev, r_des) in rad before λ, and whether any input was clipped at D.
    """
    from fpijax._metrics import angle_between, augment  # JAX-importing: on first trace

    a, oa = augment(r_real_prev, D)
    b, ob = augment(r_des, D)
    c, oc = augment(r_def_prev, D)
    u, w = a / D, b / D
    full = angle_between(u, w)
    rotated = rotate_in_plane(u, w, lam * full, c)
    return rotated[..., :-1], full, oa | ob | oc


def deform_scalar(theta_real_prev, theta_des, theta_def_prev, lam, D):
    """One rotational deformation for m = 1, in angle coordinates θ(x) = arcsin(x/D).

    r_def,n = D·sin(θ(r_def,n−1) + λ·(θ(r_des,n) − θ(r_real,n−1))). Each θ lies in
    [−π/2, π/2] and λ in [0, 1], so the angle stays within ±3π/2, the range of
    :func:`fpijax._fastmath.sin`.

    **Arguments:**

    - `theta_real_prev`, `theta_des`, `theta_def_prev`: θ(r_real,n−1), θ(r_des,n),
        θ(r_def,n−1) (rad, scalars).
    - `lam`: the fraction λ of the full angle, in [0, 1].
    - `D`: the augmentation norm (unit of y^(r)).

    **Returns:**

    r_def,n (unit of y^(r)).
    """
    from fpijax._fastmath import sin

    return D * sin(theta_def_prev + lam * (theta_des - theta_real_prev))


class RotationState(NamedTuple):
    """For m = 1 the angle coordinates θ(r_real,n−1), θ(r_def,n−1) and whether either was
    clipped; for m > 1 the signals r_real,n−1 and r_def,n−1 themselves (clipped on use).
    r_real,−1 = r_def,−1 = 0."""

    real: jnp.ndarray
    deformed: jnp.ndarray
    clipped: jnp.ndarray


def init(zero) -> RotationState:
    """The state before cycle 0: r_real,−1 = r_def,−1 = 0, nothing clipped (``Law.init``)."""
    return RotationState(zero, zero, jnp.zeros((), bool))


def update(state: RotationState, r_des, p, n, tau):
    """The rotation's deformation (``Law.update``).

    **Arguments:**

    - `state`: the :class:`RotationState` after the last cycle's :func:`observe`.
    - `r_des`: r_des,n, a scalar or shape (m,) (unit of y^(r)).
    - `p`: ``p.lam`` (λ) and ``p.D`` (unit of y^(r)).
    - `n`, `tau`: the cycle index and the control cycle (unused).

    **Returns:**

    (r_def, phi, overflow): r_def,n (the shape of r_des), φ (rad, signed for m = 1,
    unsigned for m > 1, before λ) and whether an input was clipped at D.
    """
    from fpijax._metrics import angle_coordinate

    if jnp.ndim(r_des) == 0:
        theta_des, des_clipped = angle_coordinate(r_des, p.D)
        r_def = deform_scalar(state.real, theta_des, state.deformed, p.lam, p.D)
        return r_def, theta_des - state.real, des_clipped | state.clipped
    return deform(state.real, r_des, state.deformed, p.lam, p.D)


def observe(state: RotationState, r_real, r_def, p) -> RotationState:
    """The state for the next cycle (``Law.observe``).

    **Arguments:**

    - `state`: the current :class:`RotationState`.
    - `r_real`, `r_def`: the cycle's realized and used deformed responses (unit of y^(r)).
    - `p`: ``p.D``.

    **Returns:**

    A :class:`RotationState`: for m = 1 the angle coordinates of both (rad) and whether
    either was clipped; for m > 1 the signals themselves.
    """
    from fpijax._metrics import angle_coordinate

    if jnp.ndim(r_real) == 0:
        # sigma_d reads σ_d from these two: they must stay the metric's angle coordinates,
        # angle_coordinate(·, D).
        theta_real, real_clipped = angle_coordinate(r_real, p.D)
        theta_def, def_clipped = angle_coordinate(r_def, p.D)
        return RotationState(theta_real, theta_def, real_clipped | def_clipped)
    return RotationState(r_real, r_def, state.clipped)


def sigma_d(state: RotationState, r_real, r_def, p):
    """σ_d = ∠_D(r_real, r_def) from the state (``Law.sigma_d``).

    For m = 1 the state after :func:`observe` holds exactly the metric's angle coordinates
    θ(r_real,n), θ(r_def,n) (the same clip, the same arcsin), so σ_d is their difference:
    one copy of each arcsin polynomial in the compiled cycle instead of two (XLA does not
    merge them; see docs/notes/perf.md, laws/rotation.py).

    **Arguments:**

    - `state`: the :class:`RotationState` after :func:`observe`.
    - `r_real`, `r_def`: the cycle's realized and deformed responses (unit of y^(r)).
    - `p`: ``p.D``.

    **Returns:**

    σ_d (rad), a scalar.
    """
    if jnp.ndim(r_real) == 0:
        return jnp.abs(state.real - state.deformed)
    from fpijax._metrics import significance

    return significance(r_real, r_def, p.D)


LAW = Law(
    name="rotation",
    doc="the paper's rotational adaptive deformation of the augmented response",
    init=init,
    update=update,
    observe=observe,
    params={"lam": Param(0.5, "", 0.0, 1.0, "fraction λ of the full rotation angle")},
    uses=("D",),
    sigma_d=sigma_d,
)
