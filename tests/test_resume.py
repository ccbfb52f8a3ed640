"""Resumable sweeps: chunk files, SIGKILL then --resume, refusals of a changed config."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import fpijax
from fpijax.io._config import load_config
from fpijax.batch._resume import CHUNKS_DIR, PLAN_FILE, ChunkStore, config_hash
from fpijax.batch._sweep import SUMMARY_NAMES

# 41 grid points + the floor point in chunks of 2: 21 chunk files, each a few tens of ms.
KILLABLE = [
    "sweeps/m2.yaml",
    "--set",
    "simulation.t_end=8",
    "--set",
    "sweep.plant.m2={start: 0.5, stop: 2.0, num: 41}",
    "--batch-size",
    "2",
]
CHUNKS = 21


def cli(*args, env=None, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "sweep", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def arrays(path):
    with np.load(path / "summary.npz") as data:
        return {k: data[k] for k in data.files}


def chunk_files(out):
    folder = out / CHUNKS_DIR
    return [p for p in folder.glob("*.npz")] if folder.is_dir() else []


@pytest.fixture
def env(tmp_path):
    return {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache")}


def test_sigkilled_sweep_resumes_to_the_uninterrupted_result(tmp_path, env):
    ref, out = tmp_path / "ref", tmp_path / "out"
    proc = cli(*KILLABLE, "--out", str(ref), env=env)
    assert proc.returncode == 0, proc.stderr
    assert not (ref / CHUNKS_DIR).exists()  # merged, then removed

    victim = subprocess.Popen(
        [sys.executable, "-m", "fpijax.cli", "sweep", *KILLABLE, "--out", str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 90
        while not chunk_files(out) and victim.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        victim.send_signal(signal.SIGKILL)
    finally:
        victim.kill()
        victim.wait(timeout=30)
    finished = len(chunk_files(out))
    assert 1 <= finished < CHUNKS, finished
    assert (out / CHUNKS_DIR / PLAN_FILE).exists()
    assert not (out / "summary.npz").exists() and not (out / "manifest.json").exists()

    again = cli(*KILLABLE, "--out", str(out), env=env)  # without --resume: refused
    assert again.returncode == 2 and "--resume" in again.stderr
    assert len(chunk_files(out)) == finished

    proc = cli(*KILLABLE, "--out", str(out), "--resume", env=env)
    assert proc.returncode == 0, proc.stderr
    assert "resumed" in proc.stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["resumed_chunks"] == finished and manifest["chunks"] == CHUNKS
    assert manifest["processes"][0]["chunks"] == CHUNKS - manifest["resumed_chunks"]
    assert not (out / CHUNKS_DIR).exists()
    want, got = arrays(ref), arrays(out)
    assert set(got) == set(want)
    for name, value in want.items():
        np.testing.assert_array_equal(got[name], value, err_msg=name)
    assert json.loads((ref / "manifest.json").read_text())["floor"] == manifest["floor"]

    done = cli(*KILLABLE, "--out", str(out), "--resume", env=env)
    assert done.returncode == 0 and "already complete" in done.stdout


def test_resume_with_a_changed_config_is_refused(tmp_path):
    out = tmp_path / "out"
    cfg = load_config("sweeps/m2.yaml", {"simulation.t_end": 0.5})
    store = ChunkStore.open(out, cfg)
    batch, done = store.begin(62, 8, SUMMARY_NAMES)  # an interrupted sweep: plan + one chunk
    assert (batch, done) == (8, [])
    store.save(0, 8, {n: np.zeros(8) for n in SUMMARY_NAMES})
    plan = json.loads((out / CHUNKS_DIR / PLAN_FILE).read_text())
    assert plan["config_hash"] == config_hash(cfg) and plan["grid_size"] == 61
    assert plan["points"] == 62 and plan["batch_size"] == 8 and plan["chunks"] == 8
    before = sorted(p.name for p in (out / CHUNKS_DIR).iterdir())

    proc = cli(
        "sweeps/m2.yaml",
        "--set",
        "simulation.t_end=0.5",
        "--set",
        "plant.m1=1.1",
        "--out",
        str(out),
        "--resume",
        timeout=60,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "different config" in proc.stderr and "--force" in proc.stderr, proc.stderr
    assert sorted(p.name for p in (out / CHUNKS_DIR).iterdir()) == before

    proc = cli("sweeps/m2.yaml", "--out", str(out), "--resume", "--force", timeout=60)
    assert proc.returncode == 2 and "exclude each other" in proc.stderr
    # The same config is accepted: its finished chunk is found again.
    assert ChunkStore.open(out, cfg, resume=True).begin(62, 4, SUMMARY_NAMES) == (8, [(0, 8)])


def test_resume_refuses_a_directory_without_a_sweep_and_a_finished_one_of_another(tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    cfg = load_config("sweeps/m2.yaml")
    with pytest.raises(fpijax.io._results.ResultsError, match="nothing to resume"):
        ChunkStore.open(other, cfg, resume=True)
    done = tmp_path / "done"
    done.mkdir()
    (done / "manifest.json").write_text(json.dumps({"config_hash": "0" * 64}))
    with pytest.raises(fpijax.io._results.ResultsError, match="different config"):
        ChunkStore.open(done, cfg, resume=True)
    fresh = ChunkStore.open(tmp_path / "new", cfg, resume=True)  # nothing there: a fresh start
    assert not fresh.resuming and not fresh.complete


def test_a_resumed_store_skips_finished_chunks_in_process(tmp_path):
    cfg = {
        "name": "t",
        "simulation": {"t_end": 0.3},
        "sweep": {"plant.m2": {"start": 0.6, "stop": 1.4, "num": 5}},
    }
    out = tmp_path / "out"
    first = fpijax.sweep(cfg, batch_size=2, store=ChunkStore.open(out, load_config(cfg)))
    names = sorted(p.name for p in chunk_files(out))
    assert names == ["0-2.npz", "2-4.npz", "4-6.npz"]  # 5 points + the floor point
    (out / CHUNKS_DIR / "2-4.npz").unlink()
    (out / CHUNKS_DIR / ".4-6.npz.junk.tmp").write_bytes(b"half")  # as a SIGKILL leaves it
    store = ChunkStore.open(out, load_config(cfg), resume=True)
    again = fpijax.sweep(cfg, batch_size=4, store=store)  # the plan's chunks of 2 win
    assert again.manifest["resumed_chunks"] == 2 and again.manifest["batch_size"] == 2
    assert again.manifest["processes"][0]["chunks"] == 1
    assert not any(p.name.endswith(".tmp") for p in (out / CHUNKS_DIR).iterdir())
    for name in SUMMARY_NAMES:
        np.testing.assert_array_equal(again.summary[name], first.summary[name])
    assert again.floor == first.floor
