"""The rotational deformation and the angle metric: orthogonality, mapping, metric axioms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from fpijax._metrics import angle_metric, augment
from fpijax.laws.rotation import deform, rotate_in_plane

D = 10.0
settings.register_profile("fpijax", max_examples=60, deadline=None)
settings.load_profile("fpijax")


def vectors(n):
    """Physical signals of length n strictly inside the ball of radius D."""
    return st.lists(
        st.floats(-D / (2 * np.sqrt(n)), D / (2 * np.sqrt(n)), allow_nan=False),
        min_size=n,
        max_size=n,
    ).map(np.array)


pairs = st.integers(1, 5).flatmap(lambda n: st.tuples(vectors(n), vectors(n)))
triples = st.integers(1, 5).flatmap(lambda n: st.tuples(vectors(n), vectors(n), vectors(n)))


def rotation_matrix(u, w, alpha):
    eye = jnp.eye(u.shape[-1])
    return jax.vmap(lambda z: rotate_in_plane(u, w, alpha, z))(eye).T


@given(pairs, st.floats(-3.0, 3.0))
def test_rotation_is_orthogonal_with_unit_determinant(ab, alpha):
    a, b = ab
    u, w = augment(a, D)[0] / D, augment(b, D)[0] / D
    R = np.asarray(rotation_matrix(u, w, alpha))
    np.testing.assert_allclose(R.T @ R, np.eye(R.shape[0]), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


@given(pairs)
def test_full_angle_maps_a_onto_b_and_zero_angle_is_identity(ab):
    a, b = ab
    A, B = augment(a, D)[0], augment(b, D)[0]
    phi, _ = angle_metric(a, b, D)
    mapped = rotate_in_plane(A / D, B / D, phi, A)
    np.testing.assert_allclose(mapped, B, atol=1e-11 * D)
    R0 = rotation_matrix(A / D, B / D, 0.0)
    np.testing.assert_allclose(R0, np.eye(A.shape[0]), atol=1e-15)


@given(pairs)
@example((np.array([1.0, 0.0]), np.array([1.0, 6.103515625e-05])))  # found by Hypothesis
def test_rotation_preserves_the_orthogonal_complement(ab):
    """Directions orthogonal to the plane of u and w are left alone."""
    a, b = ab
    u, w = augment(a, D)[0] / D, augment(b, D)[0] / D
    n = u.shape[0]
    # The plane of u and w is defined only to rounding/sin∠(u, w): test where it is defined,
    # to that accuracy (z's own orthogonality, from QR, has the same bound). Hypothesis found
    # 1.06e-12 at ∠ = 6.1e-5 rad, 0.3 ulp/∠; the bound allows 4 ulp/∠.
    angle = float(angle_metric(a, b, D)[0])
    assume(n >= 3 and angle > 1e-6)
    basis = np.linalg.qr(np.stack([u, w] + [np.eye(n)[i] for i in range(n)], axis=1))[0]
    z = basis[:, 2]  # orthogonal to u and w
    atol = 1e-12 + 4 * np.finfo(float).eps / angle
    np.testing.assert_allclose(rotate_in_plane(u, w, 0.7, z), z, atol=atol)


@given(triples)
def test_angle_metric_axioms(abc):
    a, b, c = abc
    dab = float(angle_metric(a, b, D)[0])
    dba = float(angle_metric(b, a, D)[0])
    dbc = float(angle_metric(b, c, D)[0])
    dac = float(angle_metric(a, c, D)[0])
    assert dab >= 0.0
    assert float(angle_metric(a, a, D)[0]) == 0.0
    if np.linalg.norm(a - b) > 1e-9:
        assert dab > 0.0
    assert dab == dba
    assert dac <= dab + dbc + 1e-12


@given(
    st.floats(-0.9 * D, 0.9 * D),
    st.floats(-0.9 * D, 0.9 * D),
    st.floats(-0.9 * D, 0.9 * D),
    st.floats(0.0, 1.0),
)
def test_scalar_deformation_reduces_to_angle_update(a, b, c, lam):
    """For scalars, r_def = D·sin(θ(c) + λ(θ(b) − θ(a))) with θ(x) = arcsin(x/D) (SPEC §3)."""
    r, full, over = deform(jnp.array([a]), jnp.array([b]), jnp.array([c]), lam, D)
    th = lambda x: np.arcsin(x / D)  # noqa: E731
    np.testing.assert_allclose(
        float(r[0]), D * np.sin(th(c) + lam * (th(b) - th(a))), atol=1e-11 * D
    )
    np.testing.assert_allclose(float(full), abs(th(b) - th(a)), atol=1e-13)
    assert not bool(over)


def test_tiny_angles_keep_their_digits():
    """atan2 form: a 1e-12 relative difference gives the right angle, where arccos gives 0."""
    a, b = jnp.array([3.0]), jnp.array([3.0 + 1e-9])
    expected = np.arcsin((3.0 + 1e-9) / D) - np.arcsin(3.0 / D)
    np.testing.assert_allclose(float(angle_metric(a, b, D)[0]), expected, rtol=1e-6)


def test_coincident_vectors_are_nan_free_with_gradients():
    x = jnp.array([1.0, -2.0, 0.5])

    def through_deform(v):
        r, full, _ = deform(v, v, v * 0.5, 0.5, D)
        return jnp.sum(r) + full

    val, grad = jax.value_and_grad(through_deform)(x)
    assert np.isfinite(float(val)) and np.all(np.isfinite(grad))
    np.testing.assert_allclose(deform(x, x, x * 0.5, 0.5, D)[0], x * 0.5, atol=1e-14)
    g = jax.grad(lambda v: angle_metric(v, v, D)[0])(x)
    assert np.all(np.isfinite(g))
    g0 = jax.grad(lambda v: angle_metric(v, jnp.zeros(3), D)[0])(jnp.zeros(3))
    assert np.all(np.isfinite(g0))


def test_overflow_is_clipped_and_counted():
    big = jnp.array([3.0 * D, 4.0 * D])
    A, over = augment(big, D)
    assert bool(over)
    np.testing.assert_allclose(float(jnp.linalg.norm(A)), D, rtol=1e-12)
    np.testing.assert_allclose(A[:2] / jnp.linalg.norm(A[:2]), np.array([0.6, 0.8]), rtol=1e-12)
    assert not bool(augment(jnp.array([0.5 * D]), D)[1])


@given(
    st.floats(-0.9 * D, 0.9 * D),
    st.floats(-0.9 * D, 0.9 * D),
    st.floats(-0.9 * D, 0.9 * D),
    st.floats(0.0, 1.0),
)
def test_angle_coordinate_form_equals_the_general_rotation(a, b, c, lam):
    """The controller's scalar path (angle coordinates) against the vector code of any length."""
    from fpijax._metrics import angle_coordinate
    from fpijax.laws.rotation import deform_scalar

    ta, tb, tc = (angle_coordinate(jnp.asarray(x), D)[0] for x in (a, b, c))
    general, full, _ = deform(jnp.array([a]), jnp.array([b]), jnp.array([c]), lam, D)
    np.testing.assert_allclose(deform_scalar(ta, tb, tc, lam, D), general[0], atol=1e-11 * D)
    np.testing.assert_allclose(abs(float(tb - ta)), float(full), atol=1e-13)
    np.testing.assert_allclose(
        abs(float(ta - tb)), float(angle_metric(jnp.array([a]), jnp.array([b]), D)[0]), atol=1e-13
    )


def test_angle_coordinate_clips_like_augment():
    from fpijax._metrics import angle_coordinate

    theta, over = angle_coordinate(jnp.asarray(-2.5 * D), D)
    assert bool(over) and float(theta) == pytest.approx(-np.pi / 2, abs=2e-6)
    A, over2 = augment(jnp.array([-2.5 * D]), D)
    assert bool(over2) and float(A[0]) == pytest.approx(D * np.sin(float(theta)), rel=1e-12)
