"""Reproducibility: a point's summaries do not depend on the layout (devices, batch size)
that computed it, bit for bit, and equal ``fpijax run`` at that point to 1e-10.

A sweep batches only the keys that vary across its points (issue 18: batching all eleven
two_mass parameters cost 1.26x); a run batches those that differ between it and its floor.
XLA rounds a shared scalar's terms differently from a batched lane's, so the two programs
agree to a few ulp (measured: 2e-14 relative for sigma_d_max, 1.2e-12 for a ratio over a
floor of tiny angles), not bit for bit."""

import json
import subprocess
import sys

import numpy as np
import pytest

import fpijax
from fpijax._names import RESULT_NAMES

CONFIG = {
    "simulation": {"t_end": 1.0},
    "sweep": {
        "plant.m2": {"start": 0.5, "stop": 2.0, "num": 7},
        "plant.b1": {"values": [0.0, 0.3]},
    },
}

CODE = """
import json, sys, numpy as np, fpijax
cfg = json.loads(sys.argv[1])
r = fpijax.sweep(cfg, batch_size=int(sys.argv[2]), devices=int(sys.argv[3]))
print(json.dumps({k: np.asarray(v, float).ravel().tolist() for k, v in r.summary.items()}))
"""


def sweep_in_process(batch, devices):
    out = subprocess.run(
        [sys.executable, "-c", CODE, json.dumps(CONFIG), str(batch), str(devices)],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return json.loads(out.stdout.splitlines()[-1])


def test_layouts_give_bitwise_equal_summaries():
    # one point per device, two, and everything on one device
    layouts = [(2, 2), (4, 2), (14, 1), (3, 1)]
    results = [sweep_in_process(*layout) for layout in layouts]
    for layout, other in zip(layouts[1:], results[1:]):
        for name in RESULT_NAMES:
            assert np.array_equal(
                np.asarray(other[name]), np.asarray(results[0][name]), equal_nan=True
            ), (layout, name)


def test_run_equals_the_sweep_at_the_same_point():
    sweep = fpijax.sweep(CONFIG)
    for i, m2 in enumerate(sweep.axes[0].values[::3]):
        for j, b1 in enumerate(sweep.axes[1].values):
            run = fpijax.run(CONFIG, **{"plant.m2": float(m2), "plant.b1": float(b1)}).summary
            for name in RESULT_NAMES:
                got, want = run[name], sweep.summary[name][3 * i, j]
                if name == "t_diverged" and np.isnan(got):
                    assert np.isnan(want)
                elif isinstance(got, float):
                    assert got == pytest.approx(want, rel=1e-10, abs=1e-300), (m2, b1, name)
                else:
                    assert got == want, (m2, b1, name, got, want)
