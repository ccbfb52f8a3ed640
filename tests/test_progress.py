"""Long work is visible: without a TTY, sweeps print periodic one-line progress."""

import io
import subprocess
import sys

from fpijax.batch._progress import Progress


def test_progress_lines_without_a_tty():
    stream = io.StringIO()
    with Progress(10, "sweep", interval=0.0, stream=stream) as bar:
        for _ in range(5):
            bar.update(2)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 5
    assert lines[0].startswith("sweep: 2/10 points (20 %)") and "ETA" in lines[0]
    assert lines[-1].startswith("sweep: 10/10 points (100 %)")


def test_progress_set_counts_steps_with_a_note():
    stream = io.StringIO()
    with Progress(4, "identify", unit="steps", interval=0.0, stream=stream) as bar:
        for step in range(1, 5):
            bar.set(step, f"loss {1.0 / step:.3e}")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 4 and lines[0].startswith("identify: 1/4 steps (25 %)")
    assert lines[0].endswith("loss 1.000e+00") and "ETA" in lines[0]
    assert lines[-1].startswith("identify: 4/4 steps (100 %)") and "loss 2.500e-01" in lines[-1]


def test_disabled_progress_prints_nothing():
    stream = io.StringIO()
    with Progress(3, "identify", enabled=False, interval=0.0, stream=stream) as bar:
        bar.update(1)
        bar.set(3, "done")
    assert stream.getvalue() == "" and bar.done == 3


def test_cli_sweep_reports_progress_when_stdout_is_a_pipe(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fpijax.cli",
            "sweep",
            "sweeps/m1.yaml",
            "--out",
            str(tmp_path / "m1"),
            "--set",
            "simulation.t_end=0.5",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "points (100 %)" in proc.stderr + proc.stdout
