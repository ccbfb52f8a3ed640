"""The contract of every registered adaptive law and kinematic design, as diffrax runs its
order test over every solver: the shipped ones, the installed ones and the README's user law
(docs/examples/ramped_law.py).

- with model = plant, σ_d max is the exact-model floor (ratio 1), and a law's σ_d shortcut
  equals ∠_D(r_real, r_def) computed here from the traces in NumPy;
- every numeric key of a declaration sweeps, and the swept value reaches the program: each
  point equals a run with that value, and the points differ;
- forward-mode derivatives (fpijax.sensitivity) equal central finite differences;
- 1 and 2 devices give the same bits.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fpijax
from fpijax.kinematics import get_kinematic
from fpijax.laws import get_law

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "examples"))
from ramped_law import RAMPED  # noqa: E402

T_END = 0.3  # two_mass, 300 cycles: enough to adapt
ERROR = {"m2": 1.5}  # a parameter error, so that the law has something to do
# Base values away from a kink: the ramp's min(1, (n + 1)/K) has one where n + 1 = K.
BASE = {"ramped_rotation": {"ramp_K": 50.5}}


def laws():
    return [get_law(n) for n in fpijax.law_names()] + [RAMPED]


def kinematics():
    return [get_kinematic(n) for n in fpijax.kinematic_names()]


def config(decl, plant=None, **controller) -> dict:
    """two_mass with ``decl`` selected (a Law or a Kinematic), the other at its default."""
    key = "law" if isinstance(decl, fpijax.Law) else "kinematic"
    controller = {key: decl, **BASE.get(decl.name, {}), **controller}
    return {"plant": dict(ERROR if plant is None else plant), "simulation": {"t_end": T_END},
            "controller": controller}


def numeric_keys(decl) -> list[str]:
    """The declaration's own keys, and Lambda for a kinematic design (it reads it)."""
    keys = [f"controller.{k}" for k in decl.params]
    return keys + (["controller.Lambda"] if isinstance(decl, fpijax.Kinematic) else [])


def base_value(decl, key: str) -> float:
    return float(fpijax.load_config(config(decl)).get(key))


def other_value(decl, key: str) -> float:
    """A second allowed value, 20 % from the base (inside the key's declared range)."""
    v = base_value(decl, key)
    name = key.split(".")[1]
    param = decl.params.get(name)
    for candidate in (0.8 * v, 1.2 * v, v + 1.0):
        if param is None or param.problem(candidate) is None:
            return candidate
    raise AssertionError(key)


def cases(what):
    return [pytest.param(d, id=d.name) for d in what()]


def key_cases():
    return [pytest.param(d, k, id=f"{d.name}-{k.split('.')[1]}")
            for d in laws() + kinematics() for k in numeric_keys(d)]


def derivative_cases():
    """key_cases less a vector Λ (backstepping's list of r + 1: not one differentiable key)."""
    return [c for c in key_cases()
            if not (c.values[1] == "controller.Lambda" and c.values[0].lambda_list)]


def angle_d(a, b, D):
    """∠_D(a, b) = 2·atan2(|â − b̂|, |â + b̂|) of SPEC §4, for scalar signals, in NumPy."""
    def aug(x):
        return np.stack([x / D, np.sqrt(1.0 - (x / D) ** 2)], axis=-1)

    ua, ub = aug(a), aug(b)
    return 2 * np.arctan2(np.linalg.norm(ua - ub, axis=-1), np.linalg.norm(ua + ub, axis=-1))


@pytest.mark.parametrize("decl", cases(laws) + cases(kinematics))
def test_with_model_equal_to_plant_sigma_d_is_the_floor(decl):
    exact = fpijax.run(config(decl, plant={}))
    s = exact.summary
    assert s["sigma_d_ratio"] == 1.0 and not s["diverged"]
    wrong = fpijax.run(config(decl)).summary
    # The floor of the wrong plant's run is this very configuration with model = plant.
    np.testing.assert_allclose(wrong["sigma_d_max"] / wrong["sigma_d_ratio"], s["sigma_d_max"],
                               rtol=1e-12)
    assert wrong["sigma_d_ratio"] > 1.0
    tr, D = exact.traces, exact.config.controller.D
    np.testing.assert_allclose(tr["sigma_d"], angle_d(tr["r_real"], tr["r_def"], D),
                               rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize(("decl", "key"), key_cases())
def test_every_numeric_key_sweeps_and_reaches_the_program(decl, key):
    values = [base_value(decl, key), other_value(decl, key)]
    swept = fpijax.sweep({**config(decl), "sweep": {key: {"values": values}}})
    for i, v in enumerate(values):
        single = fpijax.run(config(decl), **{key: v}).summary
        for name in ("sigma_d_max", "error_max", "mismatch_max", "force_max"):
            np.testing.assert_allclose(swept.summary[name][i], single[name], rtol=1e-12,
                                       err_msg=f"{key}={v}: {name}")
    assert swept.summary["error_max"][0] != swept.summary["error_max"][1]


@pytest.mark.parametrize(("decl", "key"), derivative_cases())
def test_forward_mode_derivative_equals_finite_differences(decl, key):
    v = base_value(decl, key)
    h = 1e-5 * abs(v)
    result = fpijax.sensitivity(config(decl), keys=[key], summaries=["error_rms", "sigma_d_rms"])
    fd = fpijax.sweep({**config(decl), "sweep": {key: {"values": [v - h, v + h]}}}).summary
    for name in ("error_rms", "sigma_d_rms"):
        central = (fd[name][1] - fd[name][0]) / (2 * h)
        exact = result.d_abs[name][key]
        assert math.isfinite(exact)
        np.testing.assert_allclose(exact, central, rtol=1e-4, atol=1e-9 * abs(fd[name][0]) / h,
                                   err_msg=f"∂{name}/∂{key}")


WORKER = """
import json, sys
sys.path.insert(0, sys.argv[3])
import numpy as np
from test_law_contract import layout_cases
import fpijax
devices, out = int(sys.argv[1]), sys.argv[2]
for name, cfg in layout_cases():
    r = fpijax.sweep(cfg, batch_size=3, devices=devices)
    assert r.manifest["device_count"] == devices, r.manifest["device_count"]
    np.savez(f"{out}/{name}.npz", **r.summary)
"""


def layout_cases():
    """(name, sweep config): 7 points of the first numeric key of every declaration."""
    out = []
    for decl in laws() + kinematics():
        key = numeric_keys(decl)[0]
        lo, hi = sorted([base_value(decl, key), other_value(decl, key)])
        out.append((decl.name, {**config(decl), "sweep": {key: {"start": lo, "stop": hi,
                                                               "num": 7}}}))
    return out


@pytest.mark.slow  # test_devices.py holds 1 = 2 devices for the default law and design.
def test_one_and_two_devices_give_the_same_bits(tmp_path):
    got = {}
    for devices in (1, 2):
        out = tmp_path / f"d{devices}"
        out.mkdir()
        env = {**os.environ, "FPIJAX_CACHE_DIR": str(tmp_path / f"cache{devices}")}
        proc = subprocess.run(
            [sys.executable, "-c", WORKER, str(devices), str(out), str(ROOT / "tests")],
            capture_output=True, text=True, timeout=900, env=env, cwd=ROOT,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        got[devices] = {p.stem: dict(np.load(p)) for p in out.glob("*.npz")}
    assert set(got[1]) == {name for name, _ in layout_cases()}
    for name, want in got[1].items():
        for key, value in want.items():
            assert np.array_equal(got[2][name][key], value, equal_nan=True), (name, key)
        assert np.isfinite(want["sigma_d_max"]).all(), name
    json.dumps(list(got[1]))  # the names are plain strings
