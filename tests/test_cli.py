"""The CLI as an attacker and a new user meet it: output directories that cannot hurt,
refusals before computing with hints that work, one writer per directory, figures that
never take results down, tables with units, estimates before running, warnings for input
that would be ignored, and correct help texts."""

import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import fpijax
from fpijax.cli import main
from fpijax.io._atomic import write_json
from fpijax.io._claim import claim, release
from fpijax.io._listing import LISTING
from fpijax.io._lock import LOCK

REPO = Path(__file__).resolve().parents[1]
TINY = "simulation: {t_end: 0.05}\n"
SWEEP = "sweep:\n  plant.m2: {values: [0.8, 1.2]}\n"


def snapshot(d: Path) -> dict:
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
    (d / "points").mkdir()
    (d / "points" / "keep.txt").write_text("mine")
    return snapshot(d)


@pytest.fixture
def cfg(tmp_path, monkeypatch):
    """A tiny config ``m.yaml`` (two grid points) in a scratch working directory."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.yaml").write_text("name: m\n" + TINY + SWEEP)
    return "m.yaml"


def cli(*args, timeout=300, **kw):
    return subprocess.run(
        [sys.executable, "-m", "fpijax.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=kw.pop("cwd", REPO),
        **kw,
    )


def test_run_and_sweep_have_their_own_default_directories_and_hints(cfg, capsys):
    assert main(["sweep", cfg, "--resume"]) == 0
    err = capsys.readouterr().err
    assert "--resume" in err and "nothing to resume" in err  # a hint that cannot work: said
    assert main(["run", cfg]) == 0
    captured = capsys.readouterr()
    assert "sweep: section (plant.m2) is not used" in captured.err
    assert Path("results/m/manifest.json").exists() and Path("results/m-run/summary.json").exists()
    # the refusal of a second run suggests what works for a run: --force, not --resume
    assert main(["run", cfg]) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--force" in err and "--resume" not in err
    # run --force over the sweep leaves nothing of the sweep
    assert main(["run", cfg, "--out", "results/m", "--force"]) == 0
    left = set(os.listdir("results/m"))
    assert not left & {"manifest.json", "summary.npz", "summary.csv", "map.png", LOCK}
    assert isinstance(fpijax.load("results/m"), fpijax.RunResult)


def test_an_interrupted_sweep_is_offered_resume_and_a_run_is_not(cfg, capsys):
    out = Path("results/m")
    claim(out, "sweep")  # as an interrupted sweep leaves it: a plan and a listing
    write_json(out / "chunks" / "plan.json", {"format": 2})
    release(out, complete=False)
    assert main(["sweep", cfg]) == 2
    err = capsys.readouterr().err
    assert "interrupted sweep" in err and "--resume" in err and "Traceback" not in err
    assert main(["run", cfg, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--resume" not in err and "--force" in err


def test_a_config_named_dotdot_writes_nothing(tmp_path, monkeypatch, capsys):
    work = tmp_path / "w" / "sub"
    before = users_folder(work)
    monkeypatch.chdir(work)
    (tmp_path / "dots.yaml").write_text("name: '..'\n" + TINY)
    for command in ("run", "sweep"):
        assert main([command, str(tmp_path / "dots.yaml"), "--force"]) == 2
        assert "name" in capsys.readouterr().err
    assert snapshot(work) == before and sorted(os.listdir(tmp_path / "w")) == ["sub"]


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_force_into_the_users_folder_is_refused_before_computing(cfg, capsys, command):
    before = users_folder(Path("mine"))
    assert main([command, cfg, "--out", "mine", "--force"]) == 2
    out, err = capsys.readouterr()
    assert "fpijax did not write" in err and "not even with --force" in err
    assert "compiling" not in out and snapshot(Path("mine")) == before


@pytest.mark.parametrize("command", ["run", "sweep"])
@pytest.mark.parametrize("where", ["file", "under-file"])
def test_an_out_that_is_a_file_or_under_one_is_refused_before_computing(
    cfg, capsys, command, where
):
    Path("f").write_text("mine")
    out = "f" if where == "file" else "f/sub"
    assert main([command, cfg, "--out", out]) == 2
    stdout, err = capsys.readouterr()
    assert "is a file" in err and "compiling" not in stdout
    assert Path("f").read_text() == "mine"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a chmod 555 folder")
def test_an_unwritable_out_is_refused_before_computing(cfg, capsys):
    Path("ro").mkdir()
    os.chmod("ro", 0o555)
    try:
        assert main(["run", cfg, "--out", "ro/x"]) == 2
        assert "permission denied" in capsys.readouterr().err
    finally:
        os.chmod("ro", 0o755)


def test_two_sweeps_started_into_one_directory_exactly_one_proceeds(tmp_path):
    config = tmp_path / "m.yaml"
    config.write_text("name: m\n" + TINY + SWEEP)
    out = tmp_path / "race"
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "fpijax.cli", "sweep", str(config), "--out", str(out)]
            + ["--set", f"simulation.t_end={t}"],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for t in (0.05, 0.06)
    ]
    results = [(p.wait(300), p.stderr.read()) for p in procs]
    assert sorted(rc for rc, _ in results) == [0, 2], results
    winner = next(i for i, (rc, _) in enumerate(results) if rc == 0)
    loser = results[1 - winner][1]
    assert "is being written by pid" in loser and "Traceback" not in loser
    manifest = json.loads((out / "manifest.json").read_text())
    t_end = manifest["config"]["simulation"]["t_end"]
    assert t_end == (0.05, 0.06)[winner]
    row = (out / "summary.csv").read_text().splitlines()[1]  # one writer wrote both files
    assert row.split(",")[1] == repr(float(fpijax.load(out).summary["sigma_d_max"][0]))


def test_a_killed_run_is_taken_over_with_a_warning(tmp_path):
    out = tmp_path / "killed"
    slow = held("run", "run", "sweeps/exact.yaml", "--out", str(out))
    try:
        assert held_lines(slow)[-1] == "held"  # mid-computation, the lock held
        assert (out / LOCK).exists()
        slow.send_signal(signal.SIGKILL)
        slow.wait(30)
    finally:
        slow.kill()
    assert (out / LOCK).exists()
    proc = cli("run", "sweeps/exact.yaml", "--out", str(out), "--set", "simulation.t_end=0.05")
    assert proc.returncode == 0, proc.stderr
    assert f"pid {slow.pid}" in proc.stderr and "taking it over" in proc.stderr
    assert not (out / LOCK).exists() and (out / LISTING).exists()


def held(where, *args):
    """The CLI held at ``where`` (tests/held_cli.py): it prints "held" there and waits for
    the test's signal, so the signal never races the computation."""
    return subprocess.Popen(
        [sys.executable, str(REPO / "tests" / "held_cli.py"), where, *args],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def held_lines(proc) -> list[str]:
    """The stdout lines of a :func:`held` process up to its "held" (or its end)."""
    lines = []
    for line in proc.stdout:
        lines.append(line.strip())
        if lines[-1] == "held":
            break
    return lines


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_a_plotting_failure_is_a_warning_and_the_results_stay(cfg, capsys, monkeypatch, command):
    from fpijax.plots import _run, _sweep

    def broken(*a, **k):
        raise OverflowError("values of 1e308 on an axis")

    # what the figures registered for the results call
    if command == "run":
        monkeypatch.setattr(_run, "run_figures", broken)
    else:
        monkeypatch.setattr(_sweep, "sweep_figures", broken)
    assert main([command, cfg, "--out", "o"]) == 0
    err = capsys.readouterr().err
    assert "fpijax: warning: figures not drawn (OverflowError" in err and "complete" in err
    loaded = fpijax.load("o")
    assert isinstance(loaded, fpijax.RunResult if command == "run" else fpijax.SweepResult)


def test_printed_tables_carry_units(cfg, capsys):
    assert main(["run", cfg, "--out", "r"]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  ")}
    assert rows["sigma_d_max"][-1] == "rad" and rows["error_max"][-1] == "m"
    assert rows["force_max"][-1] == "N" and rows["phi_max"][-1] == "rad"
    assert rows["sigma_d_ratio"][-1] != "rad"  # dimensionless: no unit column
    assert rows["wall_seconds"][-1] == "s"
    assert main(["sweep", cfg, "--out", "s"]) == 0
    out = capsys.readouterr().out
    assert "floor" in out and "grid min" in out and "unit" in out
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  ")}
    assert rows["sigma_d_max"][-1] == "rad" and rows["error_max"][-1] == "m"


@pytest.mark.slow  # a bergman CLI run; the two_mass units test stays fast
def test_a_bergman_run_prints_the_patients_units(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cmd = ["run", str(REPO / "sweeps/bergman.yaml"), "--out", "b", "--set", "simulation.t_end=20"]
    assert main(cmd) == 0
    rows = {
        line.split()[0]: line.split()
        for line in capsys.readouterr().out.splitlines()
        if line.startswith("  ")
    }
    assert rows["error_max"][-1] == "mg/dL" and rows["force_max"][-1] == "uU/min"


def test_check_estimates_run_time_and_memory(capsys):
    assert main(["check", str(REPO / "sweeps/m2_kc.yaml")]) == 0
    out = capsys.readouterr().out
    assert "272 points" in out and "estimates" in out
    assert "fpijax run:" in out and "fpijax sweep:" in out and "memory" in out
    assert "plant.kc: 17 values from 2000 to 50000 N/m" in out


def test_check_and_the_refusals_use_one_byte_unit(capsys):
    args = [str(REPO / "sweeps/exact.yaml"), "--set", "simulation.t_end=1e5"]
    assert main(["check", *args]) == 0
    captured = capsys.readouterr()
    need = captured.err.split("need about ")[1].split(" of memory")[0]
    assert need.endswith(" GiB") and f"memory about {need} (traces)" in captured.out
    assert " GB" not in captured.out and " kB" not in captured.out


def test_the_cost_model_estimates_and_refuses_without_jax():
    from fpijax.config import load_config
    from fpijax.config._cost import check_duration, duration_text, estimate_cost
    from fpijax.config._cost import CYCLE_SECONDS

    config = load_config({"simulation": {"t_end": 100.0}})
    cost = estimate_cost(config)
    assert cost["cycles"] == 100_000 and "points" not in cost and cost["measured"]
    # the run and its floor batched (2 points: at least the per-cycle overhead) and traced
    assert cost["run_seconds"] >= 100_000 * (CYCLE_SECONDS + 1 / cost["run_rate"])
    check_duration(cost, 1.0, sweep=False)
    with pytest.raises(fpijax.ConfigError, match="more than --max-hours 1e-05"):
        check_duration(cost, 1e-5, sweep=False)
    assert [duration_text(s) for s in (1e-3, 6.7, 90, 6660, float("inf"))] == [
        "under 0.01 s", "6.7 s", "1.5 min", "1.85 h", "forever"
    ]


def test_set_on_a_swept_key_is_warned(capsys):
    args = [str(REPO / "sweeps/m2_kc.yaml"), "--set", "plant.m2=3"]
    assert main(["check", *args]) == 0
    err = capsys.readouterr().err
    assert "--set plant.m2=3 is not used" in err and "sweep axis plant.m2" in err


def test_sweep_without_a_sweep_section_is_refused(tmp_path, capsys):
    (tmp_path / "one.yaml").write_text("name: one\n" + TINY)
    assert main(["sweep", str(tmp_path / "one.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "no sweep: section" in capsys.readouterr().err and not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "command, words",
    [
        ("run", ["sweeps/exact.yaml", "results/<name>-run/", "only the files fpijax wrote"]),
        ("sweep", ["sweeps/m2.yaml", "results/<name>/", "--resume", "--rebuild-plan"]),
        ("check", ["estimate"]),
        ("sensitivity", ["sweeps/exact.yaml"]),
        ("gsa", ["sweeps/gsa.yaml"]),
        ("identify", ["sweeps/identify.yaml"]),
    ],
)
def test_help_texts(capsys, command, words):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for word in words:
        assert word in text, (command, word)


def test_work_beyond_the_resources_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "big"
    args = ["run", str(REPO / "sweeps/exact.yaml"), "--out", str(out)]
    assert main([*args, "--set", "simulation.t_end=1e5"]) == 2  # 1e8 cycles of traces
    assert "resources:" in capsys.readouterr().err and not out.exists()
    assert main([*args, "--set", "simulation.t_end=100", "--max-hours", "1e-5"]) == 2
    err = capsys.readouterr().err
    assert "--max-hours 1e-05" in err and "cycles/s" in err and not out.exists()
    sweep = ["sweep", str(REPO / "sweeps/m2_kc.yaml"), "--out", str(out), "--max-hours"]
    assert main([*sweep, "1e-6"]) == 2
    assert "272 points" not in capsys.readouterr().out and not out.exists()
    for bad in ("0", "nan", "-1"):
        assert main([*sweep, bad]) == 2
        assert "--max-hours" in capsys.readouterr().err
    assert not out.exists()  # (the retired --peer-timeout's refusal: tests/test_dask.py)


def test_sigterm_releases_the_directory_cleanly(tmp_path):
    out = tmp_path / "term"
    p = held("run", "run", "sweeps/exact.yaml", "--out", str(out))
    try:
        lines = held_lines(p)
        assert "compiling and simulating" in lines[0] and lines[-1] == "held"
        assert (out / LOCK).exists()
        p.send_signal(signal.SIGTERM)
        rc = p.wait(120)  # bounds a hang only
    finally:
        p.kill()
    err = p.stderr.read()
    assert rc == 143 and "terminated (SIGTERM)" in err and "Traceback" not in err
    assert not (out / LOCK).exists() and "--resume" not in err
