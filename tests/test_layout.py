"""A point's summaries do not depend on the layout that computed it: 1 or 2 devices, batch
sizes 1, 31 and 4096, in-process or 2 Dask workers, bitwise, for every shipped plant and
the README's pendulum (issue 16: arm2 differed in 440 of 441 cells between 1 and 2 devices).

The invariant is exact equality (NaN equal to NaN) of every summary, including overflowing
and diverging arm2 cells, where a rounding difference grows to O(1).
"""

import ast
import functools
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_contract import ERRORS, PLANTS, _tabled

import fpijax

# Every plant compiled in two fresh processes (two minutes on 2 cores): the whole module runs
# in .ci/run's slow step. The unmarked suite keeps the layout checks of test_reproducible.py
# and test_devices.py.
pytestmark = pytest.mark.slow

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
BATCHES = (1, 31, 4096)
# Short horizons (the plant's time unit): enough cycles to adapt, overflow and diverge.
T_END = {"two_mass": 0.3, "duffing": 0.3, "arm2": 0.5, "bergman": 40.0, "pendulum": 0.3}
# arm2: corners of sweeps/arm2_m2_a2.yaml, whose short or light second links overflow the law
# (there, 1 and 2 devices once differed by up to 30 % in sigma_d_max).
ARM2_GRID = {
    "plant.m2": {"start": 0.2, "stop": 5.0, "num": 6, "scale": "log"},
    "plant.a2": {"start": 0.4, "stop": 2.5, "num": 5, "scale": "log"},
}
# 30 points and their floor fill one 32-point share, so each process compiles once per plant.
POINTS = 30


@functools.cache
def pendulum():
    """The README's example plant, defined by running its block only up to its definition
    (once: a second definition of the name would be refused)."""
    from readme_example import README, example_source

    namespace: dict = {}
    for node in ast.parse(example_source()).body:
        exec(compile(ast.Module([node], []), str(README), "exec"), namespace)
        if "pendulum" in namespace:
            return namespace["pendulum"]
    raise AssertionError("the README's example defines no `pendulum`")


def case_config(name: str) -> dict:
    """A small sweep of ``name``: 30 points around its parameter error of test_contract."""
    plant = pendulum() if name == "pendulum" else name
    base = _tabled(name)  # a model form (arm2_no_coriolis) sweeps as its base plant does
    if base == "arm2":
        grid = ARM2_GRID
    else:
        ((key, error),) = ERRORS[base].items()
        grid = {key: {"start": 0.5 * error, "stop": 1.5 * error, "num": POINTS}}
    return {"plant": {"type": plant}, "simulation": {"t_end": T_END[base]}, "sweep": grid}


WORKER = """
import sys
sys.path.insert(0, sys.argv[3])
import numpy as np
import fpijax
from test_layout import BATCHES, case_config
devices, out = int(sys.argv[1]), sys.argv[2]
for name in sys.argv[4:]:
    for batch in BATCHES:
        r = fpijax.sweep(case_config(name), batch_size=batch, devices=devices)
        assert r.manifest["device_count"] == devices, r.manifest["device_count"]
        np.savez(f"{out}/{name}-{batch}.npz", **r.summary)
"""


def run_worker(devices: int, out: Path, env: dict) -> None:
    out.mkdir()
    proc = subprocess.run(
        [sys.executable, "-c", WORKER, str(devices), str(out), str(TESTS), *PLANTS],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr


def load(path: Path) -> dict:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def differing(got: dict, want: dict) -> dict:
    """name → number of points whose value differs (NaN equal to NaN), for the names that do."""
    assert set(got) == set(want)
    out = {}
    for name, value in want.items():
        if not np.array_equal(got[name], value, equal_nan=True):
            same = got[name] == value
            if value.dtype.kind == "f":
                same |= np.isnan(got[name]) & np.isnan(value)
            out[name] = int(np.sum(~same))
    return out


@pytest.fixture(scope="module")
def layouts(tmp_path_factory):
    """{devices: {(plant, batch): summaries}} from one fresh process per device count, each
    with its own executable cache (so neither reuses the other's compile)."""
    base = tmp_path_factory.mktemp("layouts")
    out = {}
    for devices in (1, 2):
        env = {**os.environ, "FPIJAX_CACHE_DIR": str(base / f"cache{devices}")}
        run_worker(devices, base / f"d{devices}", env)
        out[devices] = {
            (name, batch): load(base / f"d{devices}" / f"{name}-{batch}.npz")
            for name in PLANTS
            for batch in BATCHES
        }
    return out


@pytest.mark.parametrize("name", PLANTS)
def test_every_layout_gives_the_same_bits(layouts, name):
    want = layouts[1][name, 4096]
    for devices in (1, 2):
        for batch in BATCHES:
            got = layouts[devices][name, batch]
            assert differing(got, want) == {}, (devices, batch)


def test_the_arm2_cases_overflow_and_adapt(layouts):
    """The arm2 grid reaches the regime where rounding differences grow: the law clips
    (overflow) in some cells and not in others."""
    s = layouts[1]["arm2", 4096]
    assert np.any(s["overflow"] > 0) and np.any(s["overflow"] == 0)
    for name in PLANTS:  # and no plant's comparison is vacuous (all NaN)
        assert np.isfinite(layouts[1][name, 4096]["sigma_d_max"]).any(), name


def test_a_local_cluster_of_two_workers_gives_one_process_bits_for_every_plant(layouts):
    """Every shipped plant and the README's pendulum (declared here, shipped to the workers
    by value), in chunks of 8 points as Dask tasks on 2 worker processes of 1 device each:
    bitwise the one-process sweep."""
    import logging

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        for name in PLANTS:
            got = fpijax.sweep(case_config(name), client=client, batch_size=8)
            assert got.manifest["executor"] == "dask"
            assert differing(got.summary, layouts[1][name, 4096]) == {}, name
