"""The nominal contract, for every registered nominal and the README's user nominal (as
test_contract runs the plant contract over every plant, and diffrax its order test over
every solver).

For each: its derivatives equal finite differences at sample times; with model = plant the
ratio is 1; every numeric key sweeps, and the swept value reaches the program (a sweep's
point equals a run at that value, and differs from the base point); and a sweep gives the
same bits on 1 and 2 devices.
"""

import itertools
import os
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from test_contract import fd_derivatives
from test_layout import differing, load
from user_nominal_example import example

import fpijax
from fpijax._nominal import derivative_mismatch
from fpijax._params import from_config
from fpijax.config._load import load_config
from fpijax.nominals import NOMINALS, get_nominal, nominal_kinds

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent

# name → (plant type, nominal values, t_end, FD step h): short horizons, steps where a
# 9-point stencil is accurate to ~1e-6 up to order 4 (time units of the plant).
CASES = {
    "vdp": ("two_mass", {}, 0.3, 2e-3),
    "sine": ("duffing", {}, 0.5, 2e-2),
    "sine_arm2": ("arm2", {}, 0.5, 2e-2),  # m = 2: one value or a list of two per key
    "approach": ("bergman", {}, 40.0, 0.6),
    "glucose_descent": ("bergman", {"t_mid": 30.0}, 60.0, 0.3),
}


def _nominal_of(case: str):
    name = "sine" if case == "sine_arm2" else case
    return example()["TARGET"] if name == "glucose_descent" else get_nominal(name)


def cases() -> list[str]:
    """Every registered nominal (a user's one without a case runs on duffing with its Param
    defaults), the README's user nominal, and sine on the two-output arm2."""
    example()  # registers nothing yet: its nominal is registered when first selected
    out = list(CASES)
    for name in nominal_kinds():
        if name not in out:
            out.append(name)
    return out


def case_raw(case: str, **extra) -> dict:
    nominal = _nominal_of(case) if case in CASES else get_nominal(case)
    plant, values, t_end, _ = CASES.get(case, ("duffing", {}, 0.5, 1e-2))
    if case not in CASES:
        values = {k: p.default for k, p in nominal.params.items()}
    return {"plant": {"type": plant}, "nominal": {"kind": nominal, **values},
            "simulation": {"t_end": t_end}, **extra}


def case_config(case: str):
    return load_config(case_raw(case))


def _step(case, cfg):
    return CASES[case][3] if case in CASES else cfg.simulation.t_end / 100


@pytest.mark.parametrize("case", cases())
def test_derivatives_equal_finite_differences(case):
    """y_N^(j) from the declaration against a 9-point stencil of y_N along its own motion
    (the carry advanced by the nominal's advance, RK4 with small steps for vdp), at two
    times; and the C^r check of the doctor finds nothing over [0, t_end]."""
    cfg = case_config(case)
    params, static = from_config(cfg)
    kind, plant = static.nominal, static.plant
    r = min(plant.order, 4)
    p, offset = params.nominal, kind.plant_offset(plant, params.plant)
    h = _step(case, cfg)
    for frac in (0.3, 0.7):
        t0 = frac * cfg.simulation.t_end
        carry = kind.advance(kind.init(p), p, t0, 400)

        def sample(dt, carry=carry, t0=t0):
            # y_N of the chain a run uses (approach's depends on the order asked)
            y = kind.chain(kind.advance(carry, p, dt, 400), t0 + dt, p, r, offset)[0]
            return jnp.broadcast_to(y, (plant.inputs,))

        reference = fd_derivatives(sample, h, r)  # (r + 1, m)
        chain = np.array([np.broadcast_to(v, (plant.inputs,))
                          for v in kind.chain(carry, jnp.asarray(t0), p, r, offset)])
        scale = np.maximum(np.abs(reference), 1e-3 * np.max(np.abs(reference), axis=0))
        np.testing.assert_array_less(np.abs(chain - reference) / scale, 1e-4)
    assert derivative_mismatch(kind, p, plant.order, cfg.simulation.t_end, offset) is None


@pytest.mark.parametrize("case", cases())
def test_with_model_equal_to_plant_the_ratio_is_1(case):
    s = fpijax.run(case_config(case)).summary
    assert not s["diverged"] and s["sigma_d_ratio"] == 1.0 and s["sigma_q_ratio"] == 1.0


def _numeric_keys(cfg):
    return [k for k, spec in cfg.keys.items() if k.startswith("nominal.") and spec.numeric]


def _two_values(cfg, key):
    """The key's value (the first component of a list) and a nearby second one in range."""
    v = cfg.get(key)
    v = float(v[0] if isinstance(v, (list, tuple)) else v)
    span = cfg.keys[key].span
    w = v * 1.05 if v != 0 else min(0.05, 0.05 * span.high)
    assert cfg.keys[key].check(w) is None
    return [v, w]


def sweep_grid(case: str) -> dict:
    """Two values of every numeric nominal key, as a product grid."""
    cfg = case_config(case)
    return {key: {"values": _two_values(cfg, key)} for key in _numeric_keys(cfg)}


@pytest.mark.parametrize("case", cases())
def test_every_numeric_key_sweeps_and_reaches_the_program(case):
    cfg = case_config(case)
    grid = sweep_grid(case)
    keys = list(grid)
    assert keys, f"{case}: no numeric nominal key"
    result = fpijax.sweep(case_raw(case, sweep=grid))
    assert result.summary["error_max"].shape == (2,) * len(keys)
    base = {k: grid[k]["values"][0] for k in keys}
    names = ("sigma_d_max", "error_max", "force_max", "mismatch_max")
    at_base = {n: result.summary[n][(0,) * len(keys)] for n in names}
    run = fpijax.run(cfg, **base).summary
    for n in names:
        np.testing.assert_allclose(run[n], at_base[n], rtol=1e-9, err_msg=n)
    for i, key in enumerate(keys):
        index = tuple(int(j == i) for j in range(len(keys)))
        point = {**base, key: grid[key]["values"][1]}
        swept = {n: result.summary[n][index] for n in names}
        assert swept != at_base, f"{key}: the swept value did not reach the program"
        run = fpijax.run(cfg, **point).summary
        for n in names:  # another program (no batched key): equal to rounding, not bitwise
            np.testing.assert_allclose(run[n], swept[n], rtol=1e-9, err_msg=f"{key} {n}")


WORKER = """
import sys
sys.path.insert(0, sys.argv[3])
import numpy as np
import fpijax
from test_nominal_contract import case_raw, sweep_grid
devices, out = int(sys.argv[1]), sys.argv[2]
for case in sys.argv[4:]:
    for batch in (1, 4096):
        r = fpijax.sweep(case_raw(case, sweep=sweep_grid(case)), batch_size=batch,
                         devices=devices)
        assert r.manifest["device_count"] == devices, r.manifest["device_count"]
        np.savez(f"{out}/{case}-{batch}.npz", **r.summary)
"""


@pytest.fixture(scope="module")
def layouts(tmp_path_factory):
    """{devices: {(case, batch): summaries}}, one fresh process per device count."""
    base = tmp_path_factory.mktemp("nominal_layouts")
    shipped = [c for c in CASES]
    out = {}
    for devices in (1, 2):
        env = {**os.environ, "FPIJAX_CACHE_DIR": str(base / f"cache{devices}")}
        folder = base / f"d{devices}"
        folder.mkdir()
        proc = subprocess.run(
            [sys.executable, "-c", WORKER, str(devices), str(folder), str(TESTS), *shipped],
            capture_output=True, text=True, timeout=900, env=env, cwd=ROOT,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[devices] = {(c, b): load(folder / f"{c}-{b}.npz") for c in shipped
                        for b in (1, 4096)}
    return out


@pytest.mark.slow  # test_devices.py holds 1 = 2 devices for the default nominal.
@pytest.mark.parametrize("case", list(CASES))
def test_a_sweep_gives_the_same_bits_on_1_and_2_devices(layouts, case):
    want = layouts[1][case, 4096]
    assert np.isfinite(want["sigma_d_max"]).any()
    for devices, batch in itertools.product((1, 2), (1, 4096)):
        assert differing(layouts[devices][case, batch], want) == {}, (devices, batch)


def test_every_shipped_nominal_is_registered_and_has_a_case():
    assert {"vdp", "sine", "approach"} <= set(nominal_kinds())
    for name in ("vdp", "sine", "approach"):
        assert NOMINALS.is_builtin(get_nominal(name)) and name in CASES
    assert not NOMINALS.is_builtin(example()["TARGET"])
