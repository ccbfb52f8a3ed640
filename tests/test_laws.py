"""Adaptive laws: same fixed point on a static map, metrics independent of the law, and the
MIMO plane rotation inside arm2's closed loop."""

import dataclasses
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import fake_distribution

import fpijax
from fpijax._metrics import augment
from fpijax._names import REAL_SUMMARIES
from fpijax.laws import get_law
from fpijax.laws.rotation import rotate_in_plane


def law_params(law, **overrides):
    """The ``p`` of ``law``: its declared defaults (SPEC §7.2), and D = 1e4."""
    values = {k: param.default for k, param in law.params.items()}
    values.update(D=1.0e4, **overrides)
    return law.param_type(*(jnp.asarray(values[k]) for k in law.param_type._fields))


@pytest.mark.parametrize("law_name", ["rotation", "rfpt"])
def test_both_laws_reach_the_fixed_point_of_a_static_map(law_name):
    """A 'plant' that realizes r_real = g·r_def + c (a model error g ≠ 1, c ≠ 0): iterating the
    law at a constant r_des must drive r_real to r_des, i.e. r_def to (r_des − c)/g."""
    law = get_law(law_name)
    ctrl = law_params(law)
    g, c, r_des = 1.6, 40.0, jnp.asarray(250.0)
    state = law.init(jnp.zeros(()))
    r_def = r_des  # cycle 0 does not adapt
    for _ in range(200):
        r_real = g * r_def + c
        state = law.observe(state, r_real, r_def, ctrl)
        r_def, _, overflow = law.update(state, r_des, ctrl, 1, 1e-3)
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


@pytest.mark.slow  # arm2 traces; the rotation's invariants stay fast in test_rotation.py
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


# ---------------------------------------------------------------------------------------
# Laws as declarations: their keys, the registry's rule, Python objects, entry points.
# ---------------------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(("controller", "match"), [
    ({"rfpt_K": -1e4}, r"controller\.rfpt_K: unknown key .*a key of controller\.law 'rfpt', "
                       r"not of the selected 'rotation'.*for plant\.type 'two_mass'"),
    ({"law": "rfpt", "lam": 0.5}, r"controller\.lam: unknown key"),
    ({"law": "rfpt", "rfpt_B": 1e9}, r"controller\.rfpt_B: got 1000000000.*\[-1000, 1000\]"),
    ({"law": "nonesuch"}, r"controller\.law: got 'nonesuch'; allowed: one of 'rotation', "
                          r"'rfpt'.*fpijax\.laws"),
    ({"law": 3}, r"controller\.law: got 3; allowed: a string naming a law"),
])
def test_a_law_s_keys_exist_only_while_it_is_selected(controller, match):
    with pytest.raises(fpijax.ConfigError, match=match):
        fpijax.load_config({"controller": controller})


def test_rfpt_keys_take_the_spec_defaults_and_follow_a_replaced_law():
    cfg = fpijax.load_config({"controller": {"law": "rfpt"}})
    assert (cfg.controller.rfpt_K, cfg.controller.rfpt_B, cfg.controller.rfpt_A) == (
        -1.0e4, 1.0, 5.0e-5)  # SPEC §7.2
    back = fpijax.load_config(cfg, {"controller.law": "rotation"})
    assert "rfpt_K" not in back.controller and back.controller.lam == 0.5
    assert "lam" not in fpijax.load_config(back, {"controller.law": "rfpt"}).controller


@pytest.mark.parametrize("preset", sorted(p.name for p in (ROOT / "sweeps").glob("*.yaml")))
def test_every_preset_loads(preset):
    cfg = fpijax.load_config(ROOT / "sweeps" / preset)
    assert cfg.law.name == cfg.controller.law


def _scaled(name, scale):
    """A rotation whose λ is scaled by ``scale`` (a law a user might redefine)."""
    from fpijax.laws import rotation

    def update(state, r_des, p, n, tau):
        q = rotation.LAW.param_type(lam=p.lam * scale, D=p.D)
        return rotation.update(state, r_des, q, n, tau)

    return fpijax.Law(name=name, init=rotation.init, update=update, observe=rotation.observe,
                      params={"lam": rotation.LAW.params["lam"]}, uses=("D",))


def test_a_redefined_law_replaces_the_first_and_gives_its_own_numbers():
    base = {"plant": {"m2": 1.5}, "simulation": {"t_end": 0.3}}
    first, second = _scaled("scaled_rotation", 1.0), _scaled("scaled_rotation", 0.5)
    a = fpijax.run({**base, "controller": {"law": first}}).summary
    assert fpijax.register(_scaled("scaled_rotation", 1.0)) is first  # same content
    with pytest.warns(fpijax.RedeclarationWarning, match="'scaled_rotation'"):
        fpijax.run({**base, "controller": {"law": second}})
    b = fpijax.run({**base, "controller": {"law": "scaled_rotation"}}).summary
    quarter = fpijax.run({**base, "controller": {"lam": 0.25}}).summary  # λ·0.5 = 0.25
    assert b["sigma_d_max"] != a["sigma_d_max"]  # never the first law's (stale) numbers
    np.testing.assert_allclose(b["sigma_d_max"], quarter["sigma_d_max"], rtol=1e-12)
    half = fpijax.run(base).summary
    np.testing.assert_allclose(a["sigma_d_max"], half["sigma_d_max"], rtol=1e-12)


def test_register_dispatches_on_the_declaration_s_class():
    with pytest.raises(TypeError,
                       match="fpijax.Plant, fpijax.Law, fpijax.Kinematic or fpijax.Nominal"):
        fpijax.register(object())
    from fpijax.kinematics import get_kinematic

    shipped = get_kinematic("sliding")
    # the same content is the same declaration (a re-run notebook cell): accepted silently
    assert fpijax.register(dataclasses.replace(shipped)) is shipped
    # other content under a shipped name is refused without replace=True
    with pytest.raises(ValueError, match="kinematic design named 'sliding' is already shipped"):
        fpijax.register(dataclasses.replace(shipped, desired=lambda *args: args[0]))
    assert fpijax.register(shipped) is shipped


EP_MODULE = textwrap.dedent(
    """
    import fpijax
    from fpijax.laws import rotation
    from fpijax._jnp import jnp

    def update(state, r_des, p, n, tau):
        q = rotation.LAW.param_type(lam=p.lam * p.ep_scale, D=p.D)
        return rotation.update(state, r_des, q, n, tau)

    SCALED = fpijax.Law(
        name="ep_scaled", init=rotation.init, update=update, observe=rotation.observe,
        params={"lam": rotation.LAW.params["lam"],
                "ep_scale": fpijax.Param(1.0, "", 0.0, 1.0, "scale of lam")},
        uses=("D",),
    )

    def prepare(p, r):
        return p.Lambda[0], p.ep_gain

    def desired(top, errors, E, aux, n, tau):
        lam, gain = aux
        out = top
        for j, e in enumerate(reversed(errors)):  # a PD-like design of gain·Λ^(j+1)
            out = out + gain * lam ** (j + 1) * e
        return out

    PD = fpijax.Kinematic(
        name="ep_pd", prepare=prepare, desired=desired,
        params={"ep_gain": fpijax.Param(1.0, "", 0.0, 100.0, "gain")},
        lambda_list=False,
    )
    """
)


@pytest.mark.slow  # test_extender_package.py selects installed plug-ins from YAML, unmarked.
def test_an_installed_law_and_kinematic_are_selected_and_swept_from_yaml(tmp_path,
                                                                        monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    fake_distribution(site, "ep_controllers", EP_MODULE,
                      "[fpijax.laws]\nep_scaled = ep_controllers:SCALED\n"
                      "[fpijax.kinematics]\nep_pd = ep_controllers:PD\n")
    config = tmp_path / "ep.yaml"
    config.write_text(
        "plant: {type: duffing, k3: 15.0}\n"
        "controller: {law: ep_scaled, kinematic: ep_pd, Lambda: 5.0}\n"
        "simulation: {t_end: 1.0}\n"
        "sweep:\n  controller.ep_scale: {values: [0.5, 1.0]}\n"
        "  controller.ep_gain: {values: [1.0, 2.0]}\n"
    )
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "PYTHONPATH": path}
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "sweep", str(config), "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    monkeypatch.syspath_prepend(str(site))  # installed here too: load() re-reads the config
    result = fpijax.load(out)
    s = result.summary["sigma_d_max"]
    assert s.shape == (2, 2) and np.isfinite(s).all() and len(np.unique(s)) == 4
    keys = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "keys", "--plant", "duffing"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert "with controller.law: ep_scaled" in keys.stdout and "controller.ep_gain" in keys.stdout
