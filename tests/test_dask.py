"""Sweeps on Dask: one chunk per task, the driver alone writing the directory, bitwise the
in-process sweep whatever the cluster; and what happens when the cluster fails.

Every process runs on 127.0.0.1 and every wait is bounded (a hang fails the test, never a
speed). The fast subset (unmarked) is small: the old flags, cluster variables in one
process, and a LocalCluster of 2 workers against the in-process sweep. The rest starts
separate `dask scheduler` and `dask worker` processes and kills them; it is marked slow.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
GRID = "sweep.plant.m2={start: 0.5, stop: 2.0, num: 12}"
SMALL = ["sweep", "sweeps/m2.yaml", "--set", "simulation.t_end=0.1", "--set", GRID]
# Enough chunks that a kill lands mid-sweep: 40 points in chunks of 2 (each a task).
LONG = ["sweep", "sweeps/m2.yaml", "--set", "simulation.t_end=0.3", "--set",
        "sweep.plant.m2={start: 0.5, stop: 2.0, num: 40}", "--batch-size", "2"]
BOUND = 300  # seconds: a hang bound for one command, not a speed


def cli(args, env=None, timeout=BOUND):
    return subprocess.run([sys.executable, "-m", "fpijax.cli", *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)


def start_cli(args, env=None):
    return subprocess.Popen([sys.executable, "-m", "fpijax.cli", *args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def summary(path):
    with np.load(path / "summary.npz") as data:
        return {k: data[k] for k in data.files}


def assert_bitwise(got, want):
    assert set(got) == set(want)
    for name, value in want.items():  # NaN equal to NaN: diverged points hold NaN
        assert np.array_equal(got[name], value, equal_nan=True), name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Where the in-process sweeps of SMALL and LONG (one device) go: each is computed once,
    when a test first asks for it (:func:`reference_of`)."""
    base = tmp_path_factory.mktemp("reference")
    return {name: base / name for name in ("small", "long")}


def reference_of(reference, name):
    path = reference[name]
    if not (path / "summary.npz").exists():
        args = SMALL if name == "small" else LONG
        done = cli([*args, "--devices", "1", "--out", str(path)])
        assert done.returncode == 0, done.stderr
    return summary(path)


# -- the fast subset ----------------------------------------------------------------------


@pytest.mark.parametrize("flag", ["--coordinator", "--num-processes", "--process-id",
                                  "--peer-timeout"])
def test_the_lockstep_flags_are_refused_naming_what_to_use(flag, capsys):
    from fpijax.cli import main
    from fpijax.cli._removed import REMOVED

    with pytest.raises(SystemExit) as stop:
        main(["sweep", "sweeps/m2.yaml", flag, "1"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err and REMOVED[flag] in err


CLUSTER_VARIABLES = {
    # an srun task's whole set, as for a 2-task step
    "slurm-complete": {"SLURM_JOB_ID": "77", "SLURM_STEP_ID": "0", "SLURM_NTASKS": "2",
                       "SLURM_PROCID": "0", "SLURM_LOCALID": "0", "SLURM_NODELIST": "n[1-2]",
                       "SLURM_STEP_NODELIST": "n[1-2]", "SLURM_NNODES": "2"},
    # a partial set (no SLURM_LOCALID), and Open MPI's rank variables alone
    "slurm-partial": {"SLURM_JOB_ID": "77", "SLURM_NTASKS": "2", "SLURM_PROCID": "1"},
    "ompi": {"OMPI_COMM_WORLD_SIZE": "2", "OMPI_COMM_WORLD_RANK": "0",
             "OMPI_COMM_WORLD_LOCAL_RANK": "0"},
    # stale: left from a job that ended, pointing at nodes that are gone
    "stale": {"SLURM_JOB_ID": "1", "SLURM_NTASKS": "64", "SLURM_PROCID": "63",
              "SLURM_LOCALID": "7", "SLURM_STEP_NODELIST": "gone[001-064]",
              "OMPI_COMM_WORLD_SIZE": "8", "OMPI_COMM_WORLD_RANK": "3"},
}


@pytest.mark.parametrize("case", [
    "slurm-complete",
    *[pytest.param(c, marks=pytest.mark.slow) for c in ("slurm-partial", "ompi", "stale")],
])
def test_cluster_variables_never_make_one_process_wait_or_fail(case, tmp_path, reference):
    """A single process in a job step's environment sweeps on its own: no wait for peers
    that never come, no error naming flags the user never gave; the same bits."""
    env = {**os.environ, **CLUSTER_VARIABLES[case]}
    done = cli([*SMALL, "--out", str(tmp_path / "out")], env=env, timeout=240)
    assert done.returncode == 0, done.stderr
    assert_bitwise(summary(tmp_path / "out"), reference_of(reference, "small"))


def readme_local_command() -> list[str]:
    """The README cluster section's one-machine command, as written there."""
    text = (REPO / "README.md").read_text()
    lines = [line.strip() for line in text.splitlines()
             if line.strip().startswith("fpijax sweep") and "--workers" in line]
    assert lines, "the README's cluster section shows fpijax sweep ... --workers N"
    return lines[0].split("#")[0].split()


def test_the_readme_local_cluster_equals_the_in_process_sweep(tmp_path, reference):
    """The README's `fpijax sweep CONFIG --workers 2` (2 worker processes, 1 device each),
    on a small grid: bitwise the in-process sweep; the cluster it started is gone after."""
    words = readme_local_command()
    assert words[:2] == ["fpijax", "sweep"] and "--workers" in words
    config = words[2]
    out = tmp_path / "out"
    done = cli([*words[1:], "--set", "simulation.t_end=0.1", "--set", GRID,
                "--batch-size", "4", "--out", str(out)])
    assert done.returncode == 0, done.stderr
    assert "PrecisionWarning" not in done.stderr  # a worker switches x64 on without a note
    if config == "sweeps/m2.yaml":
        assert_bitwise(summary(out), reference_of(reference, "small"))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["executor"] == "dask"
    assert sum(p["chunks"] for p in manifest["processes"]) == manifest["chunks"]
    assert not (out / "chunks").exists()


def test_distributeds_slip_on_ctrl_c_is_dropped_from_the_log_and_nothing_else():
    """Ctrl-C landing in a Client call before its coroutine started makes distributed's
    ``sync`` log a NameError traceback (its ``cancel`` reads an unbound variable); the
    driver stops cleanly anyway, so the CLI drops that record, and only that one. The slip is
    reproduced here for real: the loop thread is held busy, then SIGINT reaches the waiting
    main thread."""
    import logging
    import threading
    from contextlib import nullcontext

    from distributed.utils import LoopRunner, sync

    from fpijax.batch._dask import _noise_dropped

    log = logging.getLogger("tornado.application")
    records = []
    kept = logging.Handler()
    kept.emit = records.append
    log.addHandler(kept)
    runner = LoopRunner(asynchronous=False)
    runner.start()
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    gate = threading.Event()
    try:
        got = {}
        for dropped in (False, True):
            records.clear()
            gate, drained = threading.Event(), threading.Event()
            runner.loop.add_callback(gate.wait)  # sync's coroutine cannot start yet
            main = threading.get_ident()
            threading.Timer(0.5, signal.pthread_kill, (main, signal.SIGINT)).start()

            async def work():
                return 1

            with _noise_dropped() if dropped else nullcontext():
                with pytest.raises(KeyboardInterrupt):
                    sync(runner.loop, work)
                gate.set()
                # after the callbacks queued so far, and those they queue in turn
                runner.loop.add_callback(runner.loop.add_callback, drained.set)
                assert drained.wait(10)
                log.error("another error", exc_info=ValueError("kept"))
            got[dropped] = [r.exc_info[0] for r in records if r.exc_info]
    finally:
        gate.set()  # never leave the loop thread held, whatever failed
        signal.signal(signal.SIGINT, previous)
        log.removeHandler(kept)
        runner.stop()
    assert got[False] == [NameError, ValueError]  # the slip happens without the filter
    assert got[True] == [ValueError]  # only the slip is dropped


def test_a_client_closed_after_its_scheduler_is_gone_logs_no_cancelled_traceback():
    """Closing a client cancels its reconnect to a lost scheduler, and distributed logs that
    CancelledError with a traceback; fpijax says "lost the Dask scheduler" itself, so that
    record is dropped from the client's log. Any other error there stays."""
    import asyncio
    import logging

    from fpijax.batch._dask import _noise_dropped

    log = logging.getLogger("distributed.client")
    seen = []
    handler = logging.Handler()
    handler.emit = seen.append
    log.addHandler(handler)
    try:
        with _noise_dropped():
            for exc in (asyncio.CancelledError(), OSError("kept")):
                try:
                    raise exc
                except BaseException:
                    log.exception("")
        log.exception("", exc_info=asyncio.CancelledError())  # outside: not filtered
    finally:
        log.removeHandler(handler)
    assert [type(r.exc_info[1]) for r in seen] == [OSError, asyncio.CancelledError]


# -- a cluster of separate processes (slow) -------------------------------------------------


class Cluster:
    """A `dask scheduler` and `dask worker` processes, each started as its own command."""

    def __init__(self, tmp_path: Path):
        self.tmp, self.workers, self.n = tmp_path, [], 0
        self.file = tmp_path / f"scheduler-{time.monotonic_ns()}.json"
        self.scheduler = subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(self.file)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start in 60 s"
            time.sleep(0.2)
        self.address = json.loads(self.file.read_text())["address"]

    def add_worker(self, env=None, slow=False):
        """Start a `dask worker` (``slow``: each chunk waits 2 s first, tests/slow_tasks.py)."""
        preload = ["--preload", str(REPO / "tests" / "slow_tasks.py")] if slow else []
        proc = subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", "--scheduler-file", str(self.file),
             "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
             "--name", f"w{self.n}", *preload],
            env={**os.environ, **(env or {})}, cwd=self.tmp,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.n += 1
        self.workers.append(proc)
        return proc

    def wait_for_workers(self, n, timeout=60):
        from distributed import Client

        with Client(self.address, timeout=30) as client:
            client.wait_for_workers(n, timeout=timeout)

    def stop(self):
        for proc in [*self.workers, self.scheduler]:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=30)


def addresses(c: Cluster) -> set[str]:
    """The addresses of the workers the scheduler knows now."""
    from distributed import Client

    with Client(c.address, timeout=30) as client:
        return set(client.scheduler_info()["workers"])


@pytest.fixture
def cluster(tmp_path):
    made = []

    def make():
        made.append(Cluster(tmp_path))
        return made[-1]

    yield make
    for c in made:
        c.stop()


def wait_for_chunks(out: Path, n: int, proc, timeout=BOUND):
    """Until ``n`` chunk files are saved (the sweep is under way)."""
    deadline = time.monotonic() + timeout
    while len(list((out / "chunks").glob("*-*.npz"))) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no chunk saved in time"
        time.sleep(0.1)


@pytest.mark.slow
def test_scheduler_and_workers_as_separate_commands_one_with_two_devices(tmp_path, cluster,
                                                                          reference):
    """The shape a cluster uses: a scheduler and workers started apart, workers of 2
    devices each (XLA_FLAGS in their environment); bitwise the in-process sweep."""
    flags = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    c = cluster()
    # XLA_FLAGS is compared with the driver's: the driver and both workers share it, and
    # each worker splits its chunks over its 2 devices.
    c.add_worker(env=flags)
    c.add_worker(env=flags)
    c.wait_for_workers(2)
    out = tmp_path / "out"
    done = cli([*SMALL, "--batch-size", "4", "--scheduler", c.address, "--out", str(out)],
               env={**os.environ, **flags})
    assert done.returncode == 0, done.stderr
    assert_bitwise(summary(out), reference_of(reference, "small"))
    records = json.loads((out / "manifest.json").read_text())["processes"]
    assert {p["devices"] for p in records} == {2}
    assert len(records) == 2


@pytest.mark.slow
def test_a_killed_worker_loses_only_its_task_and_a_new_worker_takes_tasks(tmp_path, cluster,
                                                                         reference):
    c = cluster()
    c.add_worker(slow=True)
    c.add_worker(slow=True)
    c.wait_for_workers(2)
    out = tmp_path / "out"
    driver = start_cli([*LONG, "--scheduler", c.address, "--out", str(out)])
    try:
        wait_for_chunks(out, 2, driver)
        first = addresses(c)
        c.workers[0].send_signal(signal.SIGKILL)
        c.add_worker(slow=True)  # joins mid-sweep
        c.wait_for_workers(2)
        # Then the other first worker goes too: what is left can only finish on the
        # newcomer (each chunk takes 2 s there, so plenty is left).
        c.workers[1].send_signal(signal.SIGKILL)
        _, err = driver.communicate(timeout=BOUND)
    finally:
        if driver.poll() is None:
            driver.kill()
    assert driver.returncode == 0, err
    assert_bitwise(summary(out), reference_of(reference, "long"))
    workers = {p["worker"] for p in json.loads((out / "manifest.json").read_text())["processes"]}
    assert len(workers) >= 2 and any(w not in first for w in workers)  # the newcomer's


@pytest.mark.slow
def test_a_killed_scheduler_stops_the_driver_and_resume_finishes_on_a_new_cluster(
    tmp_path, cluster, reference
):
    from fpijax.batch._dask import SCHEDULER_GRACE

    c = cluster()
    c.add_worker(slow=True)
    c.wait_for_workers(1)
    out = tmp_path / "out"
    driver = start_cli([*LONG, "--scheduler", c.address, "--out", str(out)])
    try:
        wait_for_chunks(out, 2, driver)
        c.scheduler.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        _, err = driver.communicate(timeout=BOUND)
        stopped = time.monotonic() - killed
    finally:
        if driver.poll() is None:
            driver.kill()
    # The stated bound: the grace for a reconnect, plus polling and closing the client.
    assert driver.returncode == 1 and stopped < SCHEDULER_GRACE + 60, (stopped, err)
    assert "lost the Dask scheduler" in err and "--resume" in err and "Traceback" not in err
    assert not (out / "summary.npz").exists() and list((out / "chunks").glob("*.npz"))
    c.stop()
    fresh = cluster()
    fresh.add_worker()
    fresh.wait_for_workers(1)
    done = cli([*LONG, "--scheduler", fresh.address, "--out", str(out), "--resume"])
    assert done.returncode == 0, done.stderr
    assert "resuming" in done.stdout
    assert_bitwise(summary(out), reference_of(reference, "long"))


@pytest.mark.slow
def test_a_worker_that_disagrees_is_refused_naming_both_values(tmp_path, cluster):
    c = cluster()
    c.add_worker(env={"JAX_NUMPY_RANK_PROMOTION": "warn"})
    c.wait_for_workers(1)
    out = tmp_path / "out"
    done = cli([*SMALL, "--scheduler", c.address, "--out", str(out)])
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert "JAX_* environment" in done.stderr and "JAX_NUMPY_RANK_PROMOTION" in done.stderr
    assert not (out / "summary.npz").exists()


def pendulum_source() -> str:
    """The README's pendulum declaration (its block up to the definition), as source."""
    import ast

    sys.path.insert(0, str(REPO / "tests"))
    from readme_example import example_source

    text = example_source()
    kept = []
    for node in ast.parse(text).body:
        kept.append(ast.get_source_segment(text, node))
        names = {t.id for t in getattr(node, "targets", []) if hasattr(t, "id")}
        if "pendulum" in names:
            return "\n".join(kept) + "\n"
    raise AssertionError("the README's example defines no `pendulum`")


DRIVER = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[3])
if sys.argv[1] == "module":
    from my_pendulum import pendulum   # importable here only
else:
    exec(open(sys.argv[2]).read())     # declared in __main__: shipped by value
from distributed import Client
import fpijax
from fpijax._errors import DistributedError

if __name__ == "__main__":
    config = {"plant": {"type": pendulum}, "simulation": {"t_end": 0.3},
              "sweep": {"plant.m": {"start": 0.5, "stop": 1.5, "num": 6}}}
    with Client(sys.argv[4], timeout=30) as client:
        try:
            got = fpijax.sweep(config, client=client, batch_size=2)
        except DistributedError as exc:
            print("REFUSED", exc)
            sys.exit(3)
    want = fpijax.sweep(config, devices=1)
    for k, v in want.summary.items():
        assert np.array_equal(got.summary[k], v, equal_nan=True), k
    print("BITWISE", len(want.summary))
"""


@pytest.mark.slow
def test_a_user_plant_ships_by_value_and_one_only_the_driver_imports_is_refused(tmp_path,
                                                                                 cluster):
    c = cluster()
    c.add_worker()
    c.wait_for_workers(1)
    lib = tmp_path / "driver_only"
    lib.mkdir()
    source = pendulum_source()
    (lib / "my_pendulum.py").write_text(source)
    (tmp_path / "pendulum_main.py").write_text(source)
    script = tmp_path / "drive.py"
    script.write_text(DRIVER)

    def drive(mode):
        return subprocess.run([sys.executable, str(script), mode,
                               str(tmp_path / "pendulum_main.py"), str(lib), c.address],
                              capture_output=True, text=True, timeout=BOUND, cwd=tmp_path)

    shipped = drive("main")
    assert shipped.returncode == 0 and "BITWISE" in shipped.stdout, shipped.stderr
    refused = drive("module")
    assert refused.returncode == 3, refused.stderr
    assert "cannot load the sweep's declarations" in refused.stdout
    assert "my_pendulum" in refused.stdout


@pytest.mark.slow
def test_sigterm_and_sigint_leave_the_directory_resumable_and_stop_the_cluster(tmp_path,
                                                                              reference):
    import psutil

    for signum in (signal.SIGTERM, signal.SIGINT):
        out = tmp_path / f"out-{signum}"
        driver = start_cli([*LONG, "--workers", "2", "--out", str(out)])
        try:
            wait_for_chunks(out, 2, driver)
            children = psutil.Process(driver.pid).children(recursive=True)
            driver.send_signal(signum)
            _, err = driver.communicate(timeout=120)
        finally:
            if driver.poll() is None:
                driver.kill()
        assert driver.returncode == 128 + signum, err
        assert "--resume" in err and "Traceback" not in err, err
        _, alive = psutil.wait_procs(children, timeout=60)
        assert alive == []  # the LocalCluster's workers are stopped
        assert not (out / "summary.npz").exists()
    done = cli([*LONG, "--out", str(out), "--resume"])  # in-process this time
    assert done.returncode == 0, done.stderr
    assert re.search(r"resumed \d+ of \d+ chunks", done.stdout)
    assert_bitwise(summary(out), reference_of(reference, "long"))


@pytest.mark.slow
def test_a_chunk_whose_computation_fails_stops_the_sweep_naming_its_points_untried_again():
    """An exception of the computation is deterministic: raised once (no retry), naming the
    chunk's grid points; the chunks that returned before were handed to the driver."""
    import logging

    from distributed import Client, LocalCluster

    from fpijax._errors import DistributedError
    from fpijax._params import from_config
    from fpijax.batch._dask import run_on_cluster
    from fpijax.batch._evaluate import batch_params
    from fpijax.config._load import load_config

    base, static = from_config(load_config({"simulation": {"t_end": 0.05}}))
    axes = batch_params(base, {"plant.m2": np.ones(1)}, 1)[1]
    # A key the parameters lack: every worker raises the same KeyError on this chunk.
    varying = {"plant.no_such_key": np.ones(8)}
    saved = []
    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR) as c, \
            Client(c) as client:
        with pytest.raises(DistributedError) as failed:
            run_on_cluster(client, (base, static, axes, 4, None), varying, [(4, 8)],
                           lambda r, part: saved.append(r), retries=3,
                           point_rows=np.arange(8))
        tries = [k for k in client.run_on_scheduler(
            lambda dask_scheduler: list(dask_scheduler.tasks))]
    said = str(failed.value)
    assert "grid points [4, 5, 6, 7]" in said and "failed" in said and "every try" not in said
    assert saved == [] and len(tries) <= 1  # submitted once, not resubmitted
