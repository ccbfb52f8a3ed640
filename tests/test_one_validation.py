"""Nothing validates twice: a config is validated once, when it is loaded, and simulating it
builds its description from the checked values without the value-level checks that
``fpijax.simulate`` runs for its direct callers. The counts come from counters put on the
two validators; the numbers are held equal to ``fpijax.simulate`` of the same values."""

import collections

import numpy as np
import pytest

import fpijax
import fpijax._simulate as simulate_module
import fpijax.config._load as load_module
from fpijax.kinematics import backstepping
from fpijax.laws import rotation
from fpijax.nominals import vdp
from fpijax.plants import two_mass

T_END = 0.02


@pytest.fixture
def counts(monkeypatch):
    seen = collections.Counter()

    def counted(module, name):
        original = getattr(module, name)

        def wrapper(*args, **kwargs):
            seen[name] += 1
            return original(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapper)

    counted(load_module, "from_dict")  # the config's validation
    counted(simulate_module, "build")  # the value-level validation
    return seen


def test_a_run_from_a_config_validates_once(counts):
    config = fpijax.load_config({"plant": {"m2": 1.5}, "simulation": {"t_end": T_END}})
    assert counts == {"from_dict": 1}
    result = simulate_module.simulate_config(config, traces=False)
    assert counts == {"from_dict": 1}  # no second validation of any kind
    direct = fpijax.simulate(two_mass.PLANT, vdp.NOMINAL, law=rotation.LAW,
                             kinematic=backstepping.KINEMATIC, plant_params={"m2": 1.5},
                             t_end=T_END, traces=False)
    assert counts == {"from_dict": 1, "build": 1}  # a direct caller's values are checked
    assert result.summary.keys() == direct.summary.keys()
    for name, value in result.summary.items():
        assert np.array_equal(value, direct.summary[name], equal_nan=True), name


def test_a_direct_call_still_refuses_a_bad_value(counts):
    with pytest.raises(fpijax.ConfigError) as info:
        fpijax.simulate(two_mass.PLANT, vdp.NOMINAL, law=rotation.LAW,
                        kinematic=backstepping.KINEMATIC, plant_params={"m2": -1.0},
                        t_end=T_END)
    assert "plant_params['m2']" in str(info.value)
    assert counts == {"build": 1}
