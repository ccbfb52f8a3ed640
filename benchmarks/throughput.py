"""Throughput of the fpijax sweep engine against plain NumPy and Numba, in one process.

Measures the default closed loop (SPEC defaults, adaptive, float64) over grids of
perturbed ``plant.m2`` and prints one JSON object on stdout::

    python benchmarks/throughput.py                    # batches 1, 64, 1024, 4096
    python benchmarks/throughput.py --batch 16384      # add more batch sizes
    python benchmarks/throughput.py --skip-references  # fpijax only

For every batch, compile and run are timed separately (AOT ``lower().compile()``, then the
minimum of ``--repeats`` runs, each ended by ``block_until_ready``). cycles_per_second is
points × cycles / run seconds. The references run on the same m2 grid in this process: the
NumPy loop on a short horizon and few points (it is slow), scaled to cycles per second.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import resource
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MiB); monotone over the run."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def cpu_peak_gflops() -> tuple[float, dict]:
    """cores × clock × float64 SIMD lanes × 2 (one FMA per lane per cycle), from /proc/cpuinfo."""
    info = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    flags = set(re.search(r"^flags\s*:(.*)$", info, re.M).group(1).split()) if info else set()
    mhz = re.search(r"^cpu MHz\s*:\s*([\d.]+)", info, re.M)
    clock_ghz = float(mhz.group(1)) / 1000.0 if mhz else float("nan")
    lanes = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    cores = len(os.sched_getaffinity(0))
    assumed = {
        "cores": cores,
        "clock_ghz": clock_ghz,
        "float64_lanes": lanes,
        "fma": "fma" in flags,
        "formula": "cores x clock x lanes x 2 (FMA); one FMA unit per core assumed",
    }
    return cores * clock_ghz * lanes * 2.0, assumed


def m2_values(points: int) -> np.ndarray:
    return np.linspace(0.5, 2.0, points)


def time_fpijax(batch: int, t_end: float, repeats: int, devices: int = 1) -> dict:
    """Compile, then time the batched summary-only loop on ``devices`` CPU devices."""
    import jax

    from fpijax.io._config import load_config
    from fpijax.batch._devices import points_mesh, shard_points
    from fpijax._params import from_config
    from fpijax.batch._sweep import batch_params, batched_summaries

    config = load_config({"simulation": {"t_end": t_end}})
    base, static = from_config(config)
    mesh = points_mesh(devices)
    params, axes = batch_params(base, {"plant.m2": m2_values(batch)}, batch)
    params = shard_points(params, mesh, axes)
    t0 = time.perf_counter()
    compiled = batched_summaries().lower(params, static, axes).compile()
    compile_seconds = time.perf_counter() - t0
    best = math.inf
    for _ in range(repeats):
        t1 = time.perf_counter()
        jax.block_until_ready(compiled(params))
        best = min(best, time.perf_counter() - t1)
    cycles = config.n_cycles
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return {
        "batch": batch,
        "devices": mesh.size,
        "cycles": cycles,
        "cycles_per_second": batch * cycles / best,
        "compile_seconds": compile_seconds,
        "run_seconds": best,
        "peak_rss_mb": peak_rss_mb(),
        "xla_flops": float(cost.get("flops", float("nan"))) if cost else float("nan"),
    }


def flops_per_cycle(t_end: float) -> dict:
    """XLA's cost_analysis flop count of the batched loop, per point and cycle.

    XLA counts a while loop's body once, whatever its trip count, so compiling the same
    loop for two horizons and seeing the same count tells that the count is one cycle's."""
    a = time_fpijax(64, t_end, 1)
    b = time_fpijax(64, 2 * t_end, 1)
    same = math.isclose(a["xla_flops"], b["xla_flops"], rel_tol=1e-6)
    per_point = a["xla_flops"] / 64
    per_cycle = per_point if same else (b["xla_flops"] - a["xla_flops"]) / 64 / a["cycles"]
    return {
        "flops_per_cycle": per_cycle,
        "method": "XLA cost_analysis, body counted once"
        if same
        else "XLA cost_analysis, difference of two horizons",
    }


def time_reference(fn, points: int, t_end: float, repeats: int) -> float:
    plant = {"m2": m2_values(points)}
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(plant, t_end, True)
        best = min(best, time.perf_counter() - t0)
    return points * round(t_end / 1e-3) / best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--batch", type=int, action="append", default=[], help="add a batch size (repeatable)"
    )
    parser.add_argument("--t-end", type=float, default=1.0, help="simulated seconds per point")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-references", action="store_true")
    args = parser.parse_args(argv)

    from fpijax.batch._devices import available_cores, request_cpu_devices
    from fpijax._precision import enable_x64

    request_cpu_devices(available_cores())  # before JAX starts: one CPU device per core
    enable_x64()
    import jax

    batches = sorted(set([1, 64, 1024, 4096] + args.batch))
    device_counts = sorted({1, len(jax.local_devices())})
    results = [
        time_fpijax(b, args.t_end, args.repeats, d)
        for d in device_counts
        for b in batches
        if b % d == 0
    ]
    peak, assumed = cpu_peak_gflops()
    flops = flops_per_cycle(args.t_end)
    best = max(results, key=lambda r: r["cycles_per_second"])
    out = {
        "device": str(jax.devices()[0]),
        "device_kind": jax.devices()[0].device_kind,
        "cores": len(os.sched_getaffinity(0)),
        "cpu": platform.processor() or platform.machine(),
        "jax": jax.__version__,
        "t_end": args.t_end,
        "results": results,
        "flops_per_cycle": flops["flops_per_cycle"],
        "flops_method": flops["method"],
        "gflops_achieved": best["cycles_per_second"] * flops["flops_per_cycle"] / 1e9,
        "gflops_peak": peak,
        "peak_assumptions": assumed,
    }
    if not args.skip_references:
        import numpy_reference as npref

        out["numpy_loop_cycles_per_second"] = time_reference(npref.simulate_loop, 4, 0.1, 1)
        out["numpy_vectorized_cycles_per_second"] = time_reference(
            npref.simulate_vectorized, 4096, 0.05, 1
        )
        out["numpy_horizons"] = {"loop": "4 points x 0.1 s", "vectorized": "4096 points x 0.05 s"}
        try:
            import numba_reference as nbref
        except ImportError:
            out["numba"] = 'not installed: pip install -e ".[bench]"'
        else:
            nbref.simulate_serial({"m2": m2_values(2)}, 0.01, True)  # compile outside the timing
            nbref.simulate_parallel({"m2": m2_values(2)}, 0.01, True)
            out["numba_serial_cycles_per_second"] = time_reference(
                nbref.simulate_serial, 4096, args.t_end, args.repeats
            )
            out["numba_parallel_cycles_per_second"] = time_reference(
                nbref.simulate_parallel, 4096, args.t_end, args.repeats
            )
            out["numba_threads"] = int(nbref.numba.get_num_threads())
        at4096 = max(r["cycles_per_second"] for r in results if r["batch"] == 4096)
        ratios = {
            "vs_numpy_loop": at4096 / out["numpy_loop_cycles_per_second"],
            "vs_numpy_vectorized": at4096 / out["numpy_vectorized_cycles_per_second"],
        }
        if "numba_parallel_cycles_per_second" in out:
            ratios["vs_numba_serial"] = at4096 / out["numba_serial_cycles_per_second"]
            ratios["vs_numba_parallel"] = at4096 / out["numba_parallel_cycles_per_second"]
        out["ratios_at_batch_4096"] = ratios
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
