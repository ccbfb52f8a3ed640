"""Sharding a sweep's batch over several CPU devices changes no number."""

import subprocess
import sys

import numpy as np

CODE = """
import sys, numpy as np, fpijax
r = fpijax.sweep({"simulation": {"t_end": 0.5},
                  "sweep": {"plant.m2": {"start": 0.5, "stop": 2.0, "num": 7},
                            "plant.b1": {"values": [0.0, 0.5]}}},
                 batch_size=6, devices=int(sys.argv[1]))
assert r.manifest["device_count"] == int(sys.argv[1]), r.manifest["device_count"]
np.savez(sys.argv[2], **r.summary)
"""


def test_two_cpu_devices_equal_one(tmp_path):
    out = {}
    for n in (1, 2):
        path = tmp_path / f"d{n}.npz"
        proc = subprocess.run(
            [sys.executable, "-c", CODE, str(n), str(path)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        out[n] = dict(np.load(path))
    for name, one in out[1].items():
        np.testing.assert_allclose(out[2][name], one, rtol=1e-12, atol=0, err_msg=name)
