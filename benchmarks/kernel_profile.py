"""Where a cycle's time goes, kernel by kernel: XLA's CPU thunks timed by the profiler.

XLA compiles one control cycle into about 130 kernels (fusions), each one pass over the
points of a device. With ``--xla_cpu_enable_xprof_traceme`` every thunk is a TraceMe event;
this script runs the two_mass batched loop under ``jax.profiler.trace``, reads the trace back
(``jax.profiler.ProfileData``) and reports, per kernel, the time per call, joined with what
the optimized HLO puts in it (its output shape, its number of operands, and its multiplies,
adds, divides and square roots). Kernels are grouped:

- ``scalar``: shape f64[] — the nominal trajectory, shared by the chunk (per-call cost is
  the thunk runtime's fixed overhead);
- ``polynomial``: 20 or more multiplies — arcsin and sine polynomials and what is fused
  around them;
- ``other``: the rest — RK4 stages (one square root or two divides each), the output chain,
  force need, selects of the frozen carry, accumulators.

    python benchmarks/kernel_profile.py --batch 4096 --cycles 50

Tracing adds about 0.2 µs per kernel; the JSON gives the untraced run time beside it.
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.environ["XLA_FLAGS"] = (
    os.environ.get("XLA_FLAGS", "") + " --xla_cpu_enable_xprof_traceme=true"
).strip()

import timing_worker  # noqa: E402


def fusion_table(hlo_text: str) -> dict[str, dict]:
    """fusion instruction name → {shape, operands, multiply, add, divide, sqrt}."""
    comps = {}
    for block in re.split(r"\n(?=(?:ENTRY )?%[\w.\-]+ [^\n]*\{\n)", hlo_text):
        m = re.match(r"\s*(?:ENTRY )?(%[\w.\-]+)", block)
        if m:
            comps[m.group(1)] = block
    out = {}
    for line in hlo_text.split("\n"):
        m = re.search(r"%([\w.\-]+) = (\S+) fusion\((.*?)\), kind=\w+, calls=(%[\w.\-]+)", line)
        if not m:
            continue
        body = comps.get(m.group(4), "")
        out[m.group(1)] = {
            "shape": m.group(2),
            "operands": body.count("parameter("),
            **{
                op: body.count(f" {op}(")
                for op in ("multiply", "add", "subtract", "divide", "sqrt")
            },
        }
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--devices", type=int, default=1)
    parser.add_argument("--cycles", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args(argv)
    pkg = timing_worker.start()
    import jax
    from jax.profiler import ProfileData

    prep = timing_worker.prepare(
        pkg,
        {"simulation": {"t_end": args.cycles * 1e-3}},
        "plant.m2",
        (0.5, 2.0),
        args.batch * args.devices,
        args.devices,
        True,
    )
    table = fusion_table(prep.compiled.as_text())
    untraced = min(timing_worker.time_runs(prep, args.repeats))
    with tempfile.TemporaryDirectory() as d:
        with jax.profiler.trace(d):
            timing_worker.time_runs(prep, args.repeats)
        pd = ProfileData.from_file(glob.glob(f"{d}/**/*.xplane.pb", recursive=True)[0])
        total: collections.Counter = collections.Counter()
        calls: collections.Counter = collections.Counter()
        for plane in pd.planes:
            for line in plane.lines:
                if not line.name.startswith("tf_XLAEigen"):
                    continue
                for ev in line.events:
                    if ev.name in table:
                        total[ev.name] += ev.duration_ns
                        calls[ev.name] += 1
    cycles = args.repeats * args.cycles
    in_loop = {k for k, n in calls.items() if n >= cycles * args.devices}
    groups: dict[str, dict] = {}
    rows = []
    for name in sorted(in_loop, key=lambda k: -total[k]):
        info = table[name]
        group = (
            "scalar"
            if info["shape"].startswith("f64[]")
            else "polynomial"
            if info["multiply"] >= 20
            else "other"
        )
        per_cycle = total[name] / cycles / args.devices / 1e3
        g = groups.setdefault(group, {"kernels": 0, "us_per_cycle": 0.0})
        g["kernels"] += 1
        g["us_per_cycle"] += per_cycle
        rows.append({"kernel": name, "group": group, "us_per_cycle": per_cycle, **info})
    kernel_us = sum(g["us_per_cycle"] for g in groups.values())
    scalar = sorted(r["us_per_cycle"] for r in rows if r["group"] == "scalar")
    out = {
        "command": "python benchmarks/kernel_profile.py " + " ".join(argv or sys.argv[1:]),
        "jax": jax.__version__,
        "batch_per_device": args.batch,
        "devices": args.devices,
        "kernels_per_cycle": len(rows),
        "untraced_us_per_cycle": untraced / args.cycles * 1e6,
        "traced_kernel_us_per_cycle": kernel_us,
        "ns_per_point_cycle_untraced": untraced / args.cycles / args.batch * 1e9,
        "fixed_us_per_kernel_median_scalar": scalar[len(scalar) // 2] if scalar else None,
        "groups": {
            k: {**v, "share": v["us_per_cycle"] / kernel_us} for k, v in sorted(groups.items())
        },
        "top": rows[: args.top],
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    sys.exit(main())
