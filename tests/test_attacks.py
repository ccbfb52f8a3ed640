"""Issue 19's attacks, kept: nothing escapes a result directory.

A link planted at every name fpijax writes there (its lock and listing, the sweep's
outputs, map.png, config.yaml, chunks/ and the files in it) is refused, or passed by
untouched, for a fresh sweep, a --force and a --resume; the link's target keeps its bytes
and its mtime, nothing is removed before a refusal, and a result that is produced is
bitwise the clean one. Then forged manifests for load(), API arguments of the wrong type,
a FIFO as a config, XLA_FLAGS that XLA rejects, impossible device counts, a full disk and a
read-only file system. The sweeps run in-process through ``fpijax.cli.main`` (one compile
for the module), so the whole file takes well under a minute on 2 cores.
"""

import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax.io import _resume
from fpijax.cli import main
from fpijax.io._atomic import write_text
from fpijax.io._directories import RUN_FILES, prepare_directory, result_directory
from fpijax.io._listing import LISTING
from fpijax.io._lock import LOCK
from fpijax.io._results import LinkError, ResultsError

REPO = Path(__file__).resolve().parents[1]
CONFIG = "name: t\nsimulation: {t_end: 0.05}\nsweep:\n  plant.m2: {values: [0.6, 0.9, 1.2, 1.5]}\n"
SWEEP_FILES = ("manifest.json", "summary.npz", "summary.csv", "map.png")
# No hang bound is a wall time (issue 19 item 6): these only stop a test that would hang.
HANG = 60


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """(config path, a clean finished sweep, an interrupted one: 2 of its 3 chunks missing)."""
    root = tmp_path_factory.mktemp("attacks")
    cfg = root / "t.yaml"
    cfg.write_text(CONFIG)
    clean = root / "clean"
    assert main(["sweep", str(cfg), "--out", str(clean), "--no-cache"]) == 0
    interrupted = root / "interrupted"
    saved = []
    real = _resume.ChunkStore.save

    def save_then_stop(self, lo, hi, arrays):
        real(self, lo, hi, arrays)
        saved.append((lo, hi))
        raise KeyboardInterrupt  # as a Ctrl-C after the first chunk leaves it

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_resume.ChunkStore, "save", save_then_stop)
        args = ["sweep", str(cfg), "--out", str(interrupted), "--batch-size", "2", "--no-cache"]
        assert main(args) == 130
    assert saved and (interrupted / "chunks" / "plan.json").is_file()
    assert not (interrupted / "manifest.json").exists()
    return cfg, clean, interrupted


def copy(src: Path, dest: Path) -> Path:
    shutil.copytree(src, dest, symlinks=True)
    return dest


def victim(tmp_path: Path, name: str = "precious") -> Path:
    """A file of someone else's, with a known content and mtime."""
    p = tmp_path / "victim" / name
    p.parent.mkdir(exist_ok=True)
    p.write_bytes(b"PRECIOUS " + name.encode() + b"\n")
    os.utime(p, ns=(1_000_000_000_000_000_000, 1_000_000_000_000_000_000))
    return p


def state(path: Path, own_mtime: bool = True) -> dict:
    """Every entry under ``path`` (or ``path`` itself): bytes and mtime, links as links.
    ``own_mtime=False`` leaves out the folder's own mtime (a lock came and went)."""
    if not path.is_dir() or path.is_symlink():
        return {"": (path.read_bytes(), path.stat().st_mtime_ns)}
    out = {"": ("dir", path.stat().st_mtime_ns if own_mtime else None)}
    for p in sorted(path.rglob("*")):
        rel = str(p.relative_to(path))
        if p.is_symlink():
            out[rel] = ("link", os.readlink(p))
        elif p.is_dir():
            out[rel] = ("dir", p.stat().st_mtime_ns)
        else:
            out[rel] = (p.read_bytes(), p.stat().st_mtime_ns)
    return out


def plant(out: Path, name: str, tmp_path: Path) -> tuple[Path, dict]:
    """Replace (or add) ``out/name`` with a symbolic link to a victim of the same kind: a
    copy of the real file where there is one (what an attacker would offer), else a file;
    a folder for chunks/. Returns the target and its state."""
    where = out / name
    if where.is_dir() and not where.is_symlink():
        target = copy(where, tmp_path / "victim" / f"{where.name}-copy")
        shutil.rmtree(where)
    elif where.is_file():
        target = victim(tmp_path, where.name)
        target.write_bytes(where.read_bytes())
        os.utime(target, ns=(10**18, 10**18))
        where.unlink()
    elif name == "chunks":
        target = tmp_path / "victim" / "chunks-copy"
        target.mkdir(parents=True)
        (target / "plan.json").write_text("{}")
    else:
        target = victim(tmp_path, Path(name).name)
    where.symlink_to(target)
    return target, state(target)


def run_cli(capsys, *args) -> tuple[int, str]:
    """(exit code, stdout + stderr) of ``fpijax ARGS`` run in this process."""
    rc = main([str(a) for a in args])
    captured = capsys.readouterr()
    return rc, captured.out + captured.err


def names(err: str, out: Path, name: str) -> bool:
    """Whether a refusal names ``out/name`` (as a path, or as an entry it lists)."""
    return f"{out}/{name}" in err or f"({name})" in err


def arrays(out: Path) -> dict:
    with np.load(out / "summary.npz") as data:
        return {k: data[k] for k in data.files}


def assert_clean_result(out: Path, clean: Path) -> None:
    got, want = arrays(out), arrays(clean)
    assert set(got) == set(want)
    for name, value in want.items():
        assert got[name].dtype == value.dtype and got[name].tobytes() == value.tobytes(), name
    assert (out / "summary.csv").read_bytes() == (clean / "summary.csv").read_bytes()


def no_lock(out: Path) -> bool:
    lock = out / LOCK
    return not lock.exists() or lock.is_symlink()


# ---------------------------------------------------------------------------------------
# Links planted at every name fpijax writes
# ---------------------------------------------------------------------------------------

NAMES = (LOCK, LISTING, *SWEEP_FILES, "config.yaml", "chunks")


@pytest.mark.parametrize("name", NAMES)
def test_a_link_in_an_empty_out_is_refused_and_its_target_untouched(base, tmp_path, capsys, name):
    cfg, _, _ = base
    out = tmp_path / "out"
    out.mkdir()
    target, before = plant(out, name, tmp_path)
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--no-cache")
    assert rc == 2 and "Traceback" not in err
    assert names(err, out, name) and ("symbolic link" in err or "already holds" in err), err
    assert state(target) == before
    assert (out / name).is_symlink() and no_lock(out)


@pytest.mark.parametrize("name", [LOCK, LISTING, *SWEEP_FILES, "chunks"])
def test_force_over_a_finished_sweep_with_a_link_removes_nothing(base, tmp_path, capsys, name):
    cfg, clean, _ = base
    out = copy(clean, tmp_path / "out")
    target, before = plant(out, name, tmp_path)
    inside = state(out, own_mtime=False)
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--force", "--no-cache")
    assert rc == 2 and "Traceback" not in err
    assert names(err, out, name) and "symbolic link" in err, err
    assert state(target) == before
    assert (
        state(out, own_mtime=False) == inside
    )  # decided before removing: nothing removed or written


@pytest.mark.parametrize("name", [LOCK, LISTING, *SWEEP_FILES, "chunks/plan.json"])
def test_resume_of_a_finished_sweep_with_a_link_touches_nothing(base, tmp_path, capsys, name):
    cfg, clean, _ = base
    out = copy(clean, tmp_path / "out")
    if name.startswith("chunks/"):
        (out / "chunks").mkdir()
    target, before = plant(out, name, tmp_path)
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--resume", "--no-cache")
    assert "Traceback" not in err
    assert rc in (0, 2), err
    if rc == 2:
        assert names(err, out, name) and "symbolic link" in err, err
    assert state(target) == before and (out / name).is_symlink()
    assert_clean_result(out, clean)


RESUME_REFUSED = (
    LOCK,
    LISTING,
    "chunks",
    "chunks/0-2.npz",
    "chunks/0-2.json",
    "chunks/plan.json",
    "manifest.json",
    "summary.npz",
    "summary.csv",
)


@pytest.mark.parametrize("name", RESUME_REFUSED)
def test_resume_with_a_link_is_refused_and_keeps_the_chunks(base, tmp_path, capsys, name):
    cfg, _, interrupted = base
    out = copy(interrupted, tmp_path / "out")
    target, before = plant(out, name, tmp_path)
    inside = state(out, own_mtime=False)
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--resume", "--no-cache")
    assert rc == 2 and "Traceback" not in err, err
    assert names(err, out, name) and "symbolic link" in err, err
    assert state(target) == before
    assert state(out, own_mtime=False) == inside and no_lock(out)


@pytest.mark.parametrize("name", ["map.png", "config.yaml"])
def test_resume_passes_a_link_it_does_not_write_by_and_the_result_is_clean(
    base, tmp_path, capsys, name
):
    """map.png is drawn last (its failure is a warning: the results are complete);
    config.yaml is no file of a sweep's. Either link stays, its target untouched."""
    cfg, clean, interrupted = base
    out = copy(interrupted, tmp_path / "out")
    target, before = plant(out, name, tmp_path)
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--resume", "--no-cache")
    assert rc == 0, err
    assert state(target) == before and (out / name).is_symlink()
    assert_clean_result(out, clean)
    if name == "map.png":
        assert "map.png not written" in err and "symbolic link" in err, err


@pytest.mark.parametrize("name", [LOCK, LISTING])
def test_a_hard_link_at_the_lock_or_listing_is_refused(base, tmp_path, capsys, name):
    """Both are written in place (truncated, appended to): a second name for someone
    else's file there would be written through."""
    cfg, _, interrupted = base
    out = copy(interrupted, tmp_path / "out")
    target = victim(tmp_path)
    if (out / name).exists():
        target.write_bytes((out / name).read_bytes())
        os.utime(target, ns=(10**18, 10**18))
        (out / name).unlink()
    before = state(target)
    os.link(target, out / name)
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--resume", "--no-cache")
    assert rc == 2 and names(err, out, name) and "hard link" in err, err
    assert state(target) == before


def test_resume_removes_only_the_chunk_files_it_wrote(base, tmp_path, capsys):
    """A finished resume removes its chunk files, not a user's file in chunks/ (nor the
    folder that holds it); a resume of a finished sweep removes nothing."""
    cfg, clean, interrupted = base
    out = copy(interrupted, tmp_path / "out")
    (out / "chunks" / "mine.txt").write_text("mine")
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--resume", "--no-cache")
    assert rc == 0, err
    assert os.listdir(out / "chunks") == ["mine.txt"] and "mine.txt" in err
    assert_clean_result(out, clean)
    done = copy(clean, tmp_path / "done")
    (done / "chunks").mkdir()
    (done / "chunks" / "mine.txt").write_text("mine")
    (done / "chunks" / "0-2.npz").write_text("mine too")  # a chunk's name, not listed
    rc, err = run_cli(capsys, "sweep", cfg, "--out", done, "--resume", "--no-cache")
    assert rc == 0 and "already complete" in err
    assert sorted(os.listdir(done / "chunks")) == ["0-2.npz", "mine.txt"]


def test_force_decides_on_a_nested_listing_before_removing_anything(tmp_path):
    out = tmp_path / "r"
    with result_directory(out, command="sweep"):
        write_text(out / "summary.csv", "fpijax")
        with result_directory(out / "points" / "p", command="run"):
            write_text(out / "points" / "p" / "summary.json", "{}")
    (out / "points" / "p" / LISTING).write_text("garbage\n{}\n")
    before = state(out, own_mtime=False)
    with pytest.raises(ResultsError, match="is not a listing record"):
        prepare_directory(out, True, command="sweep")
    assert state(out, own_mtime=False) == before


def test_a_run_result_with_a_linked_config_yaml_is_refused_by_force(tmp_path):
    out = tmp_path / "r"
    with result_directory(out, command="run"):
        for name in RUN_FILES:
            write_text(out / name, "fpijax")
    target, before = plant(out, "config.yaml", tmp_path)
    with pytest.raises(LinkError, match="config.yaml is a symbolic link"):
        prepare_directory(out, True, command="run", produces=RUN_FILES)
    assert state(target) == before and (out / "summary.json").exists()


def test_a_linked_folder_on_the_way_is_never_followed_by_a_write(tmp_path):
    out = tmp_path / "r"
    elsewhere = tmp_path / "victim"
    elsewhere.mkdir()
    with result_directory(out, command="run"):
        (out / "sub").symlink_to(elsewhere)  # planted while the writer runs
        with pytest.raises(LinkError, match="sub is a symbolic link"):
            write_text(out / "sub" / "x.json", "{}")
    assert os.listdir(elsewhere) == []


# ---------------------------------------------------------------------------------------
# load() verifies what it reads
# ---------------------------------------------------------------------------------------


def forge(out: Path, edit) -> None:
    m = json.loads((out / "manifest.json").read_text())
    edit(m)
    (out / "manifest.json").write_text(json.dumps(m))


def five_values(m):
    a = m["axes"][0]
    a["values"] = a["values"][:3]
    a["key_values"] = {k: v[:3] for k, v in a["key_values"].items()}


@pytest.mark.parametrize(
    "edit, words",
    [
        (five_values, "grid_shape"),
        (lambda m: (five_values(m), m.update(grid_shape=[3])), "shape (4,)"),
        (lambda m: m["axes"][0].update(values=[0.6, 0.9, 1.2, 9.0]), "differ"),
        (lambda m: m["summary_names"].append("sigma_z_max"), "lacks sigma_z_max"),
        (lambda m: m["summary_names"].remove("error_max"), "also holds error_max"),
        (lambda m: m.update(axes=[]), "no axes"),
        (lambda m: m.update(config="OTHER"), "config is a JSON str"),
        (lambda m: m.update(config="/etc/passwd"), "config is a JSON str"),
        (lambda m: m.update(config={"plant": {"m2": -1}}), "config is not valid"),
    ],
    ids=["axes", "shape", "values", "missing", "extra", "no-axes", "path", "passwd", "bad"],
)
def test_load_refuses_a_forged_manifest(base, tmp_path, edit, words):
    _, clean, _ = base
    out = copy(clean, tmp_path / "out")
    other = tmp_path / "other.yaml"
    other.write_text("name: someone_elses\nplant: {m2: 3.0}\n")
    forge(out, edit)
    text = (out / "manifest.json").read_text().replace('"OTHER"', json.dumps(str(other)))
    (out / "manifest.json").write_text(text)
    with pytest.raises(ResultsError, match="manifest|summary.npz") as info:
        fpijax.load(out)
    message = str(info.value)
    assert words in message, message
    assert "someone_elses" not in message and "root:" not in message


def test_load_reads_the_directory_s_own_files_only(base, tmp_path):
    _, clean, _ = base
    assert fpijax.load(clean).shape == (4,)  # the clean one loads
    out = copy(clean, tmp_path / "out")
    target, before = plant(out, "manifest.json", tmp_path)
    with pytest.raises(LinkError, match="manifest.json is a symbolic link"):
        fpijax.load(out)
    assert state(target) == before
    with pytest.raises(ResultsError, match="not a directory"):
        fpijax.load("/etc/passwd")
    with pytest.raises(ResultsError, match="load: path: got int"):
        fpijax.load(123)


# ---------------------------------------------------------------------------------------
# Arguments: types, FIFOs, devices, XLA_FLAGS, full disks, read-only file systems
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: fpijax.run(123), "config: got int 123"),
        (lambda: fpijax.run([1, 2]), "config: got list"),
        (lambda: fpijax.run(b"name: x"), "config: got bytes"),
        (lambda: fpijax.sweep({}, devices="2"), "devices: got str '2'"),
        (lambda: fpijax.sweep({}, devices=True), "devices: got bool"),
        (lambda: fpijax.sweep({}, devices=100000), "devices: got 100000"),
        (lambda: fpijax.sweep({}, devices=0), "devices: got 0"),
        (lambda: fpijax.sweep({}, batch_size=2.5), "batch_size: got 2.5"),
        (lambda: fpijax.sweep({}, progress="yes"), "progress: got 'yes'"),
        (lambda: fpijax.sweep({}, store=object()), "store: got object"),
        (lambda: fpijax.sweep(3.0), "config: got float"),
    ],
)
def test_api_arguments_of_the_wrong_type_are_config_errors(call, words):
    with pytest.raises(fpijax.ConfigError, match="allowed") as info:
        call()
    assert words in str(info.value), str(info.value)


def test_a_result_saved_to_a_bad_path_is_a_results_error(base, tmp_path):
    _, clean, _ = base
    result = fpijax.load(clean)
    with pytest.raises(ResultsError, match="out: got int"):
        result.save(123)
    with pytest.raises(ResultsError, match="force: got 'yes'"):
        result.save(tmp_path / "x", force="yes")
    assert not (tmp_path / "x").exists()


def test_a_fifo_as_a_config_is_refused_unopened(tmp_path):
    fifo = tmp_path / "cfg.yaml"
    os.mkfifo(fifo)
    with pytest.raises(fpijax.ConfigError, match="FIFO"):
        fpijax.run(fifo)
    with pytest.raises(fpijax.ConfigError, match="FIFO"):
        fpijax.sweep(str(fifo))
    out = tmp_path / "out"
    proc = subprocess.run(  # a FIFO with no writer: nothing may open it (it would block)
        [sys.executable, "-m", "fpijax.cli", "run", str(fifo), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=HANG,
        cwd=REPO,
    )
    assert proc.returncode == 2 and "fpijax: error:" in proc.stderr and "FIFO" in proc.stderr
    assert not out.exists()


def test_xla_flags_that_xla_rejects_are_a_fpijax_error_and_leave_no_lock(base, tmp_path):
    cfg, _, _ = base
    out = tmp_path / "out"
    env = {**os.environ, "XLA_FLAGS": "--garbage_flag_xyz"}
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "sweep", str(cfg), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=HANG,
        cwd=REPO,
        env=env,
    )
    assert proc.returncode == 2, proc.stderr
    assert "fpijax: error: XLA_FLAGS" in proc.stderr and "garbage_flag_xyz" in proc.stderr
    assert not out.exists()


def test_xla_flags_that_xla_rejects_are_a_config_error_from_the_api(base):
    cfg, _, _ = base
    code = (
        "import sys, fpijax\n"
        "for call in (fpijax.run, fpijax.sweep):\n"
        "    try:\n"
        "        call(sys.argv[1])\n"
        "    except fpijax.ConfigError as exc:\n"
        "        print('refused', 'garbage_flag_xyz' in str(exc))\n"
    )
    env = {**os.environ, "XLA_FLAGS": "--garbage_flag_xyz"}
    proc = subprocess.run(
        [sys.executable, "-c", code, str(cfg)], capture_output=True, text=True, timeout=HANG,
        cwd=REPO, env=env,
    )
    assert proc.returncode == 0, proc.stderr  # XLA did not end the process
    assert proc.stdout.split() == ["refused", "True", "refused", "True"]


@pytest.mark.parametrize("count", ["100000", "0", str((os.cpu_count() or 1) + 1)])
def test_impossible_device_counts_are_refused_before_anything(base, tmp_path, capsys, count):
    cfg, _, _ = base
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--devices", count)
    assert rc == 2 and f"--devices: got {count}" in err, err
    assert not out.exists()


def test_a_missing_plan_is_refused_naming_rebuild_plan(base, tmp_path, capsys):
    cfg, clean, interrupted = base
    out = copy(interrupted, tmp_path / "out")
    (out / "chunks" / "plan.json").unlink()
    rc, err = run_cli(capsys, "sweep", cfg, "--out", out, "--resume", "--no-cache")
    assert rc == 2 and "--rebuild-plan" in err, err
    rc, err = run_cli(
        capsys, "sweep", cfg, "--out", out, "--resume", "--rebuild-plan", "--no-cache"
    )
    assert rc == 0, err
    assert_clean_result(out, clean)


def test_a_full_disk_names_the_file(base, tmp_path, monkeypatch):
    _, clean, _ = base
    result = fpijax.load(clean)
    real = os.fsync

    def full(fd):
        if os.fstat(fd).st_size > 1000:  # the first result file; the listing goes through
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd)

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(ResultsError, match=r"summary\.\w+: not written: no space left"):
        result.save(tmp_path / "out")
    left = os.listdir(tmp_path / "out") if (tmp_path / "out").exists() else []
    assert not [n for n in left if n.endswith(".tmp")] and LOCK not in left


def test_a_read_only_file_system_is_named(tmp_path, monkeypatch):
    real_statvfs, real_access = os.statvfs, os.access

    class ReadOnly:
        def __init__(self, st):
            self.st = st

        def __getattr__(self, name):
            return os.ST_RDONLY if name == "f_flag" else getattr(self.st, name)

    monkeypatch.setattr(os, "statvfs", lambda p: ReadOnly(real_statvfs(p)))
    monkeypatch.setattr(os, "access", lambda p, m: False if "ro" in str(p) else real_access(p, m))
    (tmp_path / "ro").mkdir()
    with pytest.raises(ResultsError, match="read-only file system"):
        prepare_directory(tmp_path / "ro" / "x", False)


def test_the_lock_never_stays_after_a_refusal(base, tmp_path, capsys):
    """Every refusal above releases what it took: the directory is writable right after."""
    cfg, clean, _ = base
    out = copy(clean, tmp_path / "out")
    rc, _ = run_cli(capsys, "sweep", cfg, "--out", out, "--no-cache")
    assert rc == 2 and no_lock(out)
    assert (
        hashlib.sha256((out / "summary.csv").read_bytes()).digest()
        == hashlib.sha256((clean / "summary.csv").read_bytes()).digest()
    )
