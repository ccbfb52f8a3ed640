"""Nominals from installed packages: the entry-point group ``fpijax.nominals``.

A real distribution is laid out in a temporary directory (a module plus a ``.dist-info``
with ``entry_points.txt``), which ``importlib.metadata`` discovers on ``sys.path`` as it
discovers a pip-installed one. A YAML config then names the nominal, the CLI runs it, and
sweeps one of its keys.
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from helpers import fake_distribution

NOMINAL_MODULE = textwrap.dedent(
    """
    import jax.numpy as jnp
    import fpijax

    CHIRP = fpijax.Nominal.from_function(
        "ep_chirp",
        lambda t, p: p.amplitude * jnp.sin(p.omega0 * t + 0.5 * p.rate * t * t),
        params={
            "amplitude": fpijax.Param(0.1, "{y}", 0.0, 10.0, "chirp amplitude"),
            "omega0": fpijax.Param(1.0, "rad/{t}", 0.0, 100.0, "start frequency"),
            "rate": fpijax.Param(0.5, "rad/{t}^2", 0.0, 100.0, "frequency ramp"),
        },
        doc="a linear chirp",
    )
    """
)


def install(root):
    fake_distribution(root, "ep_nominals", NOMINAL_MODULE,
                      "[fpijax.nominals]\nep_chirp = ep_nominals:CHIRP\n")


@pytest.mark.slow  # test_extender_package.py selects installed plug-ins from YAML, unmarked.
def test_an_installed_nominal_is_selected_from_yaml_by_the_cli(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    install(site)
    config = tmp_path / "chirp.yaml"
    config.write_text(
        "plant:\n  type: duffing\nnominal:\n  kind: ep_chirp\n  rate: 0.8\n"
        "simulation:\n  t_end: 2.0\n"
    )
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "PYTHONPATH": path, "PATH": "/usr/bin:/bin"}
    out = tmp_path / "out"
    keys = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "keys", "--plant", "duffing"],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert keys.returncode == 0, keys.stderr
    rows = [line for line in keys.stdout.splitlines() if line.startswith("nominal.rate")]
    assert rows and "rad/s^2" in rows[0] and "[0, 100]" in rows[0], keys.stdout
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "run", str(config), "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(next(out.rglob("summary.json")).read_text())
    assert summary["diverged"] is False and np.isfinite(summary["error_max"])
    swept = tmp_path / "swept"
    config.write_text(config.read_text() + "sweep:\n  nominal.rate: {values: [0.5, 0.8]}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "sweep", str(config), "--out", str(swept)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    with np.load(next(swept.rglob("summary.npz"))) as data:
        error = data["error_max"]
    # The swept key reaches the program: rate 0.8 is the single run above.
    assert error.shape == (2,) and error[0] != error[1]
    assert abs(error[1] - summary["error_max"]) <= 1e-9 * summary["error_max"]
