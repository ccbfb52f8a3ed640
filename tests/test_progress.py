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
