"""Plants from installed packages: the entry-point group ``fpijax.plants``.

A real distribution is laid out in a temporary directory (a module plus a ``.dist-info``
with ``entry_points.txt``), which ``importlib.metadata`` discovers on ``sys.path`` exactly as
it discovers a pip-installed one. A YAML config then names the plant and the CLI runs it.
"""

import json
import subprocess
import sys
import textwrap

PLANT_MODULE = textwrap.dedent(
    """
    import fpijax

    def field(s, u, p):
        x, v = s
        return (v, (u - p.c * v - p.k * x) / p.m)

    OSCILLATOR = fpijax.Plant(
        name="ep_oscillator",
        states=("x", "v"),
        outputs=("x",),
        order=2,
        params={
            "m": fpijax.Param(1.0, "kg", 0.0, 10.0, "mass", positive=True),
            "c": fpijax.Param(0.2, "N s/m", 0.0, 10.0, "damping"),
            "k": fpijax.Param(4.0, "N/m", 0.0, 100.0, "stiffness"),
        },
        vector_field=field,
        output=lambda s, p: s[0],
        units={"x": "m", "v": "m/s", "y": "m", "u": "N", "t": "s"},
        defaults={
            "nominal": {"kind": "sine", "amplitude": 0.1, "omega": 1.0, "offset": 0.0},
            "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 100.0},
            "simulation": {"t_end": 1.0},
        },
    )
    """
)


def install_fake_distribution(root):
    (root / "ep_plants.py").write_text(PLANT_MODULE)
    info = root / "ep_plants-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: ep-plants\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[fpijax.plants]\nep_oscillator = ep_plants:OSCILLATOR\n"
    )


def test_an_installed_plant_is_found_by_plant_type_from_the_cli(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    install_fake_distribution(site)
    config = tmp_path / "osc.yaml"
    config.write_text("plant:\n  type: ep_oscillator\n  k: 5.0\n")
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"}
    import os

    env = {**os.environ, **env}
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "run", str(config), "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"] is False and summary["sigma_d_max"] > 0
    keys = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "keys", "--plant", "ep_oscillator"],
        capture_output=True, text=True, env=env, timeout=60,
    )
    assert keys.returncode == 0 and "plant.k" in keys.stdout and "N/m" in keys.stdout


def test_an_unknown_plant_type_names_the_known_ones(tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text("plant:\n  type: nonesuch\n")
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "check", str(config)],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert "plant.type" in proc.stderr and "'nonesuch'" in proc.stderr
    assert "two_mass" in proc.stderr and "bergman" in proc.stderr
    assert "Traceback" not in proc.stderr
