"""Config loading and validation; the CLI's exit-2 contract."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import fpijax
from fpijax._errors import ConfigError
from fpijax.config._load import load_config, parse_set, parse_yaml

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
        ({"plant": {"type": "arm2"}, "nominal": {"amplitude": [1, 2, 3]}},
         ["nominal.amplitude", "list of 2"]),
        ({"plant": {"type": "duffing"}, "nominal": {"kind": "approach", "start": 0.0}},
         ["nominal.target", "missing"]),
        ({"plant": {"type": "duffing"}, "initial": {"q1": 0.0}},
         ["initial.q1", "unknown key", "x, v"]),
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
    from helpers import assert_drawn

    for name in ("tracking", "phase", "error", "phi", "metrics", "force", "responses"):
        assert_drawn(out / f"{name}.png")  # decoded pixels, not a byte count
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


# ---------------------------------------------------------------------------------------
# The hardened YAML loader (fpijax/_yaml.py) and complete, early validation (issue 11).
# ---------------------------------------------------------------------------------------

from fpijax._errors import YamlError, describe
from fpijax._yaml import MAX_DEPTH, dumps, loads
from fpijax.config._load import read_raw
from fpijax.config._points import check_point, check_points
from fpijax.config._resources import (
    check_resources,
    estimate_disk,
    estimate_memory,
    trace_values_per_cycle,
)
from fpijax.config._schema import MAX_CYCLES, REQUIRED

BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi")
)


@pytest.mark.parametrize(
    "text, value",
    [
        ("1e-4", 1e-4), ("1.0e12", 1e12), ("-2.5E+3", -2500.0), (".5", 0.5), ("1.", 1.0),
        ("3", 3), ("-0", 0), ("+5", 5), ("0o17", 15), ("0x1F", 31), ("0", 0),
        ("true", True), ("False", False), ("~", None), ("null", None), ("", None),
        # YAML 1.1 leftovers are text in YAML 1.2
        ("1:30", "1:30"), ("010", "010"), ("00", "00"), ("1_000", "1_000"), ("yes", "yes"),
        ("off", "off"), ("2001-12-14", "2001-12-14"), ("'1'", "1"), ("!!str 3", "3"),
        ("!!float 3", 3.0), ("! 5", "5"),
    ],
)
def test_yaml_12_core_scalars(text, value):
    got = loads(f"a: {text}")["a"]
    assert got == value and type(got) is type(value)


def test_yaml_inf_and_nan_are_floats_refused_as_values():
    assert loads("a: .inf\nb: -.Inf")["b"] == float("-inf")
    with pytest.raises(ConfigError, match="plant.m2: got inf; allowed: a finite number"):
        load_config({"plant": {"m2": loads("a: .inf")["a"]}})


@pytest.mark.parametrize(
    "text, words",
    [
        ("a: 1\na: 2\n", ["line 2", "duplicate key 'a'", "first at line 1"]),
        ("plant:\n  m2: 1\n  m1: 2\n  m2: 3\n", ["line 4", "duplicate key 'm2'", "line 2"]),
        ("a: &x [1, *x]", ["recursive alias *x"]),
        ("a: &x {b: *x}", ["recursive alias *x"]),
        ("a: *nope", ["undefined alias *nope"]),
        ("gsa:\n  " + BOMB.replace("\n", "\n  "), ["aliases expand to more than"]),
        ("identify:\n  " + BOMB.replace("\n", "\n  "), ["alias bomb"]),
        ("a: " + "[" * 40 + "]" * 40, [f"nested deeper than {MAX_DEPTH} levels"]),
        ("a: " + "7" * 5000, ["an integer of 5000 digits"]),
        ("a: !!python/object:os.system {}", ["unsupported tag"]),
        ("a: !!binary aGVsbG8=", ["unsupported tag", "binary"]),
        ("a: !!set {x, y}", ["unsupported tag"]),
        ("a: !local 1", ["unsupported tag !local"]),
        ("a: !!int 1.5", ["not a valid !!int"]),
        ("base: &b {m2: 1}\nplant:\n  <<: *b\n", ["merge keys (<<)", "not supported"]),
        ("a: 1\n---\nb: 2\n", ["a second YAML document"]),
        ("? [1, 2]\n: 3\n", ["a mapping key must be a scalar"]),
        ("a: [1, 2", ["not valid YAML", "line"]),
        ("a: \x07", ["control characters are not allowed", "line 1, column 4"]),
    ],
)
def test_yaml_structures_are_refused_by_line(text, words):
    with pytest.raises(YamlError) as info:
        loads(text)
    for word in words:
        assert word in str(info.value)
    assert len(str(info.value)) < 400


def test_an_alias_bomb_anywhere_is_refused_at_once(tmp_path):
    import time

    for section in ("gsa", "identify", "sweep", "description", "plant"):
        path = tmp_path / f"{section}.yaml"
        path.write_text(f"{section}:\n  " + BOMB.replace("\n", "\n  "))
        start = time.perf_counter()
        with pytest.raises(ConfigError, match="alias"):
            load_config(path)
        # Bounds a hang only (an expanded bomb takes hours); no speed is asserted in tests.
        assert time.perf_counter() - start < 30


def test_aliases_copy_finished_nodes():
    raw = loads("plant: &p {m2: 1.5}\nmodel: *p\n")
    assert raw == {"plant": {"m2": 1.5}, "model": {"m2": 1.5}}
    assert raw["plant"] is not raw["model"]  # an override of one leaves the other alone
    c = load_config(raw, {"plant.m2": 2.0})
    assert (c.plant.m2, c.model.m2) == (2.0, 1.5)


@pytest.mark.parametrize(
    "data, words",
    [
        ("name: caf\xe9\n".encode("latin-1"), ["not UTF-8 text", "byte 0xe9", "line 1, column 10"]),
        (b"plant:\n  m2: 1\n\xff\n", ["not UTF-8", "line 3, column 1"]),
        (bytes(range(256)), ["binary file"]),
        ("plant: {m2: 1}".encode("utf-16"), ["UTF-16"]),
        (b"a: '" + b"x" * (1 << 20) + b"'\n", ["larger than 1024 KiB"]),
    ],
)
def test_files_must_be_utf8_text_of_at_most_1_mib(tmp_path, data, words):
    path = tmp_path / "c.yaml"
    path.write_bytes(data)
    with pytest.raises(ConfigError) as info:
        read_raw(path)
    for word in words:
        assert word in str(info.value)
    assert len(str(info.value)) < 400


def test_a_utf8_byte_order_mark_is_fine(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_bytes(b"\xef\xbb\xbfplant: {m2: 1.5}\n")
    assert load_config(path).plant.m2 == 1.5


def test_directories_and_fifos_do_not_hang_or_crash(tmp_path):
    import os

    with pytest.raises(ConfigError, match="cannot read"):
        read_raw(tmp_path)
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="FIFO"):  # refused at once, never read or waited on
        read_raw(fifo)


@pytest.mark.parametrize(
    "raw, words",
    [
        ({"simulation": {"substeps": "1:30"}}, ["got '1:30'", "sexagesimal"]),
        ({"simulation": {"substeps": "010"}}, ["got '010'", "leading zero"]),
        ({"plant": {"m2": "1_000"}}, ["got '1_000'", "underscores"]),
        ({"controller": {"adaptive": "yes"}}, ["true or false", "yes/no/on/off"]),
    ],
)
def test_yaml_11_leftovers_are_refused_as_the_wrong_type_with_a_hint(raw, words):
    with pytest.raises(ConfigError) as info:
        load_config(raw)
    for word in words:
        assert word in str(info.value)


def test_dumps_round_trips_strings_that_look_like_numbers():
    data = {"a": "1e5", "b": "010", "c": "yes", "d": "1:30", "e": "null", "f": 1e-5,
            "g": [1, 2.5, None, True], "h": "", "i": "x: y"}
    assert loads(dumps(data)) == data


def test_every_message_caps_what_it_echoes():
    assert len(describe("x" * 10**7)) < 400
    assert "5001 digits" in describe(10**5000)
    deep = []
    for _ in range(1000):
        deep = [deep]
    assert len(describe(deep)) < 400
    for raw in (
        {"plant": {"m3": "x" * 10**6}},
        {"plant": {"m2": ["x" * 10**5] * 1000}},
        {"x" * 10**6: 1},
        {"plant": {"x" * 10**6: 1}},
        {"controller": {"start": 10**5000}},
        {"plant": {"m2": 10**5000}},
        {"name": "x" * 10**6},
    ):
        with pytest.raises(ConfigError) as info:
            load_config(raw)
        assert len(str(info.value)) < 700, str(info.value)[:200]
    with pytest.raises(ConfigError) as info:
        load_config({}, parse_set(["plant.m2" + "x" * 10**6 + "=1"]))
    assert len(str(info.value)) < 700
    with pytest.raises(ConfigError) as info:
        load_config({}, parse_set(["plant.m2=" + "[" * 100]))
    assert len(str(info.value)) < 700


def test_python_api_structures_that_contain_themselves_are_refused():
    loop = {}
    loop["x"] = loop
    with pytest.raises(ConfigError, match="nested deeper"):
        load_config({"gsa": loop})


@pytest.mark.parametrize(
    "raw, words",
    [
        ({"simulation": {"dt": 5e-324}}, ["simulation.dt", "5e-324", "[1e-09, 10000] s"]),
        ({"simulation": {"t_end": 1e308}}, ["simulation.t_end", "[1e-09, 1e+09] s"]),
        ({"simulation": {"dt": 1e-9, "t_end": 100.0}},
         ["simulation.t_end", "1e+11 cycles", "at most 1e+09", "larger simulation.dt"]),
        ({"simulation": {"t_end": 1.0, "t_skip": 0.9995}},
         ["simulation.t_skip", "last cycle's time 0.999 s"]),
        ({"nominal": {"shift": 1e30}}, ["nominal.shift", "[-10000, 10000] m"]),
        ({"plant": {"m2": 1e308}}, ["plant.m2", "(0, 1e+06] kg"]),
        ({"controller": {"D": 1e308}}, ["controller.D", "[1e-09, 1e+12]"]),
        ({"controller": {"start": 1e30}}, ["controller.start", "1e+30", "[0, 1e+09]"]),
        ({"controller": {"start": -1}}, ["controller.start", "an integer in [0, 1e+09]"]),
        ({"controller": {"Lambda": [1, 2, 3, 4, 1e300]}}, ["controller.Lambda", "(0, 1e+06]"]),
        ({"controller": {"rfpt_K": -1e300}}, ["controller.rfpt_K"]),
        ({"simulation": {"error_limit": 1e300}}, ["simulation.error_limit"]),
        ({"initial": {"q2": 1e300}}, ["initial.q2", "or null"]),
        ({"model": {"l1": 1e-310}}, ["model.l1", "subnormal"]),
        ({"plant": {"type": "duffing"}, "nominal": {"omega": 1e300}}, ["nominal.omega"]),
        ({"plant": {"type": "bergman"}, "nominal": {"tau": 0.0}}, ["nominal.tau", "[1e-09"]),
        ({"plant": {"type": "arm2"}, "nominal": {"amplitude": [1.0, 1e30]}},
         ["nominal.amplitude", "list of 2"]),
        ({"plant": {"type": "duffing"}, "nominal": {"kind": "vdp", "mu": -1.0}}, ["nominal.mu"]),
        ({"name": "x" * 101}, ["name", "1 to 100"]),
    ],
)
def test_absurd_magnitudes_are_refused_naming_the_range(raw, words):
    with pytest.raises(ConfigError) as info:
        load_config(raw)
    for word in words:
        assert word in str(info.value)


def test_every_numeric_key_has_a_finite_range():
    for plant in ("two_mass", "duffing", "arm2", "bergman"):
        for kind in ("vdp", "sine", "approach"):
            from fpijax.config._schema import schema
            from fpijax.plants import get_plant

            for key, spec in schema(get_plant(plant), kind).items():
                if spec.numeric or spec.kind == "optional":
                    assert spec.span is not None, key
                    assert np.isfinite([spec.span.low, spec.span.high]).all(), key
                    if spec.default is not None and spec.default is not REQUIRED:
                        for v in np.atleast_1d(spec.default):
                            assert spec.check(float(v)) is None, (plant, key, spec.default)


def test_every_preset_validates():
    from pathlib import Path

    presets = sorted(Path("sweeps").glob("*.yaml"))
    assert len(presets) > 20
    for path in presets:
        load_config(path)


def test_numpy_numbers_are_numbers():
    c = load_config({"plant": {"m2": np.float32(1.5)}, "controller": {"start": np.int64(3),
                                                                      "adaptive": np.bool_(True)}})
    assert (c.plant.m2, c.controller.start, c.controller.adaptive) == (1.5, 3, True)
    assert type(c.controller.start) is int


def test_keys_lists_every_range():
    from fpijax.config._keys_table import describe_keys

    text = describe_keys("duffing")
    assert "(0, 1e+06] kg" in text and "[1e-09, 1e+12]" in text and "[0, 1e+09]" in text
    assert "with nominal.kind: approach" in text and "nominal.tau" in text


# --- grid points ------------------------------------------------------------------------


SHORT = {"simulation": {"t_end": 1.0}}


@pytest.mark.parametrize(
    "values, words",
    [
        ({"controller.start": 1e30}, ["grid point controller.start=1e+30", "[0, 1e+09]"]),
        ({"controller.start": 2.5}, ["controller.start=2.5", "an integer"]),
        ({"simulation.t_skip": 2.0, "plant.m2": 1.5},
         ["grid point simulation.t_skip=2, plant.m2=1.5", "simulation.t_skip", "0.999"]),
        ({"plant.m2": -1.0}, ["plant.m2=-1", "(0, 1e+06] kg"]),
        ({"controller.adaptive": 0.5}, ["true or false"]),
        ({"plant.m3": 1.0}, ["plant.m3", "unknown key"]),
        ({"controller.Lambda": 1e30}, ["controller.Lambda"]),
    ],
)
def test_check_point_names_the_point(values, words):
    with pytest.raises(ConfigError) as info:
        check_point(load_config(SHORT), values)
    for word in words:
        assert word in str(info.value)


def test_check_point_accepts_valid_points():
    c = load_config(SHORT)
    check_point(c, {"controller.start": 5.0, "controller.adaptive": 1.0, "plant.m2": 2.0,
                    "simulation.t_skip": 0.999, "controller.Lambda": np.float64(30.0)})


def test_check_points_finds_the_first_bad_point_of_a_million():
    import time

    c = load_config(SHORT)
    n = 10**6
    skip = np.zeros(n)
    skip[123456] = 5.0
    start = time.perf_counter()
    with pytest.raises(ConfigError, match="simulation.t_skip=5"):
        check_points(c, {"plant.m2": np.linspace(0.5, 2.0, n), "simulation.t_skip": skip})
    assert time.perf_counter() - start < 60  # bounds a hang only; speed is not a test's to assert
    flags = [0.0, 1.0] * (n // 2)
    check_points(c, {"plant.m2": np.linspace(0.5, 2.0, n), "controller.adaptive": flags})
    with pytest.raises(ConfigError, match="controller.start=1e\\+30"):
        check_points(c, {"controller.start": [1.0, 2.0, 1e30]})
    with pytest.raises(ConfigError, match="controller.start=1.5"):
        check_points(c, {"controller.start": [1.0, 1.5]})
    with pytest.raises(ConfigError, match="plant.m2=nan"):
        check_points(c, {"plant.m2": [1.0, np.nan]})


# --- resources --------------------------------------------------------------------------


def test_estimate_memory_counts_traces_and_points():
    c = load_config(SHORT)
    values = trace_values_per_cycle(c)
    assert values == 22  # t, 4 states, 2 nominal, 8 signals, 2 clip flags, 1 extra, 4 free
    arm2 = load_config({"plant": {"type": "arm2"}})
    assert trace_values_per_cycle(arm2) == 1 + 4 + 4 + 16 + 2 + 4
    assert estimate_memory(c) >= 1000 * values * 8
    assert estimate_memory(c, traces=False) < 1000
    assert estimate_memory(c, points=10**6, traces=False) > 10**8
    assert estimate_disk(c) >= 1000 * values * 8


def test_check_resources_refuses_before_computing():
    huge = load_config({"simulation": {"t_end": 1e6}})  # 1e9 cycles
    assert huge.n_cycles == MAX_CYCLES
    from fpijax.config._resources import size_text

    need, have = estimate_memory(huge), 64 * 2**30
    assert need > have
    with pytest.raises(ConfigError) as info:
        check_resources(huge, memory=have)
    message = str(info.value)  # the refusal's numbers, each as the one size formatter gives it
    assert str(huge.n_cycles) in message
    assert size_text(need) in message and size_text(have) in message
    check_resources(huge, memory=need)  # the cause: need > memory, refused just above it
    check_resources(huge, traces=False, memory=64 * 2**30)  # summaries only: fine
    small = load_config(SHORT)
    check_resources(small)  # the machine's own memory
    with pytest.raises(ConfigError, match="fewer grid points"):
        check_resources(small, points=10**12, traces=False)
    with pytest.raises(ConfigError, match="free there"):
        check_resources(small, out="/tmp/fpijax-nowhere/x", disk=1000)
    with pytest.raises(ConfigError, match="--no-traces"):
        check_resources(huge, memory=2**30, hint="--no-traces")


def test_any_config_error_is_capped_whoever_raises_it():
    from fpijax._errors import MESSAGE_LIMIT

    error = ConfigError("gsa.x: got [" + "1, " * 10**6 + "]; allowed: two numbers")
    text = str(error)
    assert len(text) < MESSAGE_LIMIT + 100
    assert text.startswith("gsa.x: got [1, 1") and text.endswith("allowed: two numbers")
    assert "characters cut" in text


@pytest.mark.parametrize(
    "raw, near",
    [
        ({"controller": {"adaptve": True}}, "'adaptive'"),
        ({"plant": {"M2": 1.0}}, "'m2'"),
        ({"simulaton": {"dt": 1e-3}}, "'simulation'"),
    ],
)
def test_an_unknown_key_gets_a_did_you_mean(raw, near):
    with pytest.raises(ConfigError, match=f"did you mean {near}"):
        load_config(raw)


def test_a_config_without_a_name_is_titled_by_its_plant_type():
    assert load_config({}).name == "two_mass"
    assert load_config({"plant": {"type": "bergman"}}).name == "bergman"
    assert load_config({"name": "mine", "plant": {"type": "bergman"}}).name == "mine"


def test_the_vdp_coefficients_take_the_plants_units():
    """Only the oscillator's ratios matter: kg and N/m for a plant in metres and seconds,
    a pure number and 1/min² for glucose in mg/dL over minutes."""
    metres = load_config({}).keys
    assert (metres["nominal.m"].unit, metres["nominal.k"].unit) == ("kg", "N/m")
    glucose = load_config({"plant": {"type": "bergman"}, "nominal": {"kind": "vdp"}}).keys
    assert (glucose["nominal.m"].unit, glucose["nominal.k"].unit) == ("1", "1/min^2")
    assert glucose["nominal.mu"].unit == "1/((mg/dL)^2 min)"


@pytest.mark.parametrize("bad", [123, [1, 2], b"plant: {}", 1.5])
@pytest.mark.parametrize("entry", ["run", "sweep", "rank", "sensitivity", "identify", "gsa"])
def test_every_entry_point_refuses_a_config_of_the_wrong_type(bad, entry):
    import fpijax

    with pytest.raises(ConfigError, match="config: got"):
        getattr(fpijax, entry)(bad)


def test_a_special_file_is_refused_on_the_open_file(tmp_path):
    fifo = tmp_path / "config.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="FIFO"):
        load_config(fifo)


# ---------------------------------------------------------------------------------------
# Small things of issue 28: near misses, model.type's fitting types, the nominal kind named,
# the presets read alike by YAML 1.1 readers
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "raw, key, near",
    [
        ({"plant": {"type": "two_mass", "m3": 1.0}}, "plant.m3", ["'m1'", "'m2'"]),
        ({"controller": {"lamda": 0.5}}, "controller.lamda", ["'lam'"]),
        ({"plant": {"type": "dufing"}}, "plant.type", ["'duffing'"]),
        ({"nominal": {"kind": "sin"}}, "nominal.kind", ["'sine'"]),
    ],
)
def test_near_misses_are_named(raw, key, near):
    with pytest.raises(ConfigError) as caught:
        load_config(raw)
    text = str(caught.value)
    assert text.startswith(key)
    suggestion = text[text.index("(did you mean"):text.index("?)")]
    assert all(n in suggestion for n in near), suggestion
    if key == "controller.lamda":  # the Greek letter's name means λ = lam first
        assert suggestion.index("'lam'") < suggestion.find("'Lambda'") or "'Lambda'" not in \
            suggestion


def test_model_type_lists_only_the_types_that_can_model_the_plant():
    from fpijax.config._build import model_types
    from fpijax.config._keys_table import describe_keys

    assert model_types(fpijax.plants.get_plant("bergman")) == ["bergman", "bergman_linear"]
    with pytest.raises(ConfigError) as caught:
        load_config({"plant": {"type": "duffing"}, "model": {"type": "bergman"}})
    allowed = str(caught.value).split("allowed: ", 1)[1]
    assert allowed.startswith("'duffing'") and "'bergman'" not in allowed
    with pytest.raises(ConfigError) as caught:
        load_config({"plant": {"type": "bergman"}, "model": {"type": "bergman_linearr"}})
    text = str(caught.value)
    assert "did you mean 'bergman_linear'" in text and "'two_mass'" not in text
    row = next(r for r in describe_keys("bergman").splitlines() if r.startswith("model.type"))
    assert "'bergman_linear'" in row and "'duffing'" not in row and "'two_mass'" not in row


def test_a_missing_nominal_key_names_the_kind_the_plant_chose():
    import dataclasses

    from fpijax.plants import get_plant

    duffing = get_plant("duffing")
    bare = dataclasses.replace(duffing, name="test_config_sine_without_values",
                               defaults={**duffing.defaults, "nominal": {"kind": "sine"}},
                               closed_form=None)
    with pytest.raises(ConfigError) as caught:
        load_config({"plant": {"type": bare}})
    text = str(caught.value)
    assert text.startswith("nominal.amplitude: missing") and "nominal.kind 'sine'" in text
    assert "'?'" not in text


def test_presets_read_the_same_in_a_yaml_1_1_reader():
    """PyYAML (YAML 1.1) reads 1.0e4 as a string; every number of sweeps/ must be one there."""
    yaml = pytest.importorskip("yaml")
    from pathlib import Path

    from fpijax._yaml import loads

    def walk(ours, theirs, where):
        if isinstance(ours, dict):
            for k in ours:
                walk(ours[k], theirs[k], f"{where}.{k}")
        elif isinstance(ours, list):
            for i, (a, b) in enumerate(zip(ours, theirs)):
                walk(a, b, f"{where}[{i}]")
        elif isinstance(ours, (int, float)) and not isinstance(ours, bool):
            assert isinstance(theirs, (int, float)), f"{where}: {theirs!r} is no number there"
            assert theirs == ours, where

    presets = sorted(Path(__file__).resolve().parents[1].glob("sweeps/*.yaml"))
    assert presets
    for path in presets:
        text = path.read_text()
        walk(loads(text), yaml.safe_load(text), path.name)
