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


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def processes(tmp_path, per_process, port=None, bound=300):
    """Start one CLI process per entry of ``per_process`` (process id, process count, extra
    args) on one coordinator; return [(exit code, stderr, seconds)]. ``bound`` (s) is a hang
    bound, not a speed: a process still running then fails the test (TimeoutExpired)."""
    import time

    _, env = environment(tmp_path)
    env["FPIJAX_PREFLIGHT_TIMEOUT"] = "10"
    address = f"127.0.0.1:{port or free_port()}"
    procs, t0 = [], time.monotonic()
    try:
        for pid, count, extra in per_process:
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-m", "fpijax.cli", *BASE, "--set", "simulation.t_end=0.2"]
                    + ["--out", str(tmp_path / "out"), "--devices", "1", "--coordinator", address]
                    + ["--num-processes", str(count), "--process-id", str(pid), *extra],
                    cwd=REPO,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                    text=True,
                    env=env,
                )
            )
        out = []
        for proc in procs:
            _, err = proc.communicate(timeout=max(1.0, bound - (time.monotonic() - t0)))
            out.append((proc.returncode, err, time.monotonic() - t0))
        return out
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def test_processes_with_different_configs_stop(tmp_path):
    ends = processes(tmp_path, [(0, 2, []), (1, 2, ["--set", "plant.m1=1.5"])])
    for code, err, _ in ends:
        assert code == 2 and "config hash" in err and "Traceback" not in err, err
        assert "--set overrides" in err, err
    assert not (tmp_path / "out" / "summary.npz").exists()


def test_a_duplicate_process_id_stops_both(tmp_path):
    ends = processes(tmp_path, [(0, 2, []), (0, 2, [])])
    for code, err, _ in ends:
        assert code == 2 and "two processes were started with --process-id 0" in err, err


def test_a_wrong_process_count_stops_both(tmp_path):
    ends = processes(tmp_path, [(0, 2, []), (1, 3, [])])
    for code, err, _ in ends:
        assert code == 2 and "--num-processes 3, process 0 with 2" in err, err


def test_a_missing_process_ends_the_wait(tmp_path):
    ((code, err, _),) = processes(tmp_path, [(0, 2, [])])
    assert code == 2 and "for process(es) 1 of 2, which did not come" in err, err


def test_a_taken_coordinator_port_stops_both(tmp_path):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        ends = processes(tmp_path, [(0, 2, []), (1, 2, [])], port=taken.getsockname()[1])
    (c0, e0, _), (c1, e1, _) = ends
    assert c0 == 2 and "is taken on this host" in e0, e0
    assert c1 == 2 and "no fpijax process 0 answered" in e1, e1


def test_each_fact_is_compared_and_named():
    from fpijax.batch._distributed import _disagreement

    facts = {
        "config hash": "a" * 64,
        "fpijax source": "b" * 64,
        "XLA_FLAGS": "",
        "JAX_* environment": "{}",
        "cpu": "x86_64 flags : fpu sse2 avx2",
        "compile options": "{}",
    }
    mine = {"process_id": 0, "num_processes": 2, "facts": facts}
    assert _disagreement(mine, {**mine, "process_id": 1}, {}) is None
    for name, value, said in [
        (
            "config hash",
            "c" * 64,
            "its config hash is 'cccccccccccc…', process 0's 'aaaaaaaaaaaa…'",
        ),
        ("fpijax source", "d" * 64, "in the fpijax source"),
        ("XLA_FLAGS", "--xla_cpu_use_thunk_runtime=false", "its XLA_FLAGS is '--xla_cpu_use"),
        ("JAX_* environment", '{"JAX_ENABLE_X64": "0"}', "JAX_ENABLE_X64"),
        ("cpu", "x86_64 flags : fpu sse2 avx512f", "without avx2 and with avx512f"),
        ("compile options", '{"xla_cpu_prefer_vector_width": 512}', "the XLA options"),
    ]:
        theirs = {**mine, "process_id": 1, "facts": {**facts, name: value}}
        assert said in _disagreement(mine, theirs, {}), name
    assert "--process-id 1" in _disagreement(mine, {**mine, "process_id": 1}, {1: None})
    assert "allowed: 0 to 1" in _disagreement(mine, {**mine, "process_id": 5}, {})
