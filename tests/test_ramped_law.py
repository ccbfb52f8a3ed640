"""The README's user law (docs/examples/ramped_law.py): the rotation with λ ramped in over K
cycles, K = ``controller.ramp_K`` a key of the law alone, swept from Python; K = 1 is the
rotation, and the example script runs."""

import subprocess
import sys
from pathlib import Path

import numpy as np

import fpijax
from fpijax._names import REAL_SUMMARIES

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "ramped_law.py"
sys.path.insert(0, str(EXAMPLE.parent))  # one module object: a second RAMPED would be refused
from ramped_law import RAMPED  # noqa: E402

BASE = {"plant": {"m2": 1.5}, "simulation": {"t_end": 0.5}}


def test_k_1_is_the_rotation_bitwise():
    rotation = fpijax.run(BASE)
    ramped = fpijax.run({**BASE, "controller": {"law": RAMPED, "ramp_K": 1.0}})
    for name in REAL_SUMMARIES + ("sigma_d_ratio", "sigma_q_ratio", "overflow", "diverged"):
        assert np.array_equal(ramped.summary[name], rotation.summary[name], equal_nan=True), name
    for name in ("r_def", "sigma_d", "phi", "force"):
        assert np.array_equal(ramped.traces[name], rotation.traces[name]), name


def test_a_sweep_over_k_equals_the_runs_and_the_ramp_acts():
    values = [1.0, 10.0, 100.0]
    swept = fpijax.sweep({**BASE, "controller": {"law": RAMPED},
                          "sweep": {"controller.ramp_K": {"values": values}}})
    for i, K in enumerate(values):
        run = fpijax.run({**BASE, "controller": {"law": RAMPED, "ramp_K": K}}).summary
        np.testing.assert_allclose(swept.summary["sigma_d_max"][i], run["sigma_d_max"],
                                   rtol=1e-12)
    assert len(np.unique(swept.summary["error_max"])) == 3  # each K reaches the program


def test_phi_of_the_first_cycles_follows_the_ramp():
    """r_def,n − r_def,n−1 is set by λ_n = λ·min(1, (n + 1)/K): check λ_n from the traced
    angles θ = arcsin(r/D) (SPEC §3's scalar form), independently of the law's code."""
    K, lam = 40.0, 0.5
    res = fpijax.run({**BASE, "controller": {"law": RAMPED, "ramp_K": K, "lam": lam}})
    tr, D = res.traces, res.config.controller.D
    theta = {k: np.arcsin(tr[k] / D) for k in ("r_def", "r_real", "r_des")}
    for n in (1, 5, 20, 39, 60):
        step = theta["r_def"][n] - theta["r_def"][n - 1]
        full = theta["r_des"][n] - theta["r_real"][n - 1]
        np.testing.assert_allclose(step / full, lam * min(1.0, (n + 1) / K), rtol=1e-6)


def test_the_ramp_key_exists_under_the_user_law_only():
    with np.testing.assert_raises_regex(fpijax.ConfigError, r"controller\.ramp_K: unknown key"):
        fpijax.load_config({"controller": {"ramp_K": 3.0}})
    cfg = fpijax.load_config({"controller": {"law": RAMPED}})
    assert cfg.controller.law == "ramped_rotation" and cfg.controller.ramp_K == 1.0


def test_the_example_script_runs():
    proc = subprocess.run([sys.executable, str(EXAMPLE)], capture_output=True, text=True,
                          timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "K =  100" in proc.stdout
