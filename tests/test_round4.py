"""The hostile round 4 (issue 25): locks shared by nodes, forged and inflated summaries, an
``--out`` swapped mid-run, a reader that leaves early, refusals that leave nothing, a listing
rewrite that is killed; and results that load without the plug-ins that made them.

Processes are real where the finding is about processes (loopback only, bounded in time).
"""

import errno
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax import _errors
from fpijax.io import _lock
from fpijax.io._claim import claim, release
from fpijax.io._directories import prepare_directory
from fpijax.io._listing import LISTING, read_listing
from fpijax.io._lock import LOCK, allow_break_lock, boot_id

REPO = Path(__file__).resolve().parents[1]
HANG = 120  # a hang bound, not a speed
SMALL = {"name": "h", "simulation": {"t_end": 0.05}, "sweep": {"plant.m2": {"values": [0.8, 1.2]}}}


@pytest.fixture(scope="module")
def sweeps():
    """Two sweeps of one grid, at plant.m1 = 1.0 and 1.5."""
    a = fpijax.sweep(SMALL)
    b = fpijax.sweep({**SMALL, "plant": {"m1": 1.5}})
    assert not np.array_equal(a.summary["sigma_d_max"], b.summary["sigma_d_max"])
    return a, b


@pytest.fixture(autouse=True)
def no_break_lock():
    yield
    allow_break_lock(False)


def env():
    return {**os.environ, "PYTHONPATH": str(REPO)}


# ---------------------------------------------------------------------------------------
# (1) Locks: a record with host, pid and boot; takeover only of a holder proven gone
# ---------------------------------------------------------------------------------------


def test_the_lock_record_names_host_pid_and_boot(tmp_path):
    out = tmp_path / "r"
    claim(out, "sweep")
    try:
        record = json.loads((out / LOCK).read_text())
    finally:
        release(out)
    assert record["pid"] == os.getpid() and record["host"] == os.uname().nodename
    assert record["boot"] == boot_id() and record["token"]


def forged_lock(out: Path, **holder) -> dict:
    out.mkdir(parents=True)
    record = {"pid": 1, "host": "node-b", "boot": "another-boot", "command": "sweep",
              "started": "2026-12-24T00:00:00+0000", "token": "theirs", **holder}
    (out / LOCK).write_text(json.dumps(record))
    return record


def test_a_holder_on_another_node_is_never_taken_over_without_break_lock(tmp_path):
    out = tmp_path / "r"
    forged_lock(out)
    before = (out / LOCK).read_bytes()
    with pytest.raises(fpijax.ResultsError, match="--break-lock") as info:
        prepare_directory(out, False, command="sweep")
    assert "node-b" in str(info.value)
    assert (out / LOCK).read_bytes() == before  # the refusal left it as it was
    allow_break_lock(True)
    with pytest.warns(fpijax.DirectoryWarning, match="--break-lock"):
        prepare_directory(out, False, command="sweep")
    try:
        assert json.loads((out / LOCK).read_text())["pid"] == os.getpid()
    finally:
        release(out)
    assert not (out / LOCK).exists()


HOLD_THEN_RELEASE = (
    "import sys; from fpijax._errors import ResultsError\n"
    "from fpijax.io._claim import claim, release\n"
    "claim(sys.argv[1], 'sweep'); print('held', flush=True); sys.stdin.readline()\n"
    "try:\n    release(sys.argv[1], complete=True)\n"
    "except ResultsError as e:\n    print('taken over:', e, flush=True); sys.exit(2)\n"
)


def test_a_live_holder_whose_flock_is_not_seen_is_refused_and_checks_its_record(
    tmp_path, monkeypatch
):
    """As on a second node of a file system whose locks are per node: the flock is free
    here, yet the record names a live process. Broken on purpose, the holder finds out."""
    out = tmp_path / "r"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_THEN_RELEASE, str(out)], stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, text=True, env=env(),
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        monkeypatch.setattr(_lock, "_flock", lambda fd: True)  # this node cannot see it
        with pytest.raises(fpijax.ResultsError, match="--break-lock") as info:
            prepare_directory(out, False, command="sweep")
        assert f"pid {holder.pid}" in str(info.value) and "running" in str(info.value)
        assert json.loads((out / LOCK).read_text())["pid"] == holder.pid
        allow_break_lock(True)
        with pytest.warns(fpijax.DirectoryWarning, match=f"pid {holder.pid}"):
            prepare_directory(out, False, command="sweep")
        holder.stdin.write("go\n")
        holder.stdin.flush()
        said = holder.stdout.read()
        assert holder.wait(HANG) == 2 and "taken over" in said and str(os.getpid()) in said
        release(out)
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()


def test_without_flock_an_exclusive_lock_file_still_refuses_a_live_writer(tmp_path, monkeypatch):
    out = tmp_path / "r"
    monkeypatch.setattr(_lock, "_flock", lambda fd: None)  # as on NFS without a lock manager
    claim(out, "run")
    try:
        code = (
            "import sys; from fpijax.io import _lock\n"
            "_lock._flock = lambda fd: None\n"
            "from fpijax._errors import ResultsError; from fpijax.io._claim import claim\n"
            "try:\n    claim(sys.argv[1], 'run')\n"
            "except ResultsError as e:\n    print(e); sys.exit(2)\n"
        )
        proc = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True,
                              text=True, timeout=HANG, env=env())
    finally:
        release(out)
    assert proc.returncode == 2 and f"pid {os.getpid()}" in proc.stdout, proc.stdout
    assert not out.exists()  # made for the claim, removed with it


# ---------------------------------------------------------------------------------------
# (2), (4) load checks the summary against the manifest before inflating it
# ---------------------------------------------------------------------------------------


def test_another_sweeps_summary_is_refused_by_its_checksum(sweeps, tmp_path):
    a, b = sweeps
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    shutil.copy(tmp_path / "b" / "summary.npz", tmp_path / "a" / "summary.npz")
    with pytest.raises(fpijax.ResultsError, match="sha256"):
        fpijax.load(tmp_path / "a")


def rewrite_summary(out: Path, arrays: dict, compressed=False, record=True) -> None:
    """Replace summary.npz; with ``record``, its sha256 in the manifest too (so that only
    what it holds can be refused)."""
    (np.savez_compressed if compressed else np.savez)(out / "summary.npz", **arrays)
    manifest = json.loads((out / "manifest.json").read_text())
    data = (out / "summary.npz").read_bytes()
    if record:
        manifest["files"]["summary.npz"] = {
            "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)
        }
    else:
        manifest.pop("files")
        manifest.pop("arrays")
    (out / "manifest.json").write_text(json.dumps(manifest))


@pytest.mark.parametrize("kind", ["complex", "str"])
def test_string_and_complex_summaries_are_refused(sweeps, tmp_path, kind):
    a, _ = sweeps
    a.save(tmp_path / "a")
    with np.load(tmp_path / "a" / "summary.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["sigma_d_max"] = (arrays["sigma_d_max"] + 0j if kind == "complex"
                             else arrays["sigma_d_max"].astype(str))
    for record in (True, False):
        rewrite_summary(tmp_path / "a", arrays, record=record)
        with pytest.raises(fpijax.ResultsError, match="sigma_d_max"):
            fpijax.load(tmp_path / "a")


def test_a_zip_bomb_summary_is_refused_before_it_inflates(sweeps, tmp_path):
    a, _ = sweeps
    a.save(tmp_path / "a")
    with np.load(tmp_path / "a" / "summary.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["sigma_d_max"] = np.zeros(8 << 20)  # 64 MB of zeros, a few kB compressed
    rewrite_summary(tmp_path / "a", arrays, compressed=True, record=False)
    assert (tmp_path / "a" / "summary.npz").stat().st_size < 1 << 20
    tracemalloc.start()
    try:
        with pytest.raises(fpijax.ResultsError, match="compressed"):
            fpijax.load(tmp_path / "a")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 16 << 20  # nothing near the 64 MB it would inflate to


def test_a_huge_sparse_summary_is_refused_unread(sweeps, tmp_path):
    a, _ = sweeps
    a.save(tmp_path / "a")
    for record in (True, False):
        if not record:
            rewrite_summary(tmp_path / "a", {"x": np.zeros(1)}, record=False)
        with open(tmp_path / "a" / "summary.npz", "r+b") as f:
            f.truncate(3 << 30)  # 3 GB, sparse: nothing on disk, everything to read
        tracemalloc.start()
        try:
            with pytest.raises(fpijax.ResultsError, match="summary.npz"):
                fpijax.load(tmp_path / "a")
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert peak < 16 << 20


# ---------------------------------------------------------------------------------------
# (6) the final write goes through the directory opened at the start
# ---------------------------------------------------------------------------------------


def test_an_out_swapped_for_a_link_mid_run_is_never_followed(sweeps, tmp_path):
    a, _ = sweeps
    out, moved, victim = tmp_path / "out", tmp_path / "moved", tmp_path / "victim"
    victim.mkdir()
    prepare_directory(out, False, command="sweep")  # as the CLI does, before computing
    try:
        out.rename(moved)
        out.symlink_to(victim)  # swapped while the sweep runs
        a.save(out, force=True)
    finally:
        release(out)
    assert os.listdir(victim) == []
    assert np.array_equal(fpijax.load(moved).summary["sigma_d_max"], a.summary["sigma_d_max"],
                          equal_nan=True)


# ---------------------------------------------------------------------------------------
# (7) a reader that leaves early does not cost the results
# ---------------------------------------------------------------------------------------


def test_a_reader_that_closes_stdout_early_leaves_a_complete_result(tmp_path):
    cfg = tmp_path / "h.yaml"
    cfg.write_text(
        "name: h\nsimulation: {t_end: 0.05}\nsweep:\n  plant.m2: {values: [0.8, 1.2]}\n"
    )
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fpijax.cli", "sweep", str(cfg), "--out", str(out), "--no-cache"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), cwd=REPO,
    )
    try:
        proc.stdout.readline()  # `| head -n 1`
        proc.stdout.close()
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "Broken pipe" not in err and "Traceback" not in err
    assert fpijax.load(out).shape == (2,) and read_listing(out).complete


# ---------------------------------------------------------------------------------------
# (8) a refusal leaves nothing behind
# ---------------------------------------------------------------------------------------


def test_a_refusal_adds_nothing_to_a_finished_result(sweeps, tmp_path):
    a, _ = sweeps
    a.save(tmp_path / "a")
    before = {p.name: p.read_bytes() for p in (tmp_path / "a").iterdir()}
    with pytest.raises(fpijax.ResultsError):
        prepare_directory(tmp_path / "a", False, command="sweep")
    assert {p.name: p.read_bytes() for p in (tmp_path / "a").iterdir()} == before


def test_a_failing_fsync_of_the_lock_leaves_nothing(tmp_path, monkeypatch):
    real = os.fsync

    def eio(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(LOCK):
            raise OSError(errno.EIO, "Input/output error")
        return real(fd)

    monkeypatch.setattr(os, "fsync", eio)
    with pytest.raises(fpijax.ResultsError, match=LOCK):
        prepare_directory(tmp_path / "new" / "r", False)
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------------------------
# (9) a listing rewrite killed half-way
# ---------------------------------------------------------------------------------------

KILLED_IN_REWRITE = (
    "import os, sys; from pathlib import Path\n"
    "from fpijax.io._atomic import write_text; from fpijax.io._claim import claim, release\n"
    "from fpijax.io._removal import remove_files\n"
    "out = Path(sys.argv[1]); claim(out, 'sweep')\n"
    "write_text(out / 'summary.csv', 'x'); write_text(out / 'chunks' / '0-2.npz', 'x')\n"
    "remove_files(out, ['chunks/0-2.npz'], lambda n: True)\n"
    "real = os.replace\n"
    "def replace(src, dst, **kw):\n"
    "    if dst == 'fpijax-files.jsonl': os.kill(os.getpid(), 9)\n"
    "    return real(src, dst, **kw)\n"
    "os.replace = replace\n"
    "release(out, complete=True)\n"
)


def test_a_kill_in_the_listing_rewrite_leaves_nothing_for_good(tmp_path):
    out = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-c", KILLED_IN_REWRITE, str(out)], timeout=HANG,
                          env=env())
    assert proc.returncode == -signal.SIGKILL
    assert [n for n in os.listdir(out) if n.startswith(f".{LISTING}.")]  # the kill's leftover
    assert "chunks/0-2.npz" in read_listing(out).files  # the appended listing names it
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fpijax.DirectoryWarning)  # the dead holder's lock
        prepare_directory(out, False, command="sweep", resume=True)
    release(out, complete=True)
    assert not [n for n in os.listdir(out) if n.startswith(f".{LISTING}.")]
    listing = read_listing(out)
    assert listing.complete and "chunks/0-2.npz" not in listing.files
    assert "summary.csv" in listing.files


# ---------------------------------------------------------------------------------------
# Results that travel: load without the plug-ins; every error by name
# ---------------------------------------------------------------------------------------


def test_a_sweep_of_a_missing_plug_in_loads_and_says_what_a_rerun_needs(sweeps, tmp_path):
    a, _ = sweeps
    a.save(tmp_path / "a")
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    manifest["config"]["controller"]["law"] = "my_rfpt"  # a law this process lacks
    (tmp_path / "a" / "manifest.json").write_text(json.dumps(manifest))
    back = fpijax.load(tmp_path / "a")
    assert np.array_equal(back.summary["sigma_d_max"], a.summary["sigma_d_max"], equal_nan=True)
    assert np.array_equal(back.coords["plant.m2"], a.coords["plant.m2"])
    assert back.units() == a.units()
    assert back.config.missing == ["controller.law 'my_rfpt'"]
    with pytest.raises(fpijax.ConfigError, match="my_rfpt"):
        fpijax.run(back.config)


def test_a_run_of_a_missing_plug_in_loads(tmp_path):
    import yaml

    result = fpijax.run({"name": "o", "simulation": {"t_end": 0.05}})
    result.save(tmp_path / "r")
    path = tmp_path / "r" / "config.yaml"
    raw = yaml.safe_load(path.read_text())
    raw["plant"]["type"] = "my_plant"
    path.write_text(yaml.safe_dump(raw))
    back = fpijax.load(tmp_path / "r")
    assert back.summary == result.summary and back.config.plant_type.unit("y") == "m"
    assert back.config.missing == ["plant.type 'my_plant'"]


def test_every_error_and_warning_fpijax_raises_is_exported():
    kinds = [v for v in vars(_errors).values()
             if isinstance(v, type) and issubclass(v, (Exception, Warning))
             and v.__module__ == _errors.__name__]
    assert kinds
    for kind in kinds:
        assert getattr(fpijax, kind.__name__, None) is kind, kind.__name__


def test_load_of_an_analysis_directory_names_what_it_holds(tmp_path):
    (tmp_path / "rank").mkdir()
    (tmp_path / "rank" / "rank.json").write_text("{}")
    with pytest.raises(fpijax.ResultsError, match="rank.json"):
        fpijax.load(tmp_path / "rank")


def test_the_one_writer_releases_its_directory_and_writes_the_marker_last(tmp_path):
    from fpijax.io._writers import write_result

    order = []
    real = os.replace

    def replace(src, dst, **kw):
        order.append(dst)
        return real(src, dst, **kw)

    os.replace = replace
    try:
        write_result(tmp_path / "x", {"a.csv": "1\n", "x.json": {"b": 1}}, command="rank")
    finally:
        os.replace = real
    assert order[:2] == ["a.csv", "x.json"]
    assert not (tmp_path / "x" / LOCK).exists() and read_listing(tmp_path / "x").complete
