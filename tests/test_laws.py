"""Adaptive laws: same fixed point on a static map, metrics independent of the law, and the
MIMO plane rotation inside arm2's closed loop."""

import jax.numpy as jnp
import numpy as np
import pytest

import fpijax
from fpijax._names import REAL_SUMMARIES
from fpijax._metrics import augment
from fpijax._params import ControllerParams
from fpijax.laws import get_law
from fpijax.laws.rotation import rotate_in_plane


def controller(**overrides):
    values = dict(lambdas=jnp.ones(3), adaptive=True, start=1, lam=0.5, D=1.0e4, D_q=1.0e3,
                  rfpt_K=-1.0e4, rfpt_B=1.0, rfpt_A=5.0e-5)
    values.update(overrides)
    return ControllerParams(**{k: jnp.asarray(v) for k, v in values.items()})


@pytest.mark.parametrize("law_name", ["rotation", "rfpt"])
def test_both_laws_reach_the_fixed_point_of_a_static_map(law_name):
    """A 'plant' that realizes r_real = g·r_def + c (a model error g ≠ 1, c ≠ 0): iterating the
    law at a constant r_des must drive r_real to r_des, i.e. r_def to (r_des − c)/g."""
    law, ctrl = get_law(law_name), controller()
    g, c, r_des = 1.6, 40.0, jnp.asarray(250.0)
    state = law.init(jnp.zeros(()))
    r_def = r_des  # cycle 0 does not adapt
    for _ in range(200):
        r_real = g * r_def + c
        state = law.observe(state, r_real, r_def, ctrl)
        r_def, _, overflow = law.update(state, r_des, ctrl)
        assert not bool(overflow)
    np.testing.assert_allclose(float(r_def), (float(r_des) - c) / g, rtol=1e-10)


@pytest.mark.parametrize("plant_type", ["two_mass", "duffing"])
def test_metrics_do_not_depend_on_the_law_when_its_inputs_are_the_same(plant_type):
    """Without adaptation both laws hand r_des through; every summary is then identical."""
    base = {"plant": {"type": plant_type}, "simulation": {"t_end": 1.0},
            "controller": {"adaptive": False}}
    rot = fpijax.run(base).summary
    rfpt = fpijax.run({**base, "controller": {"adaptive": False, "law": "rfpt"}}).summary
    for key in REAL_SUMMARIES:
        assert rot[key] == rfpt[key], key


def test_arm2_rotation_maps_real_onto_desired_and_is_orthogonal():
    """At λ = 1, r_def,n is A(r_def,n−1) rotated by the rotation taking A(r_real,n−1) onto
    A(r_des,n): check that with the run's own traces, and the rotation's orthogonality."""
    res = fpijax.run({"plant": {"type": "arm2", "m2": 1.5}, "simulation": {"t_end": 0.2},
                      "controller": {"lam": 1.0}})
    tr, D = res.traces, res.config.controller.D
    assert tr["r_real"].shape[1] == 2
    for n in (5, 50, 150):
        a, _ = augment(jnp.asarray(tr["r_real"][n - 1]), D)
        b, _ = augment(jnp.asarray(tr["r_des"][n]), D)
        c, _ = augment(jnp.asarray(tr["r_def"][n - 1]), D)
        u, w = a / D, b / D
        angle = float(2 * np.arctan2(np.linalg.norm(u - w), np.linalg.norm(u + w)))
        assert angle > 1e-9  # a real rotation, not the identity
        R = np.stack([np.asarray(rotate_in_plane(u, w, angle, e)) for e in np.eye(3)], axis=1)
        np.testing.assert_allclose(R @ np.asarray(u), np.asarray(w), atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert abs(np.linalg.det(R) - 1.0) < 1e-12
        np.testing.assert_allclose((R @ np.asarray(c))[:2], tr["r_def"][n], rtol=1e-9)
        np.testing.assert_allclose(tr["phi"][n], angle, rtol=1e-9)
