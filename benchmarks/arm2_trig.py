"""arm2's cycles/s through the public API: fpijax.sweep over plant.m2 = linspace(0.5, 2, N)
at t_end 1 s on one device, best of 3 after a warm-up (issue 18 item 6). Prints JSON.

    PYTHONPATH=. python benchmarks/arm2_trig.py [N]
"""

import json
import sys
import time

import fpijax

N = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
cfg = {"plant": {"type": "arm2"}, "simulation": {"t_end": 1.0},
       "sweep": {"plant.m2": {"start": 0.5, "stop": 2.0, "num": N}}}
fpijax.sweep(cfg, devices=1)  # warm-up: compile
best = None
for _ in range(3):
    t0 = time.perf_counter()
    res = fpijax.sweep(cfg, devices=1)
    wall = time.perf_counter() - t0
    best = wall if best is None else min(best, wall)
cycles = N * 1000
print(json.dumps({"plant": "arm2", "points": N, "cycles_per_point": 1000, "devices": 1,
                  "best_wall_s": best, "cycles_per_s": cycles / best,
                  "sigma_d_max_at_m2_2": float(res.summary["sigma_d_max"][-1])}))
