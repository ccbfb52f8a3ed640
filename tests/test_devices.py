"""Splitting a sweep's batch over several CPU devices changes no bit: every device runs the
one binary of the single-device program (tests/test_layout.py covers every plant)."""

import subprocess
import sys

import numpy as np
import pytest
from test_cache import exe_entries

CODE = """
import sys, numpy as np, fpijax
r = fpijax.sweep({"simulation": {"t_end": 0.5},
                  "sweep": {"plant.m2": {"start": 0.5, "stop": 2.0, "num": 7},
                            "plant.b1": {"values": [0.0, 0.5]}}},
                 batch_size=6, devices=int(sys.argv[1]))
assert r.manifest["device_count"] == int(sys.argv[1]), r.manifest["device_count"]
np.savez(sys.argv[2], **r.summary)
"""


def run(code, *args):
    proc = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_two_cpu_devices_equal_one(tmp_path):
    out = {}
    for n in (1, 2):
        path = tmp_path / f"d{n}.npz"
        run(CODE, n, path)
        with np.load(path) as data:
            out[n] = {k: data[k] for k in data.files}
    for name, one in out[1].items():
        np.testing.assert_array_equal(out[2][name], one, err_msg=name)


ON_DEVICES = """
import numpy as np
from fpijax.batch._devices import request_cpu_devices
request_cpu_devices(2)
from fpijax._precision import enable_x64
enable_x64()
import jax
from fpijax._params import from_config
from fpijax.batch._evaluate import LANES, batch_params
from fpijax.batch._executable_store import serialized
from fpijax.batch._programs import batched_summaries, on_devices
from fpijax.config._load import load_config

base, static = from_config(load_config({"plant": {"type": "arm2"}, "simulation": {"t_end": 0.2}}))
params, axes = batch_params(base, {"plant.m2": np.linspace(0.2, 5.0, LANES)}, LANES)
d0, d1 = jax.devices()
first = jax.device_put(params, d0)
compiled = batched_summaries().lower(first, static, axes).compile()

compiled_for = []

def compile_for(device):  # what on_devices does where the binary loads only on d0
    compiled_for.append(device)
    return batched_summaries().lower(jax.device_put(params, device), static, axes).compile()

programs = on_devices([d0, d1], serialized(compiled), compiled, compile_for)
assert compiled_for == [d1], compiled_for  # public JAX loads a binary on its own device only
want = programs[0](first)
got = programs[1](jax.device_put(params, d1))
for name in want:
    assert got[name].devices() == {d1}, (name, got[name].devices())
    assert np.array_equal(np.asarray(got[name]), np.asarray(want[name]), equal_nan=True), name
print("ok")
"""


def test_the_second_device_gets_the_same_bits():
    """on_devices: the first device runs the compiled program, the second compiles the same
    HLO (a binary loads, through JAX's public API, only on the device it was compiled
    for), and both give the same bits."""
    assert run(ON_DEVICES).strip().endswith("ok")


JAX_CACHE = """
import contextlib, sys, numpy as np, fpijax
from fpijax.batch import _executable_store
from fpijax.batch._cache import enable_compile_cache
if sys.argv[2] == "older":  # as fpijax once did: JAX's cache stores the program too
    _executable_store.instead_of_jax_cache = lambda key: contextlib.nullcontext()
enable_compile_cache(sys.argv[1])
r = fpijax.sweep({"simulation": {"t_end": 0.3},
                  "sweep": {"plant.m2": {"start": 0.5, "stop": 2.0, "num": 9}}}, devices=2)
print(r.manifest["compile_cache"]["hit"])
np.savez(sys.argv[3], **r.summary)
"""


@pytest.mark.slow  # test_cache.py's JAX-cache entry test is unmarked.
def test_a_binary_that_jax_cache_loaded_is_not_stored(tmp_path):
    """With an entry of JAX's for the program (one an older fpijax wrote) and none of
    fpijax's, the compile comes from JAX's cache; re-serialised, such a binary fails to run
    ("Function wrapped_iota not found"), so it is neither stored nor copied to the second
    device, and the next runs still run, to the same bits."""
    cache = tmp_path / "cache"
    assert run(JAX_CACHE, cache, "older", tmp_path / "a.npz").split() == ["False"]
    # JAX's entries of the program (one per device: each device compiles the same HLO)
    assert len(list(cache.glob("jit_summaries-*"))) >= 1
    for entry in cache.glob("fpijax-exe-*"):
        entry.unlink()
    for name in ("b", "c"):
        assert run(JAX_CACHE, cache, "now", tmp_path / f"{name}.npz").split() == ["True"]
        assert exe_entries(cache) == []
        with np.load(tmp_path / "a.npz") as want, np.load(tmp_path / f"{name}.npz") as got:
            for key in want.files:
                np.testing.assert_array_equal(got[key], want[key], err_msg=key)
