"""fpijax design against brute force: on duffing, the designed amplitude's sd of k3 is at most
1.02 × the smallest on a 20-point grid of amplitudes (the grid's sd computed by the analysis
path of fpijax identifiability, with the preset's noise levels), with the force free and with
the force limit binding (then feasible grid points only). A user Nominal's own Params are
designable, and the refusals come before anything is computed."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import fpijax
from fpijax._errors import ConfigError
from fpijax.analysis._design import parse_settings, parse_vary
from fpijax.config._load import load_config

T_END = 5.0  # a short duffing run keeps the second-order program's run time small


def _preset():
    return load_config("sweeps/duffing.yaml", {"simulation.t_end": T_END})


def _grid_sd(config, amplitudes):
    """(sd of k3, max |Q|) at each amplitude, noise fixed at the preset's values."""
    preset = fpijax.identifiability(config)
    noise = {"y": preset.sigma["x"], "Q": preset.sigma["Q"]}
    sd, force = [], []
    for a in amplitudes:
        r = fpijax.identifiability(config, noise=noise, nominal__amplitude=float(a))
        sd.append(r.sd["plant.k3"])
        ok = not r.floor_summary["diverged"] and r.floor_summary["overflow"] == 0
        force.append(r.floor_summary["force_max"] if ok else math.inf)
    return np.array(sd), np.array(force), preset


@pytest.mark.slow
@pytest.mark.parametrize("limit", ["none", "preset"])
def test_design_beats_the_grid_duffing_k3(limit, tmp_path):
    config = _preset()
    amplitudes = np.linspace(0.1, 2.0, 20)
    sd, force, preset = _grid_sd(config, amplitudes)
    result = fpijax.design(config, for_keys=["plant.k3"], vary=["nominal.amplitude=0.1:2"],
                           force_limit=None if limit == "preset" else "none", starts=4,
                           steps=25)
    assert result.feasible
    if limit == "none":
        assert result.force_limit is None
        best = sd.min()
    else:
        (cap,) = result.force_limit
        assert cap == pytest.approx(2.0 * preset.floor_summary["force_max"], rel=1e-9)
        feasible = force <= cap
        assert 0 < feasible.sum() < len(amplitudes)  # the limit binds inside the range
        best = sd[feasible].min()
        # the design itself respects it (checked again, by the analysis path)
    chosen = result.chosen["nominal.amplitude"]
    check = fpijax.identifiability(config, noise={"y": preset.sigma["x"],
                                                  "Q": preset.sigma["Q"]},
                                   nominal__amplitude=chosen)
    assert check.sd["plant.k3"] == pytest.approx(result.sd_after["plant.k3"], rel=1e-6)
    assert result.sd_after["plant.k3"] <= 1.02 * best
    if limit != "none":
        assert check.floor_summary["force_max"] <= result.force_limit[0] * (1 + 1e-9)
    out = result.save(tmp_path / "d")
    data = json.loads((out / "design.json").read_text())
    assert len(data["starts"]) == 4 and data["chosen"]["nominal.amplitude"] == chosen
    again = load_config(str(out / "design.yaml"))  # what fpijax rank runs as is
    assert float(again.get("nominal.amplitude")) == pytest.approx(chosen, rel=1e-12)
    assert float(again.get("plant.k3")) == float(config.get("plant.k3"))


def _third_harmonic():
    import jax.numpy as jnp

    def y(t, p):
        return p.amp * jnp.sin(t) + p.third * jnp.sin(3.0 * t)

    return fpijax.Nominal.from_function(
        "sine_and_third", y,
        params={"amp": fpijax.Param(1.0, "{y}", 0.0, 10.0, "first harmonic"),
                "third": fpijax.Param(0.05, "{y}", 0.0, 1.0, "third harmonic")},
        doc="a sine with a third harmonic")


@pytest.mark.slow
def test_user_nominal_params_are_designable():
    """A user Nominal's own Param (third) is a --vary key; the design moves it within its
    range and improves the criterion over the preset."""
    fpijax.register(_third_harmonic(), replace=True)
    config = load_config(None, {"plant.type": "duffing", "nominal.kind": "sine_and_third",
                                "simulation.t_end": 3.0})
    result = fpijax.design(config, for_keys=["plant.k3"], vary={"nominal.third": (0.0, 0.5)},
                           force_limit="none", starts=2, steps=4)
    assert result.feasible
    assert 0.0 <= result.chosen["nominal.third"] <= 0.5
    assert result.criterion_after <= result.criterion_before * (1 + 1e-9)


@pytest.mark.parametrize(
    "vary, match",
    [
        (["plant.k3=1:2"], "--vary"),
        (["nominal.amplitude=2:1"], "--vary nominal.amplitude"),
        (["nominal.amplitude=0.1"], "--vary"),
        (["nominal.nonsense=0:1"], "--vary"),
    ],
)
def test_vary_refusals(vary, match):
    with pytest.raises(ConfigError, match=match):
        parse_vary(_preset(), vary)


def test_setting_refusals():
    with pytest.raises(ConfigError, match="design.force_limit"):
        parse_settings(_preset(), force_limit="-3")
    with pytest.raises(ConfigError, match="design.starts"):
        parse_settings(_preset(), starts=0)
    assert parse_settings(_preset(), force_limit="none")["force_limit"] is None
    assert parse_settings(_preset())["force_limit"] == "preset"


def test_cli_refuses_before_computing(tmp_path):
    from fpijax.cli import main

    assert main(["design", "sweeps/duffing.yaml", "--for", "plant.k3", "--vary",
                 "plant.k3=1:2", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()
