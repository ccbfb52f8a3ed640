"""Sweeps on Dask against the in-process sweep: the m2 grid, printed as JSON.

    python benchmarks/dask_sweep.py [--points 65536] [--t-end 1.0]

Each layout runs in a fresh process (the CPU device count is fixed when JAX starts), with
its own empty compile cache, so every worker compiles for itself:

- ``in-process x2``: ``fpijax.sweep(config, devices=2)`` (one process, 2 CPU devices);
- ``cluster 2x1``: a LocalCluster of 2 worker processes of 1 device each;
- ``cluster 1x2``: a LocalCluster of 1 worker process of 2 devices;
- ``chunks of 64`` and ``chunks of 8192``: the 2x1 cluster, warm (its programs compiled by a
  first sweep of the same chunks), to read the per-task overhead.

Per layout: wall seconds of the sweep call (cluster start not included, compiles included),
cycles/s over that wall, each worker's first-task compile seconds and its run seconds.
Per-task overhead: (wall − the busiest worker's compile and run seconds) / (tasks per
worker), i.e. the time a worker waited per task on scheduling, transfers and the driver.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

LAYOUT = r"""
import json, sys, time, logging
import numpy as np
layout, points, t_end = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
import fpijax
config = {"sweep": {"plant.m2": {"start": 0.5, "stop": 2.0, "num": points}},
          "simulation": {"t_end": t_end}}

def record(result, wall, **extra):
    m = result.manifest
    return {"wall_seconds": wall, "cycles_per_second": m["points"] * m["cycles"] / wall,
            "chunks": m["chunks"], "batch_size": m["batch_size"],
            "processes": m["processes"], **extra}

if __name__ == "__main__":
    out = {}
    if layout == "in-process":
        t0 = time.perf_counter()
        r = fpijax.sweep(config, devices=2)
        out["in-process x2"] = record(r, time.perf_counter() - t0)
    else:
        from distributed import Client, LocalCluster
        workers, devices = {"2x1": (2, 1), "1x2": (1, 2), "tasks": (2, 1)}[layout]
        with LocalCluster(n_workers=workers, threads_per_worker=1, host="127.0.0.1",
                          dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
                Client(cluster) as client:
            if layout != "tasks":
                t0 = time.perf_counter()
                r = fpijax.sweep(config, client=client, devices=devices)
                out[f"cluster {layout}"] = record(r, time.perf_counter() - t0)
            else:
                for chunk in (64, 8192):
                    fpijax.sweep(config, client=client, devices=1, batch_size=chunk)  # warm
                    t0 = time.perf_counter()
                    r = fpijax.sweep(config, client=client, devices=1, batch_size=chunk)
                    wall = time.perf_counter() - t0
                    busy = max(p["compile_seconds"] + p["run_seconds"]
                               for p in r.manifest["processes"])
                    per_worker = r.manifest["chunks"] / len(r.manifest["processes"])
                    out[f"chunks of {chunk}"] = record(
                        r, wall, overhead_per_task_seconds=(wall - busy) / per_worker)
    print("RESULT " + json.dumps(out))
"""


def run_layout(layout: str, points: int, t_end: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="fpijax-bench-cache-") as cache:
        env = {**os.environ, "FPIJAX_CACHE_DIR": cache}
        done = subprocess.run([sys.executable, "-c", LAYOUT, layout, str(points), str(t_end)],
                              capture_output=True, text=True, env=env, timeout=3600)
    if done.returncode != 0:
        raise SystemExit(f"{layout}: exit {done.returncode}\n{done.stderr[-3000:]}")
    line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=65536)
    parser.add_argument("--t-end", type=float, default=1.0)
    args = parser.parse_args()
    from fpijax.batch._compile_options import cpu_flags

    results = {}
    started = time.time()
    for layout in ("in-process", "2x1", "1x2", "tasks"):
        results.update(run_layout(layout, args.points, args.t_end))
    base = results["in-process x2"]["wall_seconds"]
    for r in results.values():
        r["speed_vs_in_process"] = base / r["wall_seconds"]
    print(json.dumps({
        "benchmark": "dask_sweep",
        "points": args.points,
        "t_end": args.t_end,
        "cpu": platform.processor() or platform.machine(),
        "avx512": "avx512f" in cpu_flags(),
        "cores": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
        "results": results,
    }, indent=2))


if __name__ == "__main__":
    main()
