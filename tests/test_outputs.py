"""Result directories that cannot hurt the user (lock, listing, --force, refusals), figures
that never take results down, and outputs that explain themselves (units, long names,
xarray attributes, what sel chose)."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax.io._atomic import write_json, write_text
from fpijax.io._claim import claim, release
from fpijax.io._directories import prepare_directory, result_directory
from fpijax.io._figures import write_figures
from fpijax.io._listing import LISTING, read_listing
from fpijax.io._lock import LOCK, lock_holder
from fpijax.io._results import (
    DirectoryWarning,
    FiguresWarning,
    LinkError,
    ResultsError,
    summary_unit,
)

TINY = {"simulation": {"t_end": 0.05}}


def snapshot(d: Path) -> dict:
    """Relative path → md5 of every file (and '/' for folders) under ``d``."""
    out = {}
    for p in sorted(Path(d).rglob("*")):
        rel = str(p.relative_to(d))
        out[rel] = "/" if p.is_dir() else hashlib.md5(p.read_bytes()).hexdigest()
    return out


def users_folder(d: Path) -> dict:
    d.mkdir(parents=True, exist_ok=True)
    (d / "config.yaml").write_text("name: mine\n")
    (d / "photo.png").write_bytes(b"\x89PNG mine")
    (d / "summary.csv").write_text("mine\n")
    (d / "points").mkdir(exist_ok=True)
    (d / "points" / "keep.txt").write_text("mine")
    return snapshot(d)


def fpijax_folder(d: Path, names=("summary.json", "sub/a.npz")) -> None:
    """A result directory as a finished fpijax writer leaves it."""
    with result_directory(d, command="run"):
        for n in names:
            write_text(d / n, "fpijax")


# ---------------------------------------------------------------------------------------
# The listing and --force
# ---------------------------------------------------------------------------------------


def test_a_writer_lists_what_it_wrote_and_releases_its_lock(tmp_path):
    out = tmp_path / "a" / "b"
    with result_directory(out, command="run"):
        assert (out / LOCK).exists()
        holder = json.loads((out / LOCK).read_text())
        assert holder["pid"] == os.getpid() and holder["command"] == "run"
        write_json(out / "x.json", {"a": 1})
        write_text(out / "sub" / "y.txt", "y")
        lines = (out / LISTING).read_text().splitlines()
        # each entry is in the listing before its file exists (so a kill cannot hide one)
        assert {"file": "x.json"} in map(json.loads, lines)
    assert not (out / LOCK).exists()
    listing = read_listing(out)
    assert listing.files == {"x.json", "sub/y.txt"} and listing.dirs == {"sub"}
    assert listing.complete and listing.command == "run"


def test_nonempty_is_refused_without_force_and_nothing_changes(tmp_path):
    out = tmp_path / "r"
    fpijax_folder(out)
    before = snapshot(out)
    with pytest.raises(ResultsError, match="--force") as err:
        prepare_directory(out, False, command="run")
    assert "--resume" not in str(err.value)
    assert snapshot(out) == before and not (out / LOCK).exists()


def test_force_without_a_listing_is_refused_and_deletes_nothing(tmp_path):
    out = tmp_path / "mine"
    before = users_folder(out)
    with pytest.raises(ResultsError, match="fpijax did not write") as err:
        prepare_directory(out, True, command="run")
    assert "not even with --force" in str(err.value)
    assert snapshot(out) == before


def test_force_removes_exactly_the_listed_files_and_keeps_the_users(tmp_path):
    out = tmp_path / "r"
    fpijax_folder(out, ("summary.json", "traces.npz", "sub/a.npz", "chunks/0-4.npz"))
    (out / "notes.txt").write_text("mine")
    (out / "sub" / "mine.txt").write_text("mine")  # inside a folder fpijax made
    with pytest.warns(DirectoryWarning, match="left"):
        prepare_directory(out, True, command="sweep")
    left = snapshot(out)
    release(out)
    assert set(left) == {"notes.txt", "sub", "sub/mine.txt", LOCK}
    assert set(snapshot(out)) == {"notes.txt", "sub", "sub/mine.txt"}


def test_force_keeps_the_names_in_keep(tmp_path):
    out = tmp_path / "r"
    fpijax_folder(out, ("summary.csv", "chunks/0-4.npz"))
    with result_directory(out, True, keep=("chunks",)):
        assert (out / "chunks" / "0-4.npz").exists() and not (out / "summary.csv").exists()
    assert read_listing(out).files == {"chunks/0-4.npz"}


KILLED_MID_WRITE = (
    "import os, signal, sys; from pathlib import Path\n"
    "from fpijax.io._atomic import write_text; from fpijax.io._claim import claim\n"
    "out = Path(sys.argv[1]); claim(out, 'run'); write_text(out / 'a.json', '{}')\n"
    "real, calls = os.fsync, []\n"
    "def fsync(fd):  # the listing's fsync, then the kill inside the file's own write\n"
    "    calls.append(fd); real(fd) if len(calls) == 1 else os.kill(os.getpid(), 9)\n"
    "os.fsync = fsync\n"
    "write_text(out / 'b.json', 'half')\n"
)


def test_force_after_a_kill_mid_write_removes_its_files_and_temporaries(tmp_path):
    out = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-c", KILLED_MID_WRITE, str(out)], timeout=60)
    assert proc.returncode == -signal.SIGKILL
    names = set(os.listdir(out))
    assert {"a.json", LISTING, LOCK} <= names and not (out / "b.json").exists()
    assert any(n.startswith(".b.json.") and n.endswith(".tmp") for n in names)
    assert read_listing(out).files == {"a.json", "b.json"}  # b.json listed before its write
    with pytest.warns(DirectoryWarning, match="not running.*taking it over"):
        with pytest.raises(ResultsError, match="unfinished fpijax run"):
            prepare_directory(out, False)
    prepare_directory(out, True, command="run")
    assert set(os.listdir(out)) == {LOCK}
    release(out)
    assert os.listdir(out) == []


def test_a_writer_never_replaces_a_file_it_did_not_write(tmp_path):
    out = tmp_path / "r"
    fpijax_folder(out, ("a.json",))
    (out / "b.json").write_text("mine")
    with pytest.warns(DirectoryWarning):
        prepare_directory(out, True)
    try:
        with pytest.raises(ResultsError, match="did not write it"):
            write_text(out / "b.json", "fpijax")
    finally:
        release(out)
    assert (out / "b.json").read_text() == "mine"


def test_a_user_file_with_a_name_the_writer_produces_is_refused_before(tmp_path):
    out = tmp_path / "r"
    fpijax_folder(out, ("a.json",))
    (out / "summary.json").write_text("mine")
    with pytest.raises(ResultsError, match="summary.json"):
        prepare_directory(out, True, command="run", produces=("summary.json",))
    assert (out / "summary.json").read_text() == "mine"


@pytest.mark.parametrize(
    "line", ['{"file": "../outside.txt"}', '{"file": "/etc/passwd"}', '{"dir": "a/../.."}', "{"]
)
def test_a_tampered_listing_is_refused_and_nothing_outside_changes(tmp_path, line):
    out = tmp_path / "r"
    fpijax_folder(out, ("a.json",))
    (tmp_path / "outside.txt").write_text("mine")
    with open(out / LISTING, "a") as f:
        f.write(line + "\n" + '{"file": "a.json"}\n')
    with pytest.raises(ResultsError, match=LISTING):
        prepare_directory(out, True)
    assert (tmp_path / "outside.txt").read_text() == "mine" and (out / "a.json").exists()


def test_a_listed_folder_replaced_by_a_link_out_is_refused_and_not_followed(tmp_path):
    out = tmp_path / "r"
    fpijax_folder(out, ("sub/a.json", "b.json"))
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "a.json").write_text("mine")
    for p in (out / "sub").iterdir():
        p.unlink()
    (out / "sub").rmdir()
    (out / "sub").symlink_to(outside)
    with pytest.raises(LinkError, match=r"r/sub is a symbolic link"):
        with result_directory(out, True):
            pass
    assert (outside / "a.json").read_text() == "mine"
    assert (out / "b.json").exists()  # decided before removing: nothing was removed


@pytest.mark.parametrize("where", ["file", "under-file"])
def test_an_out_that_is_a_file_or_under_one_is_refused(tmp_path, where):
    f = tmp_path / "f"
    f.write_text("mine")
    out = f if where == "file" else f / "sub" / "deeper"
    with pytest.raises(ResultsError, match="is a file"):
        prepare_directory(out, True)
    assert f.read_text() == "mine" and sorted(os.listdir(tmp_path)) == ["f"]


def test_an_unwritable_out_is_refused(tmp_path, monkeypatch):
    out = tmp_path / "ro" / "x"
    (tmp_path / "ro").mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if "ro" in str(p) else real(p, m))
    with pytest.raises(ResultsError, match="permission denied"):
        prepare_directory(out, False)
    assert not out.exists()


def test_folders_made_for_a_refused_writer_are_removed(tmp_path):
    blocker = tmp_path / "a" / "b"
    claim(blocker, "sweep")  # held by this process…
    try:
        code = (
            "import sys; from fpijax._errors import ResultsError\n"
            "from fpijax.io._directories import prepare_directory\n"
            "try:\n    prepare_directory(sys.argv[1], False)\n"
            "except ResultsError as e:\n    print(e); sys.exit(2)\n"
        )
        proc = subprocess.run(
            [sys.executable, "-c", code, str(blocker)], capture_output=True, text=True, timeout=60
        )
    finally:
        release(blocker)
    assert proc.returncode == 2 and f"pid {os.getpid()}" in proc.stdout
    assert "fpijax sweep" in proc.stdout and "running" in proc.stdout
    assert not blocker.exists()  # it was made for the claim, and left empty


# ---------------------------------------------------------------------------------------
# The lock between processes
# ---------------------------------------------------------------------------------------

HOLD = (
    "import sys, time; from fpijax._errors import ResultsError\n"
    "from fpijax.io._claim import claim\n"
    "try:\n    claim(sys.argv[1], 'sweep')\n"
    "except ResultsError as e:\n    print('refused:', e, flush=True); sys.exit(2)\n"
    "print('held', flush=True); time.sleep(float(sys.argv[2]))\n"
)


def _holder(out, seconds):
    return subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out), str(seconds)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_of_writers_started_at_once_exactly_one_proceeds(tmp_path):
    out = tmp_path / "race"
    procs = [_holder(out, 3) for _ in range(4)]
    results = [(p.wait(60), p.stdout.read()) for p in procs]
    assert sorted(rc for rc, _ in results) == [0, 2, 2, 2], results
    for rc, text in results:
        if rc == 2:
            # The holder is named once it has written its details; a writer refused in the
            # instant before that is told so (both race outcomes are correct refusals).
            named = "is being written by pid" in text and "fpijax sweep" in text
            starting = "is being written by another fpijax process (it is starting" in text
            assert named or starting, text


def test_a_second_writer_is_refused_at_once_naming_the_holder(tmp_path):
    out = tmp_path / "held"
    p = _holder(out, 300)  # killed below: 300 s only makes a waiting refusal unmistakable
    try:
        assert p.stdout.readline().strip() == "held"
        assert f"pid {p.pid}" in lock_holder(out)
        t0 = time.perf_counter()
        with pytest.raises(ResultsError, match=f"pid {p.pid} on .*fpijax sweep.*running"):
            prepare_directory(out, True)
        # "At once" means no waiting for the lock (LOCK_NB); a test asserts no wall time
        # (issue 19 item 6), only that the refusal does not hang until the holder ends.
        assert time.perf_counter() - t0 < 300
    finally:
        p.kill()
        p.wait()


def test_the_lock_of_a_killed_writer_is_taken_over_with_a_warning(tmp_path):
    out = tmp_path / "killed"
    p = _holder(out, 60)
    assert p.stdout.readline().strip() == "held"
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert lock_holder(out) is None  # the kernel dropped it
    with pytest.warns(DirectoryWarning, match=f"pid {p.pid} .*not running.*taking it over"):
        prepare_directory(out, False)
    assert json.loads((out / LOCK).read_text())["pid"] == os.getpid()
    release(out)


# ---------------------------------------------------------------------------------------
# Real results: figures, the run/sweep interplay, units, xarray, sel
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_result():
    return fpijax.run({"name": "o", **TINY, "plant": {"m2": 1.5}})


@pytest.fixture(scope="module")
def sweep_result():
    return fpijax.sweep(
        {
            "name": "o",
            **TINY,
            "sweep": {"plant.m2": {"values": [0.8, 1.0, 1.6]}, "plant.kc": {"values": [50, 100]}},
        }
    )


def test_figures_that_fail_are_warnings_and_the_results_stay(tmp_path, run_result, monkeypatch):
    from fpijax.plots import _run

    def broken(*a, **k):
        raise RuntimeError("plotting broke")

    monkeypatch.setattr(_run, "run_figures", broken)  # what the registered figures call
    with pytest.warns(FiguresWarning, match="plotting broke.*complete"):
        run_result.save(tmp_path / "r")
    back = fpijax.load(tmp_path / "r")
    assert back.summary == run_result.summary


def test_one_figure_that_cannot_be_written_does_not_stop_the_others(tmp_path):
    class Fig:
        def __init__(self, ok):
            self.ok = ok

        def savefig(self, buffer, **k):
            if not self.ok:
                raise OverflowError("1e308 on an axis")
            buffer.write(b"png")

    with result_directory(tmp_path / "f"):
        with pytest.warns(FiguresWarning, match="bad.png not written"):
            written = write_figures(tmp_path / "f", lambda: {"bad": Fig(False), "good": Fig(True)})
    assert written == ["good"] and (tmp_path / "f" / "good.png").read_bytes() == b"png"


def test_run_force_over_a_sweep_leaves_nothing_of_it(tmp_path, run_result, sweep_result):
    out = tmp_path / "d"
    sweep_result.save(out)
    assert isinstance(fpijax.load(out), fpijax.SweepResult)
    with pytest.raises(ResultsError, match="finished sweep"):
        run_result.save(out)
    run_result.save(out, force=True)
    names = set(os.listdir(out))
    assert not names & {"manifest.json", "summary.npz", "summary.csv", "map.png"}
    assert isinstance(fpijax.load(out), fpijax.RunResult)
    assert read_listing(out).files == names - {LISTING}


def test_summary_json_carries_units_and_long_names(tmp_path, run_result):
    run_result.save(tmp_path / "r")
    doc = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert doc["sigma_d_max"] == run_result.summary["sigma_d_max"]  # values at the top
    assert doc["units"]["sigma_d_max"] == "rad" and doc["units"]["error_max"] == "m"
    assert doc["units"]["force_max"] == "N" and doc["units"]["sigma_d_ratio"] == "1"
    assert doc["units"]["t_diverged"] == "s"
    assert set(doc["long_names"]) == set(run_result.summary)
    assert "floor" in doc["long_names"]["sigma_d_ratio"]
    assert fpijax.load(tmp_path / "r").summary == run_result.summary


def test_csv_header_and_manifest_carry_units(tmp_path, sweep_result):
    sweep_result.save(tmp_path / "s")
    header = (tmp_path / "s" / "summary.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == [
        "plant.m2 [kg]",
        "plant.kc [N/m]",
        "sigma_d_max [rad]",
        "sigma_d_rms [rad]",
    ]
    assert "error_max [m]" in header and "force_max [N]" in header
    assert "sigma_d_ratio" in header and "overflow" in header and "t_diverged [s]" in header
    manifest = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert manifest["units"]["plant.kc"] == "N/m" and manifest["units"]["phi_max"] == "rad"
    assert set(manifest["long_names"]) >= set(sweep_result.summary)


@pytest.mark.parametrize(
    "plant, units",
    [
        ("two_mass", {"error_max": "m", "force_max": "N", "t_diverged": "s"}),
        ("bergman", {"error_max": "mg/dL", "force_max": "uU/min", "t_diverged": "min"}),
        ("arm2", {"error_max": "rad", "force_max": "N m", "t_diverged": "s"}),
    ],
)
def test_summary_units_follow_the_plant(plant, units):
    from fpijax.plants import get_plant

    decl = get_plant(plant)
    for name, unit in units.items():
        assert summary_unit(name, decl) == unit
    assert summary_unit("sigma_q_max", decl) == "rad"
    assert summary_unit("sigma_d_ratio", decl) == "" and summary_unit("overflow", decl) == ""


def test_sweep_to_xarray_has_cf_units_and_long_names(sweep_result):
    pytest.importorskip("xarray")
    ds = sweep_result.to_xarray()
    for name in [*ds.data_vars, *ds.coords]:
        assert ds[name].attrs.get("units") and ds[name].attrs.get("long_name"), name
    assert ds["sigma_d_max"].attrs["units"] == "rad" and ds["plant.kc"].attrs["units"] == "N/m"
    assert ds["sigma_d_ratio"].attrs["units"] == "1"
    np.testing.assert_array_equal(ds["sigma_d_max"].values, sweep_result.summary["sigma_d_max"])


def test_run_to_xarray(run_result):
    pytest.importorskip("xarray")
    ds = run_result.to_xarray()
    assert ds.sizes["t"] == run_result.summary["cycles"]
    assert set(ds.data_vars) >= set(run_result.traces) - {"t"}
    assert set(ds.data_vars) >= set(run_result.summary)
    assert ds["t"].attrs["units"] == "s" and ds["q2"].attrs["units"] == "m"
    assert ds["force"].attrs["units"] == "N" and ds["r_des"].attrs["units"] == "m/s^4"
    assert ds["sigma_d_max"].ndim == 0 and ds["sigma_d_max"].attrs["units"] == "rad"
    for name in [*ds.data_vars, *ds.coords]:
        assert ds[name].attrs.get("long_name"), name
    np.testing.assert_array_equal(ds["error"].values, run_result.traces["error"])


@pytest.mark.slow  # arm2 compiles slowly; the scalar xarray test stays fast
def test_run_to_xarray_gives_arm2_a_component_dimension():
    pytest.importorskip("xarray")
    result = fpijax.run({"plant": {"type": "arm2"}, "simulation": {"t_end": 0.02}})
    ds = result.to_xarray()
    assert ds["force"].dims == ("t", "component") and list(ds["component"].values) == ["q1", "q2"]
    assert ds["force"].attrs["units"] == "N m" and ds["q1"].dims == ("t",)


def test_sel_says_what_it_chose_and_refuses_outside_the_grid(sweep_result):
    point = sweep_result.sel(m2=1.1, kc=90)
    assert point.selected == {"plant.m2": 1.0, "plant.kc": 100.0}
    assert point["sigma_d_max"] == sweep_result.summary["sigma_d_max"][1, 1]
    assert "plant.m2=1" in repr(point)
    sub = sweep_result.sel(kc=50)
    assert sub.selected == {"plant.kc": 50.0} and sub.shape == (3,)
    assert sub.sel(m2=1.6).selected == {"plant.kc": 50.0, "plant.m2": 1.6}
    with pytest.raises(ValueError, match=r"outside the grid's range 0\.8 … 1\.6"):
        sweep_result.sel(m2=5.0)
    with pytest.raises(ValueError, match="outside"):
        sweep_result.sel(kc=-100)
    with pytest.raises(ValueError, match="finite"):
        sweep_result.sel(m2=float("nan"))
    with pytest.raises(KeyError, match="no axis"):
        sweep_result.sel(m3=1.0)
    assert sweep_result.sel(m2=1.62).selected == {"plant.m2": 1.6}  # within half a step
    assert sweep_result.sel(m2=5.0, strict=False).selected == {"plant.m2": 1.6}


def test_a_result_written_before_laws_were_declarations_still_loads(tmp_path, run_result):
    # Such a config.yaml holds lam and rfpt_K/B/A whichever law ran (the old fixed section).
    import yaml

    run_result.save(tmp_path / "r")
    path = tmp_path / "r" / "config.yaml"
    raw = yaml.safe_load(path.read_text())
    raw["controller"].update({"rfpt_K": -1.0e4, "rfpt_B": 1.0, "rfpt_A": 5.0e-5})
    path.write_text(yaml.safe_dump(raw))
    back = fpijax.load(tmp_path / "r")
    assert back.summary == run_result.summary
    assert "rfpt_K" not in back.config.controller and back.config.controller.lam == 0.5
