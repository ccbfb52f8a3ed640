"""arm2's cycles/s through the public API, with XLA's sine and cosine against the vectorised
ones of fpijax/_fastmath.py (and duffing over plant.m for scale), in one run (issue 18 item 6):
``fpijax.sweep`` over plant.m2 = linspace(0.5, 2, N) at t_end 1 s on one device, best of 3
after a warm-up. Prints JSON.

    PYTHONPATH=. python benchmarks/arm2_trig.py [N]
"""

import dataclasses
import json
import platform
import sys
import time

import fpijax
from fpijax._jnp import jnp
from fpijax.plants import arm2

N = int(sys.argv[1]) if len(sys.argv) > 1 else 1024


def xla_trig(q1, q2):
    """The former arm2 trigonometry: XLA's CPU sine and cosine (scalar calls)."""
    return jnp.cos(q1), jnp.sin(q2), jnp.cos(q2), jnp.cos(q1 + q2)


def xla_field(s, u, p):
    saved = arm2._trig
    arm2._trig = xla_trig  # traced once, at compile time
    try:
        return arm2.dynamics(s, u, p)
    finally:
        arm2._trig = saved


XLA_ARM2 = fpijax.register(dataclasses.replace(arm2.PLANT, name="bench_arm2_xla_trig",
                                               vector_field=xla_field))


def rate(plant_type: str, key: str = "plant.m2") -> dict:
    cfg = {"plant": {"type": plant_type}, "simulation": {"t_end": 1.0},
           "sweep": {key: {"start": 0.5, "stop": 2.0, "num": N}}}
    fpijax.sweep(cfg, devices=1)  # warm-up: compile
    best = None
    for _ in range(3):
        t0 = time.perf_counter()
        res = fpijax.sweep(cfg, devices=1)
        wall = time.perf_counter() - t0
        best = wall if best is None else min(best, wall)
    return {"best_wall_s": best, "cycles_per_s": N * 1000 / best,
            "sigma_d_max_last": float(res.summary["sigma_d_max"][-1])}


before, after, duffing = rate(XLA_ARM2.name), rate("arm2"), rate("duffing", "plant.m")
print(json.dumps({"points": N, "cycles_per_point": 1000, "devices": 1,
                  "cpu": platform.processor() or platform.machine(),
                  "xla_sin_cos": before, "fastmath_sincos": after, "duffing": duffing,
                  "speedup": before["best_wall_s"] / after["best_wall_s"]}, indent=1))
