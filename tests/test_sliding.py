"""The ``sliding`` kinematic design (SPEC §9.1): the check values of SPEC §9.3, its keys and
refusals, and its r_des against the formula written out here."""

import math

import numpy as np
import pytest

import fpijax
from fpijax._errors import ConfigError
from fpijax.config._keys_table import describe_keys
from fpijax.config._load import load_config

# SPEC §9.3: sigma_d_max, error_max, mismatch_max, mismatch_rel.
ROWS = [
    pytest.param(
        {"plant": {"type": "duffing", "k3": 15.0},
         "controller": {"kinematic": "sliding", "Lambda": 5.0, "sliding_K": 10.0,
                        "sliding_phi": 0.1},
         "simulation": {"t_end": 5.0}},
        (5.000906e-02, 1.905826e-05, 4.999822e00, 4.999822e00),
        id="duffing k3 15",
    ),
    pytest.param(
        {"plant": {"m2": 1.5},
         "controller": {"kinematic": "sliding", "Lambda": 20.0, "sliding_K": 100.0,
                        "sliding_phi": 0.1},
         "simulation": {"t_end": 2.0}},
        (4.658754e-03, 8.143430e-06, 4.658434e01, 6.748109e00),
        id="two_mass m2 1.5",
    ),
]
NAMES = ("sigma_d_max", "error_max", "mismatch_max", "mismatch_rel")


@pytest.mark.parametrize(("config", "want"), ROWS)
def test_spec_9_3_sliding_rows(config, want):
    s = fpijax.run(config).summary
    assert not s["diverged"] and s["overflow"] == 0
    for name, value in zip(NAMES, want):
        np.testing.assert_allclose(s[name], value, rtol=1e-6, err_msg=name)


def test_r_des_is_the_sliding_formula():
    """The design's r_des against SPEC §9.1 written out with math.comb, for r = 4: the
    integrated error E plays no part (no integral state)."""
    from fpijax.kinematics.sliding import KINEMATIC

    lam, K, phi = 3.0, 7.0, 0.5
    p = KINEMATIC.param_type(sliding_K=K, sliding_phi=phi, Lambda=np.full(5, lam))
    aux = KINEMATIC.prepare(p, 4)
    e = (0.01, -0.02, 0.03, -0.04)
    got = float(KINEMATIC.desired(2.0, e, 123.0, aux, 0, 1e-3))
    surface = sum(math.comb(3, j) * lam ** (3 - j) * e[j] for j in range(4))
    want = 2.0 + sum(math.comb(3, j) * lam ** (3 - j) * e[j + 1] for j in range(3)) \
        + K * math.tanh(surface / phi)
    assert got == pytest.approx(want, rel=1e-14)  # and E (123.0) plays no part


@pytest.mark.parametrize(("plant", "K", "phi"), [("two_mass", 100.0, 0.1),
                                                 ("duffing", 10.0, 0.1), ("arm2", 20.0, 0.5)])
def test_plants_declare_their_sliding_defaults(plant, K, phi):
    cfg = load_config({"plant": {"type": plant}, "controller": {"kinematic": "sliding"}})
    assert (cfg.controller.sliding_K, cfg.controller.sliding_phi) == (K, phi)


def test_bergman_must_be_given_K_and_phi():
    with pytest.raises(ConfigError, match=r"controller\.sliding_K.*controller\.sliding_phi"):
        load_config({"plant": {"type": "bergman"}, "controller": {"kinematic": "sliding"}})
    cfg = load_config({"plant": {"type": "bergman"},
                       "controller": {"kinematic": "sliding", "sliding_K": 1e-4,
                                      "sliding_phi": 1e-3}})
    assert cfg.controller.sliding_K == 1e-4


@pytest.mark.parametrize(("controller", "match"), [
    ({"kinematic": "sliding", "Lambda": [20.0] * 5},
     r"controller\.Lambda: got \[20\.0.*one number"),
    ({"kinematic": "sliding", "sliding_phi": 0.0}, r"controller\.sliding_phi: got 0\.0.*\(0, "),
    ({"kinematic": "sliding", "sliding_K": -1.0}, r"controller\.sliding_K: got -1\.0"),
    ({"sliding_K": 10.0}, r"controller\.sliding_K: unknown key"),
    ({"kinematic": "sliding_mode"}, r"controller\.kinematic: got 'sliding_mode'.*'sliding'"),
])
def test_refusals_name_the_key(controller, match):
    with pytest.raises(ConfigError, match=match):
        load_config({"controller": controller})


def test_keys_listing_gives_the_stability_guidance():
    text = describe_keys("two_mass")
    assert "with controller.kinematic: sliding" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("controller.sliding_K"))
    assert "100.0" in line and "m/s^4" in line and "dt*K/phi <= 1" in line
    phi = next(ln for ln in text.splitlines() if ln.startswith("controller.sliding_phi"))
    assert "m/s^3" in phi
