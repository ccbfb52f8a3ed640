"""Two processes on 127.0.0.1 (jax.distributed, a global mesh) give one process's result."""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

from fpijax.io._config import ConfigError
from fpijax.batch._distributed import check_flags, cluster_environment

SWEEP = [
    "sweep",
    "sweeps/m2.yaml",
    "--set",
    "simulation.t_end=0.5",
    "--set",
    "sweep.plant.m2={start: 0.5, stop: 2.0, num: 13}",
    "--batch-size",
    "4",
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def summary(path):
    with np.load(path / "summary.npz") as data:
        return {k: data[k] for k in data.files}


def test_two_local_processes_equal_one(tmp_path):
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache")}
    one, two = tmp_path / "one", tmp_path / "two"
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", *SWEEP, "--devices", "2", "--out", str(one)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr

    port = free_port()
    cmd = [
        sys.executable,
        "-m",
        "fpijax.cli",
        *SWEEP,
        "--devices",
        "1",
        "--out",
        str(two),
        "--coordinator",
        f"127.0.0.1:{port}",
        "--num-processes",
        "2",
    ]
    procs = [
        subprocess.Popen(
            [*cmd, "--process-id", str(i)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for i in (0, 1)
    ]
    outputs = []
    try:
        for p in procs:
            outputs.append(p.communicate(timeout=150))
    finally:
        for p in procs:  # bounded: nothing outlives the test
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    for p, (_, stderr) in zip(procs, outputs):
        assert p.returncode == 0, stderr
    assert "on 2 processes" in outputs[0][0] and "process 1 of 2" in outputs[1][0]

    want, got = summary(one), summary(two)
    assert set(got) == set(want)
    for name, value in want.items():
        np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=0, err_msg=name)
    manifest = json.loads((two / "manifest.json").read_text())
    assert manifest["process_count"] == 2 and manifest["device_count"] == 2
    assert [p["process_id"] for p in manifest["processes"]] == [0, 1]
    for p in manifest["processes"]:
        assert p["chunks"] == manifest["chunks"] == 4  # 14 points in chunks of 4
        assert p["compile_seconds"] > 0 and p["wall_seconds"] >= p["run_seconds"] > 0
    assert not (two / "chunks").exists()


@pytest.mark.parametrize(
    "flags, words",
    [
        (("127.0.0.1:1234", None, None), ["go together", "--coordinator"]),
        (("127.0.0.1", 2, 0), ["HOST:PORT"]),
        (("127.0.0.1:1234", 2, 2), ["--process-id", "0 to 1"]),
        (("127.0.0.1:1234", 0, 0), ["--num-processes", ">= 1"]),
    ],
)
def test_bad_process_flags_are_refused(flags, words):
    with pytest.raises(ConfigError) as info:
        check_flags(*flags)
    for word in words:
        assert word in str(info.value)


def test_bad_process_flags_exit_2_before_jax_starts(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fpijax.cli",
            *SWEEP,
            "--out",
            str(tmp_path / "x"),
            "--num-processes",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "go together" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x").exists()


def test_cluster_environment_detection(monkeypatch):
    for name in ("SLURM_NTASKS", "SLURM_STEP_NODELIST", "SLURM_PROCID", "OMPI_COMM_WORLD_SIZE"):
        monkeypatch.delenv(name, raising=False)
    assert cluster_environment() is None
    monkeypatch.setenv("SLURM_NTASKS", "4")  # an sbatch script itself: no job step yet
    assert cluster_environment() is None
    monkeypatch.setenv("SLURM_STEP_NODELIST", "node[001-004]")
    monkeypatch.setenv("SLURM_PROCID", "0")
    assert cluster_environment() == "SLURM"
    monkeypatch.setenv("SLURM_NTASKS", "1")
    assert cluster_environment() is None
    monkeypatch.setenv("OMPI_COMM_WORLD_SIZE", "2")
    assert cluster_environment() == "Open MPI"
