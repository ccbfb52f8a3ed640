"""Config loading and validation; the CLI's exit-2 contract."""

import json
import subprocess
import sys

import numpy as np
import pytest

import fpijax
from fpijax.io._config import ConfigError, load_config, parse_set, parse_yaml

SPEC_PLANT = dict(
    m1=1.0,
    m2=1.0,
    k1=100.0,
    k2=100.0,
    kc=100.0,
    k6=1.0e12,
    eps=1.0e-4,
    l1=0.1,
    l2=0.1,
    b1=0.0,
    b2=0.0,
)


def test_defaults_are_the_spec_paper_preset():
    c = load_config({"name": "x"})
    for key, value in SPEC_PLANT.items():
        assert getattr(c.plant, key) == value
        if key not in ("b1", "b2"):
            assert getattr(c.model, key) == value
    assert (c.nominal.m, c.nominal.k, c.nominal.a, c.nominal.mu) == (5.0, 500.0, 0.01, 1.0e5)
    assert (c.nominal.x0, c.nominal.v0, c.nominal.shift) == (1.0e-4, 0.0, 0.05)
    ctrl = c.controller
    assert (ctrl.Lambda, ctrl.adaptive, ctrl.start, ctrl.lam, ctrl.D, ctrl.D_q) == (
        20.0,
        True,
        1,
        0.5,
        1.0e4,
        1.0e3,
    )
    sim = c.simulation
    assert (sim.dt, sim.t_end, sim.substeps, sim.t_skip, sim.error_limit) == (
        1e-3,
        10.0,
        4,
        0.0,
        1.0,
    )
    assert c.n_cycles == 10000


def test_yaml_exponents_are_floats():
    assert parse_yaml("a: 1e-4\nb: 1.0e12\nc: 3\nd: -2.5E+3") == {
        "a": 1e-4,
        "b": 1e12,
        "c": 3,
        "d": -2500.0,
    }
    assert parse_set(
        ["plant.eps=1e-3", "controller.adaptive=false", "controller.Lambda=[1, 2, 3, 4, 5]"]
    ) == {"plant.eps": 1e-3, "controller.adaptive": False, "controller.Lambda": [1, 2, 3, 4, 5]}


def test_overrides_perturb_only_the_plant():
    c = load_config({}, {"plant.m2": 1.5})
    assert c.plant.m2 == 1.5 and c.model.m2 == 1.0


@pytest.mark.parametrize(
    "raw, words",
    [
        ({"plant": {"m3": 1.0}}, ["plant.m3", "unknown key", "m1, m2"]),
        ({"plant": {"m2": 0.0}}, ["plant.m2", "0.0", "(0, 1e+06] kg"]),
        ({"plant": {"m2": -1}}, ["plant.m2", "-1", "(0, 1e+06] kg"]),
        ({"plant": {"k1": "stiff"}}, ["plant.k1", "'stiff'", "a number"]),
        ({"plant": {"b1": -0.1}}, ["plant.b1", "-0.1", "[0, 1e+06] N s/m"]),
        ({"model": {"b1": 0.1}}, ["model.b1", "model form", "exact plant only"]),
        ({"simulation": {"dt": 0.0}}, ["simulation.dt", "[1e-09, 10000] s"]),
        ({"simulation": {"dt": 2.0, "t_end": 1.0}}, ["simulation.dt", "2.0", "t_end"]),
        ({"simulation": {"substeps": 2.5}}, ["simulation.substeps", "2.5", "integer"]),
        ({"controller": {"D": 0}}, ["controller.D", "[1e-09, 1e+12] m/s^4"]),
        ({"controller": {"adaptive": "yes please"}}, ["controller.adaptive", "true or false"]),
        ({"controller": {"Lambda": [1, 2]}}, ["controller.Lambda", "list of 5"]),
        ({"plant": {"type": "duffing"}, "controller": {"Lambda": [1, 2, 3, 4, 5]}},
         ["controller.Lambda", "list of 3"]),
        ({"plant": {"type": "duffing", "m2": 1.0}}, ["plant.m2", "unknown key", "k3"]),
        ({"plant": {"type": "arm2"}, "nominal": {"amplitude": [1, 2, 3]}}, ["nominal.amplitude", "list of 2"]),
        ({"plant": {"type": "duffing"}, "nominal": {"kind": "approach", "start": 0.0}}, ["nominal.target", "missing"]),
        ({"plant": {"type": "duffing"}, "initial": {"q1": 0.0}}, ["initial.q1", "unknown key", "x, v"]),
        ({"plant": {"type": "bergman", "p3": -1e-5}}, ["plant.p3", "(0, 1]"]),
        ({"controller": {"response": "end"}}, ["controller.response", "'average'"]),
        ({"plant": {"m2": float("nan")}}, ["plant.m2", "finite"]),
        ({"plnat": {"m2": 1.0}}, ["plnat", "unknown key", "plant"]),
        ({"plant": [1, 2]}, ["plant", "mapping"]),
    ],
)
def test_bad_configs_name_key_value_and_what_is_allowed(raw, words):
    with pytest.raises(ConfigError) as info:
        load_config(raw)
    for word in words:
        assert word in str(info.value)


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "fpijax.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


@pytest.mark.parametrize(
    "content, extra, words",
    [
        ("plant:\n  m2: -1\n", [], ["plant.m2", "-1"]),
        ("plant:\n  mass: 1\n", [], ["plant.mass", "unknown"]),
        ("name: x\n", ["--set", "simulation.dt=abc"], ["simulation.dt", "'abc'"]),
        ("name: x\n", ["--set", "nonsense"], ["--set", "dotted.key=value"]),
        ("plant: [\n", [], ["not valid YAML"]),
    ],
)
def test_cli_refuses_bad_input_with_exit_2_and_no_traceback(tmp_path, content, extra, words):
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    out = tmp_path / "out"
    proc = _cli("run", str(path), "--out", str(out), *extra)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    for word in words:
        assert word in proc.stderr
    assert not out.exists()  # refused before any computation or writing


def test_cli_missing_file_exit_2(tmp_path):
    proc = _cli("run", str(tmp_path / "nope.yaml"))
    assert proc.returncode == 2 and "cannot read" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_run_writes_everything_and_load_reads_it_back(tmp_path):
    out = tmp_path / "run"
    proc = _cli("run", "sweeps/exact.yaml", "--set", "simulation.t_end=0.5", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "sigma_d_max" in proc.stdout and str(out) in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cycles"] == 500 and summary["wall_seconds"] > 0
    for name in ("tracking", "phase", "error", "phi", "metrics", "force", "responses"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    loaded = fpijax.load(out)
    assert loaded.config.simulation.t_end == 0.5
    direct = fpijax.run("sweeps/exact.yaml", simulation__t_end=0.5)
    np.testing.assert_array_equal(loaded.traces["sigma_d"], direct.traces["sigma_d"])
    assert loaded.summary["sigma_d_max"] == direct.summary["sigma_d_max"]
    # The resolved config.yaml holds every key and reproduces the run.
    again = fpijax.run(out / "config.yaml")
    assert again.summary["sigma_d_max"] == direct.summary["sigma_d_max"]


def test_check_and_help_answer_fast():
    proc = _cli("check", "sweeps/exact.yaml")
    assert proc.returncode == 0 and "valid" in proc.stdout
    proc = subprocess.run(
        [sys.executable, "-c", "import fpijax.cli, sys; print('jax' in sys.modules)"],
        capture_output=True,
        text=True,
    )
    assert proc.stdout.strip() == "False"  # the CLI imports JAX only when it computes
