"""The sweep against the compiled call it wraps (issue 18, item 3), in one process.

``fpijax.sweep`` over ``plant.m2 = linspace(0.5, 2, N)`` at ``t_end`` 1 s, against the
partitioned kernel call alone, built as ``benchmarks/throughput.py`` builds it
(``timing_worker.prepare``: only ``plant.m2`` batched, sharded over all devices, N rounded up
to a multiple of the device count). Each is
best of ``--repeats`` after a warm-up, the two interleaved; the sweep's wall time is the whole
public call (a second call in the process reuses its compiled programs), its ``run`` the
manifest's run seconds (the compiled calls and the host work between them); the CPU seconds
of the process are reported too, as the steadier measure on a shared machine.

    PYTHONPATH=. python benchmarks/sweep_gap.py [--points 4095 4096 5000] [--repeats 3]

The machine may be shared: compare the ratios within one run, and repeat to confirm.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def isa() -> str:
    try:
        flags = next(
            line for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("flags")
        ).split()
    except (OSError, StopIteration):
        return "unknown"
    return "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "other"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, nargs="+", default=[4095, 4096, 5000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = ap.parse_args(argv)

    import timing_worker

    pkg = timing_worker.start()
    import jax

    import fpijax

    rows = []
    for n in args.points:
        config = {
            "plant": {"type": "two_mass"},
            "simulation": {"t_end": args.t_end},
            "sweep": {"plant.m2": {"start": 0.5, "stop": 2.0, "num": n}},
        }
        devices = len(jax.devices())
        # The partitioned kernel needs a multiple of the device count.
        prep = timing_worker.prepare(
            pkg, {k: v for k, v in config.items() if k != "sweep"}, "plant.m2", (0.5, 2.0),
            -(-n // devices) * devices, devices,
        )
        jax.block_until_ready(prep.compiled(prep.params))  # warm-up
        fpijax.sweep(config)  # warm-up (compiles)
        # Interleaved, so that a load change on a shared machine hits both alike.
        kernels, kernel_cpu, walls, cpus, runs, compiles = [], [], [], [], [], []
        for _ in range(args.repeats):
            (wall, cpu), = timing_worker.timed_runs(prep, 1)
            kernels.append(wall)
            kernel_cpu.append(cpu)
            c0, t0 = time.process_time(), time.perf_counter()
            res = fpijax.sweep(config)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            runs.append(res.manifest["run_seconds"])
            compiles.append(res.manifest["compile_seconds"])
        best = int(np.argmin(walls))
        kernel = min(kernels)
        rows.append({
            "points": n,
            "sweep_wall_s": walls[best],
            "sweep_compile_s": compiles[best],
            "sweep_run_s": min(runs),
            "kernel_s": kernel,
            "ratio_wall": walls[best] / kernel,
            "ratio_run": min(runs) / kernel,
            # CPU seconds of this process (all threads): steadier than wall on a shared machine
            "sweep_cpu_s": min(cpus),
            "kernel_cpu_s": min(kernel_cpu),
            "ratio_cpu": min(cpus) / min(kernel_cpu),
            "chunks": res.manifest["chunks"],
            "batch_size": res.manifest["batch_size"],
            "lanes": res.manifest.get("lanes"),
        })
        print(json.dumps(rows[-1]), flush=True)
    base = next((r for r in rows if r["points"] == 4095), None)
    print(f"\nCPU: {platform.processor() or platform.machine()}, {isa()}, "
          f"{len(jax.devices())} devices, t_end {args.t_end} s, best of {args.repeats}")
    print("| N | sweep s (whole call) | of it compile s | sweep run s | kernel s | "
          "sweep/kernel | run/kernel | CPU s sweep/kernel | lanes | vs 4095 (wall, CPU) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rel = (f"{r['sweep_wall_s'] / base['sweep_wall_s']:.2f}, "
               f"{r['sweep_cpu_s'] / base['sweep_cpu_s']:.2f}") if base else "-"
        print(f"| {r['points']} | {r['sweep_wall_s']:.3f} | {r['sweep_compile_s']:.3f} | "
              f"{r['sweep_run_s']:.3f} | {r['kernel_s']:.3f} | {r['ratio_wall']:.2f} | "
              f"{r['ratio_run']:.2f} | {r['sweep_cpu_s']:.2f}/{r['kernel_cpu_s']:.2f} = "
              f"{r['ratio_cpu']:.2f} | {r['lanes']} | {rel} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
