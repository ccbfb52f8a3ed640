"""Plants from installed packages: the entry-point group ``fpijax.plants``.

A real distribution is laid out in a temporary directory (a module plus a ``.dist-info``
with ``entry_points.txt``), which ``importlib.metadata`` discovers on ``sys.path`` exactly as
it discovers a pip-installed one. A YAML config then names the plant and the CLI runs it.
"""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
import warnings

import pytest
from helpers import fake_distribution

import fpijax
from fpijax._errors import ConfigError
from fpijax._registry import Registry
from fpijax.config._load import load_config
from fpijax.plants import PLANTS, get_plant

PLANT_MODULE = textwrap.dedent(
    """
    import fpijax

    def field(s, u, p):
        x, v = s
        return (v, (u - p.c * v - p.k * x) / p.m)

    OSCILLATOR = fpijax.Plant(
        name="ep_oscillator",
        states=("x", "v"),
        outputs=("x",),
        order=2,
        params={
            "m": fpijax.Param(1.0, "kg", 0.0, 10.0, "mass", positive=True),
            "c": fpijax.Param(0.2, "N s/m", 0.0, 10.0, "damping"),
            "k": fpijax.Param(4.0, "N/m", 0.0, 100.0, "stiffness"),
        },
        vector_field=field,
        output=lambda s, p: s[0],
        units={"x": "m", "v": "m/s", "y": "m", "u": "N", "t": "s"},
        defaults={
            "nominal": {"kind": "sine", "amplitude": 0.1, "omega": 1.0, "offset": 0.0},
            "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 100.0},
            "simulation": {"t_end": 1.0},
        },
    )
    """
)


def _pythonpath(site) -> str:
    """``site`` first, then this process's PYTHONPATH (a worktree's fpijax stays the one run)."""
    return os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH", "")) if p)


def install_fake_distribution(root):
    fake_distribution(root, "ep_plants", PLANT_MODULE,
                      "[fpijax.plants]\nep_oscillator = ep_plants:OSCILLATOR\n")


def test_an_installed_plant_is_found_by_plant_type_from_the_cli(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    install_fake_distribution(site)
    config = tmp_path / "osc.yaml"
    config.write_text("plant:\n  type: ep_oscillator\n  k: 5.0\n")
    env = {**os.environ, "PYTHONPATH": _pythonpath(site), "PATH": "/usr/bin:/bin"}
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "run", str(config), "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"] is False and summary["sigma_d_max"] > 0
    keys = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "keys", "--plant", "ep_oscillator"],
        capture_output=True, text=True, env=env, timeout=60,
    )
    assert keys.returncode == 0 and "plant.k" in keys.stdout and "N/m" in keys.stdout


def test_an_unknown_plant_type_names_the_known_ones(tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text("plant:\n  type: nonesuch\n")
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "check", str(config)],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert "plant.type" in proc.stderr and "'nonesuch'" in proc.stderr
    assert "two_mass" in proc.stderr and "bergman" in proc.stderr
    assert "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------------------
# One name, one declaration: the same refusal whichever source names it first.
# ---------------------------------------------------------------------------------------

@pytest.fixture
def fresh_registry(monkeypatch, tmp_path):
    """The plant registry as a new process has it, with a fake distribution installed that
    declares ``ep_oscillator`` (module ``ep_order_plants``)."""
    site = tmp_path / "site"
    site.mkdir()
    fake_distribution(site, "ep_order_plants", PLANT_MODULE,
                      "[fpijax.plants]\nep_oscillator = ep_order_plants:OSCILLATOR\n")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "ep_order_plants", raising=False)
    monkeypatch.setattr(PLANTS, "_entries", {})  # nothing loaded or registered yet
    yield PLANTS
    sys.modules.pop("ep_order_plants", None)


def _installed():
    import ep_order_plants

    return ep_order_plants.OSCILLATOR


def _refusal(plant) -> str:
    with pytest.raises(ConfigError) as info:
        load_config({"plant": {"type": plant}})
    return str(info.value)


def test_a_users_plant_named_like_an_installed_one_replaces_it_whether_it_comes_first(
    fresh_registry,
):
    mine = dataclasses.replace(_installed(), doc="my own copy")  # other content
    with pytest.warns(fpijax.RedeclarationWarning, match="'ep_oscillator'") as first:
        assert load_config({"plant": {"type": mine}}).plant_type is mine  # before it was loaded
    entry = "'ep_oscillator = ep_order_plants:OSCILLATOR'"
    assert f"installed by the entry point {entry}" in str(first[0].message)
    assert get_plant("ep_oscillator") is mine  # replaced in this process
    fresh_registry._entries.clear()
    assert get_plant("ep_oscillator") is _installed()  # after it was loaded: the same rule
    with pytest.warns(fpijax.RedeclarationWarning, match="'ep_oscillator'"):
        assert load_config({"plant": {"type": mine}}).plant_type is mine
    # The same content under the name, another object: that declaration, silently.
    same = dataclasses.replace(mine)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_config({"plant": {"type": same}}).plant_type is mine


def test_a_users_plant_named_like_a_shipped_one_is_refused_whether_it_comes_first(
    fresh_registry,
):
    copy = dataclasses.replace(PLANTS._load_builtin("duffing"), doc="a user's copy")
    first = _refusal(copy)  # duffing not loaded yet in this registry
    assert "plant.type: a plant named 'duffing' is already shipped with fpijax" in first
    assert get_plant("duffing") is PLANTS._load_builtin("duffing")
    assert _refusal(copy) == first


def test_two_users_plants_of_one_name_the_second_replaces_the_first(fresh_registry):
    a = dataclasses.replace(_installed(), name="mine")
    b = dataclasses.replace(a, doc="another")
    assert load_config({"plant": {"type": a}}).plant_type is a
    assert load_config({"plant": {"type": a}}).plant_type is a  # the same object again
    with pytest.warns(fpijax.RedeclarationWarning, match="registered in this process"):
        assert load_config({"plant": {"type": b}}).plant_type is b
    assert get_plant("mine") is b
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # asked for: replaced without a word
        assert fpijax.register(a, replace=True) is a
    assert get_plant("mine") is a


def test_the_installed_plant_itself_may_be_passed(fresh_registry):
    assert load_config({"plant": {"type": _installed()}}).plant_type is _installed()
    assert get_plant("ep_oscillator") is _installed()


def test_one_rule_for_any_kind_of_declaration():
    """The rule is not about plants: a registry of another kind behaves the same."""

    @dataclasses.dataclass(frozen=True, eq=False)
    class Law:
        name: str

    shipped = {"rotation": Law("rotation")}
    laws = Registry("law", Law, ("rotation",), shipped.__getitem__)
    other = dataclasses.make_dataclass("Law", [("name", str), ("x", float)], frozen=True,
                                       eq=False, bases=(Law,))
    with pytest.raises(ValueError, match="a law named 'rotation' is already shipped"):
        laws.register(other("rotation", 1.0))
    assert laws.register(Law("rotation")) is shipped["rotation"]  # the same content
    assert laws.get("rotation") is shipped["rotation"]
    assert laws.register(shipped["rotation"]) is shipped["rotation"]
    with pytest.raises(TypeError, match="expects a fpijax.Law"):
        laws.register("rotation")
    with pytest.raises(KeyError):
        laws.get("nonesuch")
    assert laws.names() == ("rotation",) and laws.is_builtin(shipped["rotation"])


BROKEN_MODULE = textwrap.dedent(
    """
    import fpijax

    def field(s, u, p):
        x, v, a, j = s
        return (v, a, u)  # 3 derivatives for 4 states

    BROKEN = fpijax.Plant(
        name="ep_broken",
        states=("x", "v", "a", "j"),
        order=4,
        params={"g": fpijax.Param(1.0, "", 0.0, 10.0)},
        vector_field=field,
        output=lambda s, p: s[0],
        defaults={"nominal": {"kind": "sine", "amplitude": 0.1, "omega": 1.0, "offset": 0.0}},
    )
    """
)


def test_an_installed_broken_plant_is_refused_by_the_cli_without_a_traceback(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    fake_distribution(site, "ep_broken_plants", BROKEN_MODULE,
                      "[fpijax.plants]\nep_broken = ep_broken_plants:BROKEN\n")
    config = tmp_path / "broken.yaml"
    config.write_text("plant:\n  type: ep_broken\n")
    env = {**os.environ, "PYTHONPATH": _pythonpath(site)}
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "check", str(config)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("fpijax: error: plant 'ep_broken': its vector_field returns 3")
    assert "Traceback" not in proc.stderr
