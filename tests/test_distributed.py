"""Two processes on 127.0.0.1 (jax.distributed, a global mesh) give one process's result;
a process that dies, is stopped or is interrupted stops the others with a message, within
the peer timeout, and the directory resumes to the uninterrupted result."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fpijax._errors import ConfigError
from fpijax.batch._distributed import (
    DEFAULT_PEER_TIMEOUT,
    PEER_TIMEOUT_ENV,
    check_flags,
    cluster_environment,
    jax_timeouts,
    resolve_peer_timeout,
)

REPO = Path(__file__).resolve().parents[1]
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


def finish_all(procs, timeout):
    """(stdout, stderr) of every process, each asserted to exit 0; bounded: a process still
    running after ``timeout`` s is killed, and nothing outlives the test."""
    outputs = []
    try:
        for p in procs:
            outputs.append(p.communicate(timeout=timeout))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    for p, (_, stderr) in zip(procs, outputs):
        assert p.returncode == 0, stderr
    return outputs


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
    outputs = finish_all(procs, timeout=150)
    assert "on 2 processes" in outputs[0][0] and "process 1 of 2" in outputs[1][0]

    want, got = summary(one), summary(two)
    assert set(got) == set(want)
    for name, value in want.items():  # bitwise: one code path serves every layout
        np.testing.assert_array_equal(got[name], value, err_msg=name)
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


def test_peer_timeout_from_the_argument_the_environment_or_the_default(monkeypatch):
    monkeypatch.delenv(PEER_TIMEOUT_ENV, raising=False)
    assert resolve_peer_timeout() == DEFAULT_PEER_TIMEOUT == 60
    monkeypatch.setenv(PEER_TIMEOUT_ENV, "7.5")
    assert resolve_peer_timeout() == 7.5 and resolve_peer_timeout(3) == 3.0
    for bad in ("0", "-1", "nan", "inf", "soon", "1e9"):
        monkeypatch.setenv(PEER_TIMEOUT_ENV, bad)
        with pytest.raises(ConfigError, match=PEER_TIMEOUT_ENV):
            resolve_peer_timeout()
    for bad in (0, -2.0, float("nan"), True, "5"):
        with pytest.raises(ConfigError, match="--peer-timeout"):
            resolve_peer_timeout(bad)
    # JAX's own detection (which aborts) waits longer than the peer watch.
    limits = jax_timeouts(60)
    assert limits["heartbeat_timeout_seconds"] > 60 and limits["shutdown_timeout_seconds"] > 60


# 41 points + the floor point in chunks of 2, in lockstep over two processes: 21 chunks.
LONG = [
    "sweep",
    "sweeps/m2.yaml",
    "--set",
    "simulation.t_end=1",
    "--set",
    "sweep.plant.m2={start: 0.5, stop: 2.0, num: 41}",
    "--batch-size",
    "2",
]


def two_processes(out, env, args=LONG, hold=None):
    """Two CLI processes of one sweep; with ``hold`` = (i, where), process i runs held at
    ``where`` (tests/held_cli.py: it prints "held" there and waits for a signal)."""
    cmd = [
        *args,
        "--devices",
        "1",
        "--out",
        str(out),
        "--coordinator",
        f"127.0.0.1:{free_port()}",
        "--num-processes",
        "2",
    ]
    procs = []
    for i in (0, 1):
        held = hold is not None and hold[0] == i
        launcher = ["tests/held_cli.py", hold[1]] if held else ["-m", "fpijax.cli"]
        procs.append(
            subprocess.Popen(
                [sys.executable, *launcher, *cmd, "--process-id", str(i)],
                cwd=REPO,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
        )
    return procs


def hit_after_first_chunk(out, env, victim, signum):
    """Start two processes, process ``victim`` held once its first chunk is done; send it
    ``signum`` there. Return (survivor's exit code, its stderr, seconds from the signal to
    its exit)."""
    procs = two_processes(out, env, hold=(victim, "chunks=1"))
    survivor = procs[1 - victim]
    try:
        held = any(line.strip() == "held" for line in procs[victim].stdout)
        assert held and survivor.poll() is None, [p.communicate() for p in procs]
        procs[victim].send_signal(signum)
        hit = time.monotonic()
        _, err = survivor.communicate(timeout=120)
        return survivor.returncode, err, time.monotonic() - hit
    finally:
        for p in procs:  # bounded: nothing outlives the test
            if p.poll() is None:
                p.kill()
            p.communicate(timeout=30)


def assert_clean_stop(code, err):
    assert code == 1, err
    assert "fpijax: error: process" in err and "--resume" in err, err
    for noise in ("Traceback", "Check failure", "Terminating process", "SIGABRT"):
        assert noise not in err, err


@pytest.mark.parametrize("victim", [1, 0], ids=["worker-killed", "coordinator-killed"])
def test_a_killed_process_stops_the_other_with_a_message(tmp_path, victim):
    # A peer timeout far past the 120 s hang bound of hit_after_first_chunk: a survivor that
    # waited for the watch would time out there, so "at once" reads no clock.
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache"), PEER_TIMEOUT_ENV: "600"}
    out = tmp_path / "two"
    code, err, _ = hit_after_first_chunk(out, env, victim, signal.SIGKILL)
    assert_clean_stop(code, err)
    assert "a computation shared with the other processes failed" in err
    assert "has not answered" not in err, err  # the failed computation stopped it, not the watch
    assert (out / "chunks" / "plan.json").exists() and not (out / "manifest.json").exists()
    if victim == 0:
        return
    # The directory resumes (here on one process) to the uninterrupted result.
    one = tmp_path / "one"
    for args in (["--out", str(one)], ["--out", str(out), "--resume"]):
        proc = subprocess.run(
            [sys.executable, "-m", "fpijax.cli", *LONG, "--devices", "2", *args],
            capture_output=True,
            text=True,
            timeout=180,
            env=env,
        )
        assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "manifest.json").read_text())["resumed_chunks"] >= 1
    want, got = summary(one), summary(out)
    for name, value in want.items():
        np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=0, err_msg=name)


@pytest.mark.slow  # about 25 s on two loaded cores
@pytest.mark.parametrize(
    "signum, words",
    [
        (signal.SIGSTOP, ["process 1 has not answered for 4 s", PEER_TIMEOUT_ENV]),
        (signal.SIGINT, ["process 1 stopped (interrupted (Ctrl-C))"]),
    ],
    ids=["stopped", "interrupted"],
)
def test_a_silent_or_interrupted_process_stops_the_other_within_the_peer_timeout(
    tmp_path, signum, words
):
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache"), PEER_TIMEOUT_ENV: "4"}
    out = tmp_path / "two"
    code, err, seconds = hit_after_first_chunk(out, env, 1, signum)
    assert_clean_stop(code, err)
    # No upper wall time: hit_after_first_chunk's 120 s is the hang bound.
    if signum == signal.SIGSTOP:
        assert any(w in err for w in words), err  # the watch, not a failed computation
        # The watch waits its 4 s (less one heartbeat): a lower bound load cannot break.
        assert seconds > 3.5, seconds
    else:
        # The interrupted process says why (or its end breaks the shared computation).
        assert words[0] in err or "a computation shared" in err, err
    assert (out / "chunks" / "plan.json").exists()


JOIN = """
import sys, time
from fpijax.batch import _distributed as d
me, port, work = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
d.initialize(f"127.0.0.1:{port}", 2, me, timeout_s=float(sys.argv[4]))
print("joined", flush=True)
time.sleep(work)  # process 0: writing the results, long after process 1 is done
print("done", flush=True)
"""


def join(me, port, work, timeout_s=60, env=None):
    return subprocess.Popen(
        [sys.executable, "-c", JOIN, str(me), str(port), str(work), str(timeout_s)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


@pytest.mark.parametrize("kill_the_finished_one", [False, True], ids=["clean", "killed"])
def test_process_0_may_work_long_after_the_others_are_done(tmp_path, kill_the_finished_one):
    """The others wait, still beating, for process 0's end: a peer timeout of 2 s does not
    cut a 6 s write short; nor does the death of a process that had finished its part."""
    env = {**os.environ, PEER_TIMEOUT_ENV: "2"}
    port = free_port()
    procs = [join(0, port, 6, env=env), join(1, port, 0, env=env)]
    try:
        if kill_the_finished_one:
            assert procs[1].stdout.readline().strip() == "joined"
            assert procs[1].stdout.readline().strip() == "done"
            time.sleep(0.5)  # now waiting for process 0, in its exit
            procs[1].kill()
        out, err = procs[0].communicate(timeout=120)
        assert procs[0].returncode == 0, err
        assert out.split() == ["joined", "done"]
        if kill_the_finished_one:
            assert "process 1 stopped after it had finished its part" in err, err
        else:
            assert procs[1].wait(timeout=60) == 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.communicate(timeout=30)


def test_a_process_left_alone_at_the_start_stops_with_a_message():
    proc = join(0, free_port(), 0, timeout_s=3)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and not out
    assert "not every process joined the multi-process runtime" in err and "3 s" in err, err
    assert "Check failure" not in err and "Traceback" not in err
