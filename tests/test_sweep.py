"""Sweeps: equality with single runs, grid parsing, refusals, compile reuse, atomic output."""

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

import fpijax
from fpijax._errors import ConfigError
from fpijax._names import SUMMARY_NAMES
from fpijax.batch._grid import parse_grid
from fpijax.config._load import load_config

SHORT = {"simulation": {"t_end": 0.5}}


def small(sweep, **sections):
    return {"name": "t", **SHORT, **sections, "sweep": sweep}


def test_sweep_equals_a_loop_of_single_runs():
    cfg = small(
        {"plant.m2": {"values": [0.7, 1.0, 1.6]}, "plant.b1": {"values": [0.0, 0.4]}},
        controller={"lam": 0.3},
    )
    result = fpijax.sweep(cfg, batch_size=4)  # 6 points in 2 chunks, the last one padded
    assert result.shape == (3, 2)
    for i, m2 in enumerate([0.7, 1.0, 1.6]):
        for j, b1 in enumerate([0.0, 0.4]):
            single = fpijax.run(cfg, plant__m2=m2, plant__b1=b1).summary
            for name in SUMMARY_NAMES:
                got, want = result.summary[name][i, j], single[name]
                if name == "t_diverged":
                    assert np.isnan(got) and np.isnan(want)  # NaN in a run and a sweep alike
                else:
                    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)


def test_floor_is_the_exact_model_run():
    result = fpijax.sweep(small({"plant.m2": {"values": [1.5]}}, plant={"b1": 0.2}))
    exact = fpijax.run(small({}), plant__b1=0.0).summary
    assert result.floor["sigma_d_max"] == pytest.approx(exact["sigma_d_max"], rel=1e-12)


def test_axis_forms_and_product_order():
    cfg = load_config(
        {
            "sweep": {
                "plant.m2": {"start": 0.5, "stop": 2.0, "num": 4},
                "plant.kc": {"start": 1e2, "stop": 1e4, "num": 3, "scale": "log"},
                "plant.m1": {"values": [0.8, 1.25]},
                "plant.k6": {"relative": [0.5, 2.0], "num": 3},
                "k": {"keys": ["plant.k1", "plant.k2"], "start": 50, "stop": 200, "num": 2},
            }
        }
    )
    grid = parse_grid(cfg)
    assert grid.shape == (4, 3, 2, 3, 2) and grid.size == 144
    np.testing.assert_allclose(grid.axes[0].values, [0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(grid.axes[1].values, [1e2, 1e3, 1e4])
    np.testing.assert_allclose(grid.axes[3].values, [0.5e12, 1.25e12, 2e12])
    flat = grid.flat_values()
    # C order: the first axis varies slowest, the last fastest; tied keys move together.
    assert flat["plant.m2"][0] == 0.5 and flat["plant.m2"][-1] == 2.0
    np.testing.assert_allclose(flat["plant.k1"][:2], [50.0, 200.0])
    np.testing.assert_array_equal(flat["plant.k1"], flat["plant.k2"])
    assert flat["plant.m2"][36] == 1.0  # 36 = 3·2·3·2 points per m2 value
    rel = load_config(
        {
            "plant": {"k1": 80.0, "k2": 120.0},
            "sweep": {"k": {"keys": ["plant.k1", "plant.k2"], "relative": [0.5, 1.0], "num": 2}},
        }
    )
    axis = parse_grid(rel).axes[0]
    np.testing.assert_allclose(axis.key_values["plant.k2"], [60.0, 120.0])


@pytest.mark.parametrize(
    "axis, words",
    [
        ({"plant.m2": {"values": []}}, ["plant.m2", "non-empty"]),
        ({"plant.m2": {"start": 0.5, "stop": 2.0, "num": 0}}, ["num", "0", "[1, 1000000]"]),
        ({"plant.m2": {"start": 0.5, "stop": 2.0, "num": 10**12}}, ["num", "[1, 1000000]"]),
        ({"controller.start": {"values": [0, 1e30]}}, ["controller.start", "1e+30", "integer in"]),
        ({"simulation.t_skip": {"values": [1.0, 20.0]}}, ["t_skip=20", "last cycle"]),
        ({"a": {"keys": ["plant.m1"], "start": 1, "stop": 2, "num": 10**5},
          "b": {"keys": ["plant.m2"], "start": 1, "stop": 2, "num": 10**5}}, ["1e+10 grid points"]),
        ({"plant.mass": {"values": [1.0]}}, ["plant.mass", "unknown key"]),
        ({"simulation.dt": {"values": [1e-3]}}, ["simulation.dt", "shape"]),
        ({"simulation.t_end": {"values": [1.0]}}, ["simulation.t_end", "shape"]),
        ({"plant.kc": {"start": -1.0, "stop": 10.0, "num": 3, "scale": "log"}}, ["log", "> 0"]),
        ({"plant.m2": {"start": -1.0, "stop": 2.0, "num": 3}}, ["plant.m2", "-1.0", "(0, 1e+06] kg"]),
        ({"plant.m2": {"start": 0.5, "num": 3}}, ["start, stop and num"]),
        ({"plant.m2": [0.5, 1.0]}, ["plant.m2", "mapping"]),
        ({"plant.m2": {"values": [1.0], "step": 2}}, ["unknown field", "step"]),
    ],
)
def test_bad_sweep_specs_exit_2(tmp_path, axis, words):
    import yaml

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"sweep": axis}))
    with pytest.raises(ConfigError):
        parse_grid(load_config(path))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "sweep", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    for word in words:
        assert word in proc.stderr, proc.stderr
    assert not out.exists()


PLANT_AXES = {
    "two_mass": ("plant.m2", 0.6, 1.4, {"plant.k1": 110.0}),
    "duffing": ("plant.k3", 5.0, 20.0, {"plant.m": 1.1}),
    "arm2": ("plant.m2", 0.6, 1.4, {"plant.a1": 1.1}),
    "bergman": ("plant.p3", 2.5e-5, 1e-4, {"plant.n": 0.1}),
}


# arm2 (the slowest compile) runs slow; the other three plants stay in the unmarked suite.
@pytest.mark.parametrize("plant_type", [
    pytest.param(p, marks=[pytest.mark.slow] if p == "arm2" else []) for p in PLANT_AXES])
def test_one_compilation_serves_all_chunks(plant_type):
    key, lo, hi, other = PLANT_AXES[plant_type]
    compiles = []
    listener = lambda event, duration, **kw: compiles.append(event)  # noqa: E731
    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        cfg = {"plant": {"type": plant_type}, "simulation": {"t_end": 200.0 if plant_type == "bergman" else 0.2},
               "sweep": {key: {"start": lo, "stop": hi, "num": 7}}}
        fpijax.sweep(cfg, batch_size=2)  # warm up: 4 chunks
        compiles.clear()
        result = fpijax.sweep(cfg, batch_size=2, **other)  # new values, same shapes
        backend = [e for e in compiles if "backend_compile" in e]
        # at most one compile per device (a binary loads only on the device it was compiled
        # for; the others compile the same HLO), never one per chunk
        assert len(backend) <= jax.local_device_count() < 4, backend
        assert result.manifest["chunks"] == 4
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


def test_diverging_point_in_the_middle_is_flagged():
    cfg = small(
        {"b": {"keys": ["plant.b1", "plant.b2"], "values": [0.1, 1.0, 0.2]}},
        controller={"adaptive": False},
    )
    result = fpijax.sweep(cfg)
    np.testing.assert_array_equal(result.summary["diverged"], [False, True, False])
    assert np.isfinite(result.summary["t_diverged"][1])
    assert np.all(np.isnan(result.summary["t_diverged"][[0, 2]]))
    assert np.all(result.summary["error_max"][[0, 2]] < 1e-3)


def test_cli_sweep_writes_maps_tables_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "m2"
    cmd = [
        sys.executable,
        "-m",
        "fpijax.cli",
        "sweep",
        "sweeps/m2.yaml",
        "--set",
        "simulation.t_end=0.3",
        "--set",
        "sweep.plant.m2={start: 0.5, stop: 2.0, num: 5}",
        "--out",
        str(out),
        "--trace-points",
        "plant.m2=2.0",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "5 points" in proc.stdout and str(out) in proc.stdout
    with np.load(out / "summary.npz") as data:
        assert data["sigma_d_max"].shape == (5,)
        np.testing.assert_allclose(data["plant.m2"], np.linspace(0.5, 2.0, 5))
    manifest = json.loads((out / "manifest.json").read_text())
    for key in (
        "compile_seconds",
        "run_seconds",
        "wall_seconds",
        "points",
        "cycles_per_second",
        "versions",
        "device",
        "grid_shape",
        "config",
    ):
        assert key in manifest
    assert manifest["points"] == 5 and manifest["grid_shape"] == [5]
    rows = (out / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("plant.m2 [kg],sigma_d_max [rad]") and len(rows) == 6
    assert (out / "map.png").stat().st_size > 10_000
    assert (out / "points" / "plant.m2=2" / "traces.npz").exists()
    loaded = fpijax.load(out)
    assert loaded.sel(m2=2.0)["sigma_d_max"] == pytest.approx(float(rows[5].split(",")[1]))
    before = (out / "summary.npz").read_bytes()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "--force" in proc.stderr
    assert (out / "summary.npz").read_bytes() == before


def test_interrupted_write_leaves_no_complete_looking_summary(tmp_path, monkeypatch):
    result = fpijax.sweep(small({"plant.m2": {"values": [0.9, 1.1]}}))
    import fpijax.io._atomic as results  # atomic writes live there

    real_fsync = os.fsync

    def interrupted(fd):
        if os.readlink(f"/proc/self/fd/{fd}").split("/")[-1].startswith(".summary.npz"):
            raise KeyboardInterrupt  # as if Ctrl-C arrived while summary.npz was being written
        return real_fsync(fd)

    monkeypatch.setattr(results.os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        result.save(tmp_path / "out")
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert "summary.npz" not in names and "manifest.json" not in names
    assert not any(n.endswith(".tmp") for n in names)
    from fpijax.io._results import ResultsError

    with pytest.raises(ResultsError):
        fpijax.load(tmp_path / "out")


def test_sel_plot_and_load_round_trip(tmp_path):
    cfg = small({"plant.m2": {"values": [0.8, 1.0, 1.2]}, "plant.kc": {"values": [50.0, 100.0]}})
    result = fpijax.sweep(cfg)
    sub = result.sel(kc=100.0)
    assert sub.shape == (3,) and [a.name for a in sub.axes] == ["plant.m2"]
    np.testing.assert_array_equal(sub.summary["sigma_d_max"], result.summary["sigma_d_max"][:, 1])
    assert (
        result.sel({"plant.m2": 1.0, "plant.kc": 100.0})["sigma_d_max"]
        == result.summary["sigma_d_max"][1, 1]
    )
    assert result.plot().axes and sub.plot("sigma_q_max").axes
    result.save(tmp_path / "r")
    back = fpijax.load(tmp_path / "r")
    for name in SUMMARY_NAMES:
        np.testing.assert_array_equal(back.summary[name], result.summary[name])
    assert back.floor["sigma_d_max"] == result.floor["sigma_d_max"]


def test_to_xarray():
    pytest.importorskip("xarray")
    result = fpijax.sweep(small({"plant.m2": {"values": [0.8, 1.2]}}))
    ds = result.to_xarray()
    np.testing.assert_array_equal(ds["sigma_d_max"].values, result.summary["sigma_d_max"])
    assert list(ds.coords) == ["plant.m2"]


def test_check_prints_grid_size():
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "check", "sweeps/m2_kc.yaml"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0 and "272 points" in proc.stdout


@pytest.mark.serial  # its peak RSS exceeded 2 GiB only beside other xdist workers
def test_65536_point_summary_sweep_stays_under_2_gib(tmp_path):
    code = (
        "import fpijax, resource;"
        "r = fpijax.sweep({'simulation': {'t_end': 0.2}, 'sweep': {"
        "'plant.m2': {'start': 0.5, 'stop': 2.0, 'num': 256},"
        "'plant.m1': {'start': 0.5, 'stop': 2.0, 'num': 256}}}, batch_size=4096);"
        "print(r.summary['sigma_d_max'].size, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    points, max_rss_kib = map(int, proc.stdout.split())
    assert points == 65536
    assert max_rss_kib < 2 * 1024 * 1024, max_rss_kib


def calls_during(codes: dict, action):
    """How often each function in ``codes`` ({label: function}) is entered during
    ``action()`` (a profile hook counts entries, however the callers imported it)."""
    counts = {label: 0 for label in codes}
    by_code = {f.__code__: label for label, f in codes.items()}

    def profile(frame, event, arg):
        if event == "call" and frame.f_code in by_code:
            counts[by_code[frame.f_code]] += 1

    sys.setprofile(profile)
    try:
        out = action()
    finally:
        sys.setprofile(None)
    return counts, out


def test_the_sweep_into_a_directory_loads_and_parses_once_and_the_library_owns_it(tmp_path):
    """`fpijax sweep` loads the config once, parses each axis once and checks resources
    once; `fpijax.sweep(config, out=...)` writes the same directory, bitwise, and a second
    call with resume=True finds it complete and computes nothing."""
    from fpijax.batch import _evaluate, _grid
    from fpijax.cli import main
    from fpijax.config import _load, _resources

    args = ["sweep", "sweeps/m2.yaml", "--set", "simulation.t_end=0.1", "--set",
            "sweep.plant.m2={start: 0.5, stop: 2.0, num: 5}", "--out", str(tmp_path / "cli")]
    codes = {"load_config": _load.load_config, "parse_axis": _grid.parse_axis,
             "check_resources": _resources.check_resources,
             "evaluate_points": _evaluate.evaluate_points}
    counts, code = calls_during(codes, lambda: main(args))
    assert code == 0
    assert counts == {"load_config": 1, "parse_axis": 1, "check_resources": 1,
                      "evaluate_points": 1}

    config = load_config("sweeps/m2.yaml", {"simulation.t_end": 0.1, "sweep.plant.m2":
                                            {"start": 0.5, "stop": 2.0, "num": 5}})
    lib = tmp_path / "lib"
    result = fpijax.sweep(config, out=lib)
    with np.load(tmp_path / "cli" / "summary.npz") as a, np.load(lib / "summary.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for name in a.files:
            assert np.array_equal(a[name], b[name], equal_nan=True), name
            if name in result.summary:
                assert np.array_equal(result.summary[name], b[name], equal_nan=True), name
    assert not (lib / "chunks").exists()
    counts, again = calls_during(codes, lambda: fpijax.sweep(config, out=lib, resume=True))
    assert counts["evaluate_points"] == 0
    assert np.array_equal(again.summary["sigma_d_max"], result.summary["sigma_d_max"],
                          equal_nan=True)
    with pytest.raises(Exception, match="already holds|holds") as refused:
        fpijax.sweep(config, out=lib)  # neither resume nor force: refused, nothing removed
    assert type(refused.value).__name__ == "ResultsError"
    assert (lib / "summary.npz").exists()
    with pytest.raises(ConfigError, match="resume and force go with out"):
        fpijax.sweep(config, resume=True)
