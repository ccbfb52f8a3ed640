"""JAX's persistent compile cache: the second identical sweep loads its executable, same
numbers."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fpijax.batch._cache import cache_dir

SWEEP = [
    "sweep",
    "sweeps/m2.yaml",
    "--set",
    "simulation.t_end=0.5",
    "--set",
    "sweep.plant.m2={start: 0.5, stop: 2.0, num: 9}",
]


def sweep(out, env, *extra):
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", *SWEEP, "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    with np.load(out / "summary.npz") as data:
        return manifest, {k: data[k] for k in data.files}


def test_second_run_loads_the_executable_from_the_cache(tmp_path):
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache")}
    first, a = sweep(tmp_path / "a", env)
    second, b = sweep(tmp_path / "b", env)  # a fresh process, the same shapes
    assert first["compile_cache"] == {"enabled": True, "dir": str(tmp_path / "cache"), "hit": False}
    assert second["compile_cache"]["hit"] is True
    assert any((tmp_path / "cache").iterdir())
    # No wall time is asserted (issue 19 item 6: "the second compiles faster" fails on a
    # loaded machine); the hit flag says the executable came from the cache.
    for name, value in a.items():
        np.testing.assert_array_equal(b[name], value, err_msg=name)

    off, c = sweep(
        tmp_path / "c", {**env, "FPIJAX_CACHE_DIR": str(tmp_path / "unused")}, "--no-cache"
    )
    assert off["compile_cache"] == {"enabled": False, "dir": None, "hit": False}
    assert not (tmp_path / "unused").exists()
    for name, value in a.items():
        np.testing.assert_array_equal(c[name], value, err_msg=name)


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("FPIJAX_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "fpijax" / "jax-cache"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "fpijax" / "jax-cache"
    monkeypatch.setenv("FPIJAX_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"


def exe_entries(cache):
    return sorted(p.name for p in cache.glob("fpijax-exe-*"))


@pytest.mark.slow  # test_second_run_loads_the_executable_from_the_cache is the unmarked cache test.
def test_executable_entries_follow_the_program_not_the_values(tmp_path):
    """fpijax's own entry (the serialised executable, which skips tracing and lowering) is
    keyed on what makes the program: another parameter value reuses it and computes with
    that value; another horizon (a static setting) misses, and so does a value that makes
    another key vary over the points and floors (it is batched: another program)."""
    cache = tmp_path / "cache"
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(cache)}
    first, a = sweep(tmp_path / "a", env)
    entries = exe_entries(cache)
    assert first["compile_cache"]["hit"] is False and len(entries) == 1

    again, b = sweep(tmp_path / "b", env)
    assert again["compile_cache"]["hit"] is True and exe_entries(cache) == entries
    for name, value in a.items():
        np.testing.assert_array_equal(b[name], value, err_msg=name)

    # Plant and model m1 move together: m1 stays one shared value, so the program is the same.
    moved = ("--set", "model.m1=1.2", "--set", "plant.m1=1.2")
    other, c = sweep(tmp_path / "c", env, *moved)
    assert other["compile_cache"]["hit"] is True and exe_entries(cache) == entries
    _, fresh = sweep(tmp_path / "d", env, *moved, "--no-cache")
    assert not np.array_equal(c["sigma_d_max"], a["sigma_d_max"])
    for name, value in fresh.items():
        np.testing.assert_array_equal(c[name], value, err_msg=name)

    longer, _ = sweep(tmp_path / "e", env, "--set", "simulation.t_end=0.6")
    assert len(exe_entries(cache)) == 2
    varied, _ = sweep(tmp_path / "f", env, "--set", "model.m1=1.2")  # m1: point 1, floor 1.2
    assert varied["batched_keys"] == ["plant.m1", "plant.m2"] and len(exe_entries(cache)) == 3


# two processes compile; the fast suite keeps test_second_run_loads_the_executable_from_the_cache
@pytest.mark.slow
def test_a_damaged_executable_entry_is_compiled_around(tmp_path):
    cache = tmp_path / "cache"
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(cache)}
    _, a = sweep(tmp_path / "a", env)
    (entry,) = cache.glob("fpijax-exe-*")
    for damage in (entry.read_bytes()[: len(entry.read_bytes()) // 2], b"not an executable"):
        entry.write_bytes(damage)
        _, b = sweep(tmp_path / f"b{len(damage)}", env)
        for name, value in a.items():
            np.testing.assert_array_equal(b[name], value, err_msg=name)
        assert entry.read_bytes() != damage  # rewritten whole by the run that compiled


def test_only_shipped_plants_use_executable_entries():
    import dataclasses

    from fpijax.plants import PLANTS, get_plant

    two_mass = get_plant("two_mass")
    assert PLANTS.is_builtin(two_mass)
    assert not PLANTS.is_builtin(dataclasses.replace(two_mass, doc="a user's copy"))


STALE_DIGEST = (
    "import sys\n"
    "from fpijax.batch import _program_key\n"
    "_program_key._sources_digest = lambda: 'another fpijax'\n"
    "from fpijax.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


@pytest.mark.slow  # three processes compile; the fast suite keeps the cache's load test
def test_an_executable_from_jax_s_cache_is_stored_usable(tmp_path):
    """After any edit of fpijax's sources (an upgrade) that leaves the program as it was,
    JAX's cache hits, fpijax's own entry misses and is stored from the loaded executable;
    the next run loads that entry and must compute."""
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache")}
    _, a = sweep(tmp_path / "a", env)  # the JAX entry, and an fpijax entry for these sources
    for name in ("b", "c"):  # "another fpijax": JAX hits, fpijax stores; then fpijax loads
        proc = subprocess.run(
            [sys.executable, "-c", STALE_DIGEST, *SWEEP, "--out", str(tmp_path / name)],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
        )
        assert proc.returncode == 0, proc.stderr[-500:]
    with np.load(tmp_path / "c" / "summary.npz") as data:
        for name, value in a.items():
            np.testing.assert_array_equal(data[name], value, err_msg=name)


def test_a_relative_xdg_or_an_empty_home_never_places_the_cache_in_cwd_or_root(
    monkeypatch, tmp_path
):
    import pwd

    from fpijax.batch._cache import key_path

    monkeypatch.delenv("FPIJAX_CACHE_DIR", raising=False)
    monkeypatch.delenv("FPIJAX_CACHE_KEY", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")  # ignored: the XDG rule
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/config")
    assert cache_dir() == tmp_path / "home" / ".cache" / "fpijax" / "jax-cache"
    assert key_path() == tmp_path / "home" / ".config" / "fpijax" / "cache.key"
    password_home = pwd.getpwuid(os.getuid()).pw_dir
    for empty in ("", "relative-home"):  # neither is a home: the password database's is
        monkeypatch.setenv("HOME", empty)
        assert cache_dir() == Path(password_home) / ".cache" / "fpijax" / "jax-cache"
        assert key_path().is_absolute() and not str(key_path()).startswith("/.config")
    monkeypatch.setenv("FPIJAX_CACHE_DIR", "mine")  # explicit: made absolute, once
    monkeypatch.chdir(tmp_path)
    assert cache_dir() == tmp_path / "mine"


def test_an_empty_entry_left_by_a_killed_write_is_removed(tmp_path):
    from fpijax._compile_cache import remove_empty_entries

    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    (cache / "jit_summaries-abc-cache").write_bytes(b"")  # JAX writes entries in place
    (cache / "jit_summaries-def-cache").write_bytes(b"entry")
    (cache / "notes").write_bytes(b"")  # not JAX's: left alone
    assert remove_empty_entries(cache) == 1
    assert sorted(p.name for p in cache.iterdir()) == ["jit_summaries-def-cache", "notes"]


API_FIRST_CALL = """
import sys, jax, fpijax
assert not jax.config.jax_compilation_cache_dir  # nothing at import
fpijax.run({"simulation": {"t_end": 0.2}})
print(jax.config.jax_compilation_cache_dir)
"""


# rank (a CLI process ranking every parameter) runs slow; run, the API and the opt-out stay.
@pytest.mark.parametrize("command", [pytest.param("rank", marks=pytest.mark.slow), "run", "api",
                                     "no-cache"])
def test_every_command_and_the_api_write_the_cache_unless_opted_out(tmp_path, command):
    cache = tmp_path / "cache"
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(cache)}
    argv = {
        "rank": ["-m", "fpijax.cli", "rank", "sweeps/exact.yaml", "--set",
                 "simulation.t_end=0.1", "--out", str(tmp_path / "o")],
        "run": ["-m", "fpijax.cli", "run", "sweeps/exact.yaml", "--set",
                "simulation.t_end=0.1", "--out", str(tmp_path / "o")],
        "api": ["-c", API_FIRST_CALL],
        "no-cache": ["-m", "fpijax.cli", "run", "sweeps/exact.yaml", "--set",
                     "simulation.t_end=0.1", "--out", str(tmp_path / "o"), "--no-cache"],
    }[command]
    proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    entries = list(cache.iterdir()) if cache.exists() else []
    if command == "no-cache":
        assert entries == []
    else:
        assert entries, "nothing was cached"
    if command == "api":
        assert proc.stdout.split()[-1] == str(cache)
