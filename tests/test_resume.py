"""Resumable sweeps: chunk files, SIGKILL then --resume, refusals of a changed config, and
integrity: checksummed chunks, damaged plans and manifests, a deleted plan."""

import fcntl
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax._errors import ChunkWarning
from fpijax._names import SUMMARY_NAMES
from fpijax.config._hash import config_hash
from fpijax.config._load import load_config
from fpijax.io._listing import LISTING
from fpijax.io._results import ResultsError
from fpijax.io._resume import CHUNKS_DIR, PLAN_FILE, ChunkStore, plan_checksum

# 41 grid points + the floor point in chunks of 2: 21 chunk files, each a few tens of ms.
KILLABLE = [
    "sweeps/m2.yaml",
    "--set",
    "simulation.t_end=2",
    "--set",
    "sweep.plant.m2={start: 0.5, stop: 2.0, num: 41}",
    "--batch-size",
    "2",
]
CHUNKS = 21
REPO = Path(__file__).resolve().parents[1]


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


def assert_same_result(got_dir, want_dir):
    want, got = arrays(want_dir), arrays(got_dir)
    assert set(got) == set(want)
    for name, value in want.items():
        np.testing.assert_array_equal(got[name], value, err_msg=name)
    floor = json.loads((want_dir / "manifest.json").read_text())["floor"]
    assert json.loads((got_dir / "manifest.json").read_text())["floor"] == floor


def snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture
def env(tmp_path):
    return {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / "cache")}


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """(reference dir, interrupted dir, finished chunks): an uninterrupted CLI sweep, and
    the same sweep SIGKILLed after at least 3 of its 21 chunks. Made once per test run:
    pytest-xdist workers share it (under a lock), and use copies of it."""
    uid = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    base = tmp_path_factory.getbasetemp()
    root = (base.parent / f"killed-{uid}") if uid else base / "killed"
    root.mkdir(exist_ok=True)
    with open(root / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (root / "made.json").exists():
            finished = _kill_a_sweep(root)
            (root / "made.json").write_text(json.dumps(finished))
    return root / "ref", root / "out", json.loads((root / "made.json").read_text())


def _kill_a_sweep(root):
    env = {**os.environ, "FPIJAX_CACHE_DIR": str(root / "cache")}
    ref, out = root / "ref", root / "out"
    proc = cli(*KILLABLE, "--out", str(ref), env=env)
    assert proc.returncode == 0, proc.stderr
    assert not (ref / CHUNKS_DIR).exists()  # merged, then removed
    # Held after 3 chunks (tests/held_cli.py), so the kill lands mid-sweep however fast it runs.
    victim = subprocess.Popen(
        [sys.executable, "tests/held_cli.py", "chunks=3", "sweep", *KILLABLE, "--out", str(out)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert any(line.strip() == "held" for line in victim.stdout), "the sweep never held"
        victim.send_signal(signal.SIGKILL)
    finally:
        victim.kill()
        victim.wait(timeout=30)
    finished = len(chunk_files(out))
    assert finished == 3, finished
    return finished


def copy_of(killed, tmp_path, name="out"):
    dest = tmp_path / name
    shutil.copytree(killed[1], dest)
    return dest


def test_sigkilled_sweep_resumes_to_the_uninterrupted_result(killed, tmp_path, env):
    ref, _, finished = killed
    out = copy_of(killed, tmp_path)
    assert (out / CHUNKS_DIR / PLAN_FILE).exists()
    assert not (out / "summary.npz").exists() and not (out / "manifest.json").exists()

    again = cli(*KILLABLE, "--out", str(out), env=env)  # without --resume: refused
    assert again.returncode == 2 and "--resume" in again.stderr
    assert len(chunk_files(out)) == finished

    proc = cli(*KILLABLE, "--out", str(out), "--resume", env=env)
    assert proc.returncode == 0, proc.stderr
    assert "resumed" in proc.stdout and "computing chunk" not in proc.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["resumed_chunks"] == finished and manifest["chunks"] == CHUNKS
    assert manifest["processes"][0]["chunks"] == CHUNKS - manifest["resumed_chunks"]
    assert not (out / CHUNKS_DIR).exists()
    assert_same_result(out, ref)

    done = cli(*KILLABLE, "--out", str(out), "--resume", env=env)
    assert done.returncode == 0 and "already complete" in done.stdout


def test_damaged_chunks_are_recomputed_with_a_warning(killed, tmp_path, env):
    """Edited, truncated, copied-over (alone or with its record) chunks and a chunk without
    its record are each named in a warning and computed again; the result is the
    uninterrupted one."""
    ref, _, finished = killed
    out = copy_of(killed, tmp_path)
    folder = out / CHUNKS_DIR
    names = sorted((p.stem for p in chunk_files(out)), key=lambda s: int(s.split("-")[0]))
    a, b, c = names[:3]
    with np.load(folder / f"{a}.npz") as data:  # edited: one value changed, saved anew
        edited = {k: data[k] for k in data.files}
    edited["sigma_d_max"] = edited["sigma_d_max"] * 0 + 1.0
    np.savez(folder / f"{a}.npz", **edited)
    shutil.copy(folder / f"{c}.npz", folder / f"{b}.npz")  # another chunk copied over it
    damaged = [a, b]
    if finished >= 5:
        d, e = names[3:5]
        shutil.copy(folder / f"{a}.json", folder / f"{d}.json")  # copied with its record
        shutil.copy(folder / f"{c}.npz", folder / f"{d}.npz")
        (folder / f"{e}.json").unlink()  # no record
        damaged += [d, e]
    last = names[-1]
    if last not in damaged and last != c:
        data = (folder / f"{last}.npz").read_bytes()
        (folder / f"{last}.npz").write_bytes(data[: len(data) // 2])  # truncated
        damaged.append(last)

    proc = cli(*KILLABLE, "--out", str(out), "--resume", env=env)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    warned = [line for line in proc.stderr.splitlines() if "computing chunk" in line]
    assert len(warned) == len(damaged), proc.stderr
    for name in damaged:
        assert any(f"{name}.npz" in line and "computing chunk" in line for line in warned), name
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["resumed_chunks"] == finished - len(damaged)
    assert_same_result(out, ref)


@pytest.mark.parametrize(
    "damage, words",
    [
        (lambda d: (d / "chunks" / PLAN_FILE).write_text("[1, 2]"), ["JSON list"]),
        (lambda d: (d / "chunks" / PLAN_FILE).write_bytes(b"\xff\xfe\x00garbage"), ["UTF-8"]),
        (
            lambda d: (d / "chunks" / PLAN_FILE).write_text(
                (d / "chunks" / PLAN_FILE).read_text()[:40]
            ),
            ["not valid JSON"],
        ),
        (lambda d: _edit_plan(d, grid_size=40), ["checksum"]),
        (lambda d: _edit_plan(d, batch_size="x"), ["batch_size"]),
        (lambda d: _damaged_manifest(d, '{"config_ha'), ["manifest.json", "JSON"]),
        (lambda d: _damaged_manifest(d, "[]"), ["manifest.json", "JSON list"]),
    ],
    ids=["list", "binary", "truncated", "edited", "bad-type", "manifest-cut", "manifest-list"],
)
def test_a_damaged_plan_or_manifest_exits_2_and_keeps_the_chunks(
    killed, tmp_path, env, damage, words
):
    out = copy_of(killed, tmp_path)
    damage(out)
    before = snapshot(out / CHUNKS_DIR)
    proc = cli(*KILLABLE, "--out", str(out), "--resume", env=env, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "fpijax: error:" in proc.stderr
    for word in words:
        assert word in proc.stderr, proc.stderr
    assert "--force" in proc.stderr
    assert snapshot(out / CHUNKS_DIR) == before  # nothing was removed or rewritten


def _damaged_manifest(out, text):
    """A manifest.json that fpijax wrote (its listing names it), then damaged."""
    with open(out / LISTING, "a") as f:
        f.write('{"file": "manifest.json"}\n')
    (out / "manifest.json").write_text(text)


def _edit_plan(out, **changes):
    path = out / CHUNKS_DIR / PLAN_FILE
    plan = json.loads(path.read_text())
    plan.update(changes)  # the checksum is left as it was
    path.write_text(json.dumps(plan))


def test_a_deleted_plan_keeps_the_chunks_and_can_be_rebuilt(killed, tmp_path, env):
    _, _, finished = killed
    out = copy_of(killed, tmp_path)
    plan = (out / CHUNKS_DIR / PLAN_FILE).read_text()
    (out / CHUNKS_DIR / PLAN_FILE).unlink()
    before = snapshot(out / CHUNKS_DIR)

    proc = cli(*KILLABLE, "--out", str(out), "--resume", env=env, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{finished} finished chunk(s) but no {PLAN_FILE}" in proc.stderr, proc.stderr
    assert "nothing was removed" in proc.stderr and "--force" in proc.stderr
    assert snapshot(out / CHUNKS_DIR) == before

    config = load_config("sweeps/m2.yaml", dict(_sets(KILLABLE)))
    with pytest.warns(ChunkWarning, match=r"rebuilt it from the records of \d+ chunk"):
        store = ChunkStore.open(out, config, resume=True, rebuild_plan=True)
    assert store.resuming and json.loads(plan) == store.plan
    assert json.loads((out / CHUNKS_DIR / PLAN_FILE).read_text()) == json.loads(plan)

    batch, done = store.begin(store.plan["points"], 1, SUMMARY_NAMES)  # nothing lost
    assert batch == 2 and len(done) == finished == len(chunk_files(out))


def _sets(args):
    from fpijax.config._load import parse_set

    values = [args[i + 1] for i, a in enumerate(args) if a == "--set"]
    return parse_set(values).items()


# ---------------------------------------------------------------------------------------
# The store in-process (no computing): plans, records and refusals
# ---------------------------------------------------------------------------------------

SMALL = {"simulation.t_end": 0.5}


def interrupted_store(out, chunks=((0, 8), (8, 16))):
    """A plan for 62 points in chunks of 8 and the given finished chunks (zeros)."""
    store = ChunkStore.open(out, load_config("sweeps/m2.yaml", SMALL))
    store.begin(62, 8, SUMMARY_NAMES)
    for lo, hi in chunks:
        store.save(lo, hi, {n: np.full(hi - lo, float(lo)) for n in SUMMARY_NAMES})
    return store


def resume(out, **kwargs):
    return ChunkStore.open(out, load_config("sweeps/m2.yaml", SMALL), resume=True, **kwargs)


def test_the_plan_and_each_chunk_record_carry_checksums(tmp_path):
    out = tmp_path / "out"
    interrupted_store(out)
    plan = json.loads((out / CHUNKS_DIR / PLAN_FILE).read_text())
    cfg = load_config("sweeps/m2.yaml", SMALL)
    assert plan["config_hash"] == config_hash(cfg) and plan["checksum"] == plan_checksum(plan)
    record = json.loads((out / CHUNKS_DIR / "8-16.json").read_text())
    data = (out / CHUNKS_DIR / "8-16.npz").read_bytes()
    import hashlib

    assert record["range"] == [8, 16] and record["bytes"] == len(data)
    assert record["sha256"] == hashlib.sha256(data).hexdigest()
    assert record["config_hash"] == plan["config_hash"] and record["plan"] == plan
    with np.load(out / CHUNKS_DIR / "8-16.npz") as npz:
        assert npz["chunk_range"].tolist() == [8, 16]
    assert resume(out).begin(62, 4, SUMMARY_NAMES) == (8, [(0, 8), (8, 16)])


def test_a_chunk_renamed_into_another_slot_is_caught_by_its_stored_range(tmp_path):
    out = tmp_path / "out"
    interrupted_store(out)
    folder = out / CHUNKS_DIR
    record = json.loads((folder / "0-8.json").read_text())
    record["range"] = [8, 16]  # a forged record: only the range stored in the .npz is left
    shutil.copy(folder / "0-8.npz", folder / "8-16.npz")
    (folder / "8-16.json").write_text(json.dumps(record))
    store = resume(out)
    with pytest.warns(ChunkWarning, match=r"8-16\.npz: it holds the summaries of chunk 0-8"):
        assert store.begin(62, 8, SUMMARY_NAMES) == (8, [(0, 8)])
    assert not (folder / "8-16.npz").exists() and not (folder / "8-16.json").exists()


def test_leftovers_of_a_killed_write_are_cleaned_silently(tmp_path, recwarn):
    out = tmp_path / "out"
    interrupted_store(out)
    folder = out / CHUNKS_DIR
    shutil.copy(folder / "8-16.json", folder / "16-24.json")  # killed before its .npz
    (folder / ".16-24.npz.abc12345.tmp").write_bytes(b"half")
    assert resume(out).begin(62, 8, SUMMARY_NAMES) == (8, [(0, 8), (8, 16)])
    assert not [w for w in recwarn if issubclass(w.category, ChunkWarning)]
    assert sorted(p.name for p in folder.iterdir()) == [
        "0-8.json",
        "0-8.npz",
        "8-16.json",
        "8-16.npz",
        PLAN_FILE,
    ]


@pytest.mark.parametrize("where", ["missing", "damaged"])
def test_rebuild_plan_refusals(tmp_path, where):
    out = tmp_path / "out"
    interrupted_store(out)
    folder = out / CHUNKS_DIR
    if where == "missing":
        (folder / PLAN_FILE).unlink()
    else:
        (folder / PLAN_FILE).write_text("{")
    with pytest.raises(ResultsError, match="--rebuild-plan") as info:
        resume(out, rebuild_plan=False)  # the caller offers the option: the hint names it
    assert "nothing was removed" in str(info.value)
    with pytest.raises(ResultsError, match=f"Restore {PLAN_FILE}"):
        resume(out)  # no such option
    for record in folder.glob("*-*.json"):  # records of another plan
        r = json.loads(record.read_text())
        r["plan"] = {**r["plan"], "batch_size": 4, "chunks": 16}
        r["plan"]["checksum"] = plan_checksum(r["plan"])
        record.write_text(json.dumps(r))
        break
    with pytest.raises(ResultsError, match="2 different plans"):
        resume(out, rebuild_plan=True)
    for record in folder.glob("*-*.json"):
        record.unlink()
    with pytest.raises(ResultsError, match="no chunk record holds a readable plan"):
        resume(out, rebuild_plan=True)
    with pytest.raises(ResultsError, match="goes with --resume"):
        ChunkStore.open(out, load_config("sweeps/m2.yaml", SMALL), rebuild_plan=True)


def test_a_plan_of_an_older_fpijax_is_refused(tmp_path):
    out = tmp_path / "out"
    interrupted_store(out)
    path = out / CHUNKS_DIR / PLAN_FILE
    plan = json.loads(path.read_text())
    plan["format"] = 1
    del plan["checksum"]
    path.write_text(json.dumps(plan))
    with pytest.raises(ResultsError, match="older fpijax.*--force"):
        resume(out, rebuild_plan=True)


def test_a_finished_sweep_without_its_summary_is_not_complete(tmp_path):
    out = tmp_path / "done"
    out.mkdir()
    cfg = load_config("sweeps/m2.yaml", SMALL)
    (out / "manifest.json").write_text(json.dumps({"config_hash": config_hash(cfg)}))
    with pytest.raises(ResultsError, match="summary.npz is missing"):
        resume(out)
    (out / "summary.npz").write_bytes(b"")
    assert resume(out).complete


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
    with pytest.raises(ResultsError, match="nothing to resume"):
        ChunkStore.open(other, cfg, resume=True)
    done = tmp_path / "done"
    done.mkdir()
    (done / "manifest.json").write_text(json.dumps({"config_hash": "0" * 64}))
    with pytest.raises(ResultsError, match="different config"):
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
    # 5 points, the floor among them (m2 = 1 is the model's): 5 runs, chunks of 2
    assert names == ["0-2.npz", "2-4.npz", "4-5.npz"]
    (out / CHUNKS_DIR / "2-4.npz").unlink()
    (out / CHUNKS_DIR / ".4-5.npz.junk_123.tmp").write_bytes(b"half")  # as a SIGKILL leaves it
    store = ChunkStore.open(out, load_config(cfg), resume=True)
    again = fpijax.sweep(cfg, batch_size=4, store=store)  # the plan's chunks of 2 win
    assert again.manifest["resumed_chunks"] == 2 and again.manifest["batch_size"] == 2
    assert again.manifest["processes"][0]["chunks"] == 1
    assert not any(p.name.endswith(".tmp") for p in (out / CHUNKS_DIR).iterdir())
    for name in SUMMARY_NAMES:
        np.testing.assert_array_equal(again.summary[name], first.summary[name])
    assert again.floor == first.floor
