"""What fpijax trusts on disk and across processes (issue 19): a cache entry runs only if this
user signed it for these inputs; a cache directory others can write is not used; a resume is
refused where the source or the compile settings changed; processes that disagree stop."""

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
BASE = [
    "sweep",
    "sweeps/m2.yaml",
    "--set",
    "sweep.plant.m2={start: 0.5, stop: 2.0, num: 5}",
]


def cli(out, env, *extra, t_end="0.2", check=True, timeout=120):
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", *BASE, "--set", f"simulation.t_end={t_end}"]
        + ["--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=REPO,
    )
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def result(out):
    manifest = json.loads((out / "manifest.json").read_text())
    with np.load(out / "summary.npz") as data:
        return manifest, {k: data[k] for k in data.files}


def assert_same(a, b):
    assert a.keys() == b.keys()
    for name, value in a.items():
        np.testing.assert_array_equal(b[name], value, err_msg=name)


def environment(tmp_path):
    cache = tmp_path / "cache"
    return cache, {
        **os.environ,
        "PYTHONPATH": str(REPO),
        "FPIJAX_CACHE_DIR": str(cache),
        "FPIJAX_CACHE_KEY": str(tmp_path / "config" / "cache.key"),
    }


class Planted:
    """Unpickling this runs ``Path(marker).touch()``: what a poisoned entry would do."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_a_planted_pickle_is_not_run(tmp_path):
    cache, env = environment(tmp_path)
    cli(tmp_path / "clean", env)
    _, clean = result(tmp_path / "clean")
    (entry,) = cache.glob("fpijax-exe-*")
    key = json.loads(entry.read_bytes().split(b"\n", 2)[1])
    marker = tmp_path / "planted-code-ran"
    payload = pickle.dumps(Planted(marker))
    old_style = json.dumps({"format": "fpijax-executable-2", "outputs": key["outputs"]})
    new_style = json.dumps({**key, "outputs": key["outputs"]})
    for n, blob in enumerate(
        [
            old_style.encode() + b"\n" + payload,  # the format before entries were signed
            b"0" * 64 + b"\n" + new_style.encode() + b"\n" + payload,  # a forged signature
        ]
    ):
        entry.write_bytes(blob)
        proc = cli(tmp_path / f"run{n}", env)
        assert not marker.exists(), "the planted payload ran"
        assert "not signed with this user's key" in proc.stderr, proc.stderr
        manifest, again = result(tmp_path / f"run{n}")
        assert manifest["compile_cache"]["hit"] is False
        assert_same(clean, again)
    _, reloaded = result(tmp_path / "run1")
    proc = cli(tmp_path / "signed", env)  # the entry the last run wrote, signed: a hit
    manifest, signed = result(tmp_path / "signed")
    assert manifest["compile_cache"]["hit"] is True, proc.stderr
    assert_same(clean, signed)


@pytest.mark.slow  # two CLI processes; the fast suite keeps the planted-pickle refusal
def test_an_entry_copied_from_another_config_is_a_miss(tmp_path):
    cache, env = environment(tmp_path)
    cli(tmp_path / "short", env, t_end="0.2")
    (short,) = cache.glob("fpijax-exe-*")
    cli(tmp_path / "long", env, t_end="0.3")
    (long,) = set(cache.glob("fpijax-exe-*")) - {short}
    long.write_bytes(short.read_bytes())  # signed by this user, for the 0.2 horizon
    proc = cli(tmp_path / "copied", env, t_end="0.3")
    assert "written for other inputs" in proc.stderr, proc.stderr
    manifest, copied = result(tmp_path / "copied")
    assert manifest["compile_cache"]["hit"] is False
    cli(tmp_path / "cold", env, "--no-cache", t_end="0.3")
    _, cold = result(tmp_path / "cold")
    _, wrong = result(tmp_path / "short")
    assert_same(cold, copied)
    assert any(not np.array_equal(copied[k], wrong[k]) for k in copied)  # not the 0.2 results


def test_a_cache_dir_others_can_write_is_refused(tmp_path):
    cache, env = environment(tmp_path)
    cache.mkdir()
    cache.chmod(0o775)
    proc = cli(tmp_path / "a", env)
    assert "compile cache disabled" in proc.stderr and "writable by group" in proc.stderr
    manifest, _ = result(tmp_path / "a")
    assert manifest["compile_cache"]["enabled"] is False
    assert not any(cache.iterdir())


def test_a_key_file_others_can_read_is_refused(tmp_path):
    cache, env = environment(tmp_path)
    key = tmp_path / "config" / "cache.key"
    key.parent.mkdir()
    key.write_bytes(os.urandom(32))
    key.chmod(0o644)
    proc = cli(tmp_path / "a", env)
    assert "executable cache disabled" in proc.stderr and "group or others" in proc.stderr
    assert not list(cache.glob("fpijax-exe-*"))
    again = cli(tmp_path / "again", env)  # JAX's own cache, in the checked folder, still serves
    assert result(tmp_path / "again")[0]["compile_cache"]["hit"] is True, again.stderr
    link = tmp_path / "config" / "link.key"
    link.symlink_to(key)
    proc = cli(tmp_path / "b", {**env, "FPIJAX_CACHE_KEY": str(link)})
    assert "symbolic link" in proc.stderr, proc.stderr


def test_a_new_key_file_is_the_users_alone(tmp_path):
    _, env = environment(tmp_path)
    cli(tmp_path / "a", env)
    key = tmp_path / "config" / "cache.key"
    assert key.stat().st_mode & 0o777 == 0o600 and key.stat().st_size == 32
    assert (tmp_path / "cache").stat().st_mode & 0o777 == 0o700


def interrupted(out, cfg):
    from fpijax._names import SUMMARY_NAMES
    from fpijax.io._resume import ChunkStore

    store = ChunkStore.open(out, cfg)
    store.begin(6, 2, SUMMARY_NAMES)
    store.save(0, 2, {n: np.zeros(2) for n in SUMMARY_NAMES})


def test_resume_refuses_another_source_or_xla_flags(tmp_path, monkeypatch):
    import pytest

    from fpijax.config._load import load_config
    from fpijax.io._results import ResultsError
    from fpijax.io._resume import CHUNKS_DIR, PLAN_FILE, ChunkStore, plan_checksum

    monkeypatch.delenv("XLA_FLAGS", raising=False)
    cfg = load_config("sweeps/m2.yaml", {"simulation.t_end": 0.2})
    out = tmp_path / "out"
    interrupted(out, cfg)
    plan_path = out / CHUNKS_DIR / PLAN_FILE
    plan = json.loads(plan_path.read_text())
    assert len(plan["versions"]["fpijax source"]) == 64 and plan["versions"]["XLA_FLAGS"] == ""
    ChunkStore.open(out, cfg, resume=True)  # the same build resumes

    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=true")
    with pytest.raises(ResultsError, match="XLA_FLAGS was '', now '--xla_cpu_enable_fast_math"):
        ChunkStore.open(out, cfg, resume=True)
    monkeypatch.delenv("XLA_FLAGS")
    monkeypatch.setenv("JAX_DEFAULT_MATMUL_PRECISION", "bfloat16")
    with pytest.raises(ResultsError, match="JAX_DEFAULT_MATMUL_PRECISION"):
        ChunkStore.open(out, cfg, resume=True)
    monkeypatch.delenv("JAX_DEFAULT_MATMUL_PRECISION")

    plan["versions"]["fpijax source"] = "0" * 64  # the plan of an edited fpijax
    plan["checksum"] = plan_checksum(plan)
    plan_path.write_text(json.dumps(plan))
    with pytest.raises(ResultsError, match="fpijax source was '000000000000…', now"):
        ChunkStore.open(out, cfg, resume=True)


def test_resume_on_the_command_line_names_the_changed_xla_flags(tmp_path):
    from fpijax.config._load import load_config

    cfg = load_config("sweeps/m2.yaml", {"simulation.t_end": 0.2})
    out = tmp_path / "out"
    _, env = environment(tmp_path)
    env.pop("XLA_FLAGS", None)
    os.environ.pop("XLA_FLAGS", None)
    interrupted(out, cfg)
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "sweep", "sweeps/m2.yaml", "--set"]
        + ["simulation.t_end=0.2", "--out", str(out), "--resume"],
        capture_output=True,
        text=True,
        timeout=60,
        env={**env, "XLA_FLAGS": "--xla_cpu_enable_fast_math=true"},
        cwd=REPO,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "XLA_FLAGS was ''" in proc.stderr and "--force" in proc.stderr, proc.stderr


def test_each_fact_is_compared_and_named():
    """What a Dask worker compares with the driver before computing: each fact, named with
    both values (the lockstep processes' pre-flight compared the same facts)."""
    from fpijax.batch._dask import _disagreement, build_facts

    facts = build_facts()
    assert _disagreement(facts, dict(facts), "w") is None
    for name in ("fpijax version", "fpijax source", "XLA_FLAGS", "JAX_* environment",
                 "compile options", "jax version", "jaxlib version", "CPU vector width"):
        theirs = {**facts, name: "other-" + facts[name]}
        said = _disagreement(facts, theirs, "tcp://w:1")
        assert name in said and repr("other-" + facts[name])[:200] in said, name
        assert repr(facts[name])[:200] in said and "tcp://w:1" in said, name
