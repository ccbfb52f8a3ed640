"""What a user gets: ``fpijax.sweep`` and ``fpijax sweep`` end to end, beside the C peer.

Prints one JSON object on stdout (progress on stderr)::

    python benchmarks/throughput.py                       # the full run (estimated 6-7 min idle)
    python benchmarks/throughput.py --quick               # N = 61 and 4096, short plant rows
    python benchmarks/throughput.py --points 4096 --plants arm2 --skip-cli

The work is the user's: ``plant.m2 = linspace(0.5, 2, N)`` at t_end 1 s (1000 cycles) with
the shipped defaults, N = 61 (the m2 preset), 4096, 5000 and 65536, through the public API
on 1 device (the whole process pinned to one core) and on all devices (``devices=``).
cycles/s = N × cycles / seconds: N is the user's points (the sweep also runs the exact-model
floor and pads its chunks; that is part of the cost).

- ``sweep``: ``fpijax.sweep(...)``, first call (compile included where the executable is
  not already in this process's cache; a fresh persistent cache is used) and best of
  ``--repeats`` calls after it.
- ``c_peer``: the hand-vectorised C loop (``peers/c_reference.c``) on the same grid and
  horizon, 1 thread and all cores; its runs are interleaved with the API's, round by round
  (the order reversed every round), so a shared machine's load falls on both alike.
- ``ratios``: fpijax / C, best against best (1 device against 1 thread, all against all),
  and the median of the per-round ratios.
- ``cli``: ``fpijax sweep`` as a subprocess on a temporary YAML preset, output to a temporary
  directory: wall time of a cold run (empty compile cache) and a warm run (the same cache),
  start-up, compile, the result files and the maps included.
- ``diagnostic_compiled_call``: the batched loop's compiled call alone on exactly 4096 points
  (no floor, no chunking, no host side); a diagnostic, not what a user gets.
- ``plants``: every shipped plant end to end (``fpijax.sweep``, 4096 points over one
  parameter at the plant's defaults, a horizon that makes a run take seconds).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "peers"))
sys.path.insert(0, str(HERE))

import c_reference  # noqa: E402
import timing_worker  # noqa: E402

M2_GRID = (0.5, 2.0)
T_END = 1.0
POINTS = (61, 4096, 5000, 65536)
#: plant → (swept key, grid range, t_end in the plant's time unit): a 4096-point run takes
#: about 1-3 s on one idle core (no point diverges at these horizons).
PLANTS = {
    "two_mass": ("plant.m2", (0.5, 2.0), 2.0),
    "duffing": ("plant.k3", (5.0, 20.0), 5.0),
    "arm2": ("plant.m2", (0.5, 2.0), 0.25),
    "bergman": ("plant.p3", (2.5e-5, 1.0e-4), 3000.0),
}
PLANT_POINTS = 4096
DIAGNOSTIC_POINTS = 4096


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def machine() -> dict:
    """CPU model, its vector ISA and core count, the software, the load."""
    info = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    model = re.search(r"^model name\s*:\s*(.*)$", info, re.M)
    flags_line = re.search(r"^flags\s*:(.*)$", info, re.M)
    flags = set(flags_line.group(1).split()) if flags_line else set()
    isa = "avx512f" if "avx512f" in flags else "avx2" if "avx2" in flags else "neither"
    import jax
    import jaxlib

    import fpijax

    commit = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "-C", str(ROOT), "status", "--porcelain", "fpijax"], capture_output=True, text=True
    ).stdout.strip()
    return {
        "cpu_model": model.group(1).strip() if model else platform.processor(),
        "vector_isa": isa,
        "float64_lanes": 8 if isa == "avx512f" else 4 if isa == "avx2" else 2,
        "fma": "fma" in flags,
        "cores": len(os.sched_getaffinity(0)),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "python": platform.python_version(),
        "fpijax_file": fpijax.__file__,
        "fpijax_commit": commit + ("+dirty" if dirty else ""),
        "c_compiler": c_reference.compiler(),
        "load_average_start": list(os.getloadavg()),
    }


@contextlib.contextmanager
def pinned(cpus: set[int] | None):
    """Every thread of this process on ``cpus`` (None: unchanged), restored after.

    ``os.sched_setaffinity(0)`` moves the calling thread only; XLA's pool threads are set one by
    one (threads started meanwhile inherit the pinned mask and are restored with the rest)."""
    if cpus is None:
        yield
        return
    full = os.sched_getaffinity(0)

    def set_all(mask):
        for tid in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError):
                os.sched_setaffinity(int(tid), mask)

    set_all(cpus)
    try:
        yield
    finally:
        set_all(full)


def timed(fn) -> tuple[float, float, object]:
    """(wall seconds, CPU seconds of this process's threads, fn's value)."""
    c0, t0 = time.process_time(), time.perf_counter()
    value = fn()
    return time.perf_counter() - t0, time.process_time() - c0, value


def m2_config(points: int, t_end: float = T_END) -> dict:
    return {
        "simulation": {"t_end": t_end},
        "sweep": {"plant.m2": {"start": M2_GRID[0], "stop": M2_GRID[1], "num": points}},
    }


class Runner:
    """The measured callables for one N, by label; each returns once its work is done."""

    def __init__(self, points: int, cores: int, one_cpu: set[int]):
        import fpijax

        self.points = points
        self.cycles = int(round(T_END / 1e-3))
        cfg = m2_config(points)
        grid = {"m2": np.linspace(*M2_GRID, points)}
        self.calls = {
            "api_1_device": (one_cpu, lambda: fpijax.sweep(cfg, devices=1)),
            "api_all_devices": (None, lambda: fpijax.sweep(cfg, devices=cores)),
        }
        if not c_reference.unavailable():
            self.calls["c_1_thread"] = (
                one_cpu,
                lambda: c_reference.simulate(grid, T_END, threads=1),
            )
            self.calls["c_all_threads"] = (
                None,
                lambda: c_reference.simulate(grid, T_END, threads=cores),
            )

    def run(self, label):
        cpus, fn = self.calls[label]
        with pinned(cpus):
            return timed(fn)


def sweep_group(points: int, cores: int, one_cpu: set[int], repeats: int) -> dict:
    """The API and the C peer at N = ``points``: first calls, then interleaved rounds."""
    r = Runner(points, cores, one_cpu)
    labels = list(r.calls)
    out = {
        label: {"first_call_seconds": None, "run_seconds": [], "cpu_seconds": []}
        for label in labels
    }
    for label in labels:
        wall, _, value = r.run(label)
        out[label]["first_call_seconds"] = wall
        if label.startswith("api"):
            out[label]["cycles"] = int(value.config.n_cycles)
            out[label]["diverged_points"] = int(np.sum(np.asarray(value.summary["diverged"])))
    for k in range(repeats):
        order = labels if k % 2 == 0 else labels[::-1]
        for label in order:
            wall, cpu, _ = r.run(label)
            out[label]["run_seconds"].append(wall)
            out[label]["cpu_seconds"].append(cpu)
    for row in out.values():
        best = min(row["run_seconds"])
        row["cycles_per_second"] = points * r.cycles / best
        row["cores_used"] = statistics.median(
            c / w for c, w in zip(row["cpu_seconds"], row["run_seconds"])
        )
    ratios = {}
    for api, c in (("api_1_device", "c_1_thread"), ("api_all_devices", "c_all_threads")):
        if c in out:
            per_round = [a / b for a, b in zip(out[c]["run_seconds"], out[api]["run_seconds"])]
            ratios[f"{api}/{c}"] = {
                "best": out[api]["cycles_per_second"] / out[c]["cycles_per_second"],
                "median_of_rounds": statistics.median(per_round),
            }
    log(
        f"N={points:6d}: "
        + ", ".join(f"{k} {v['cycles_per_second'] / 1e6:.2f} M/s" for k, v in out.items())
        + "; "
        + ", ".join(f"{k} {v['best']:.2f}" for k, v in ratios.items())
    )
    return {
        "points": points,
        "cycles": r.cycles,
        "rows": out,
        "ratios": ratios,
        "load_average": list(os.getloadavg()),
    }


def cli_runs(points: int, devices: int, one_cpu: set[int], scratch: Path) -> dict:
    """``fpijax sweep`` on a temporary preset: a cold run (empty cache), then a warm one."""
    import yaml

    work = Path(tempfile.mkdtemp(prefix=f"cli-{points}-{devices}-", dir=scratch))
    preset = work / "bench.yaml"
    preset.write_text(yaml.safe_dump({"name": "bench", **m2_config(points)}))
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(
            os.pathsep
        ),
        "FPIJAX_CACHE_DIR": str(work / "cache"),
    }
    # Pinned by a launcher that execs the CLI: a preexec_fn would fork this multithreaded process.
    launch = [sys.executable, "-m", "fpijax.cli"]
    if devices == 1:
        launch = [
            sys.executable,
            "-c",
            f"import os, sys; os.sched_setaffinity(0, {sorted(one_cpu)}); "
            "os.execv(sys.executable, [sys.executable, '-m', 'fpijax.cli', *sys.argv[1:]])",
        ]
    out = {"points": points, "devices": devices}
    for run in ("cold", "warm"):
        cmd = [
            *launch,
            "sweep",
            str(preset),
            "--out",
            str(work / f"out-{run}"),
            "--devices",
            str(devices),
        ]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode:
            raise RuntimeError(
                f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}"
            )
        out[f"{run}_seconds"] = wall
        # The sweep's own account (manifest): the rest is start-up, checks, files and maps.
        manifest = json.loads((work / f"out-{run}" / "manifest.json").read_text())
        inside = {k: manifest.get(k) for k in ("compile_seconds", "run_seconds", "wall_seconds")}
        out[f"{run}_manifest"] = inside
        if isinstance(inside["wall_seconds"], (int, float)):
            out[f"{run}_outside_sweep_seconds"] = wall - inside["wall_seconds"]
    out["cycles_per_second_warm"] = points * int(round(T_END / 1e-3)) / out["warm_seconds"]
    out["command"] = "fpijax sweep PRESET --out DIR --devices " + str(devices)
    log(
        f"CLI N={points:6d} devices {devices}: cold {out['cold_seconds']:.1f} s, warm "
        f"{out['warm_seconds']:.1f} s ({out['cycles_per_second_warm'] / 1e6:.2f} M cycles/s)"
    )
    return out


def diagnostic(cores: int, one_cpu: set[int], repeats: int) -> dict:
    """The compiled batched loop alone (fpijax internals, via timing_worker.prepare)."""
    label = (
        "DIAGNOSTIC: the compiled call alone (no floor, chunks, transfers or summaries' host side)"
    )
    try:
        pkg = timing_worker.package()
        cfg = {"simulation": {"t_end": T_END}}
        rows = {}
        for name, d, cpus in (("1_device", 1, one_cpu), ("all_devices", cores, None)):
            prep = timing_worker.prepare(pkg, cfg, "plant.m2", M2_GRID, DIAGNOSTIC_POINTS, d)
            with pinned(cpus):
                runs = timing_worker.timed_runs(prep, repeats)
            best = min(w for w, _ in runs)
            rows[name] = {
                "devices": prep.devices,
                "compile_seconds": prep.compile_seconds,
                "run_seconds": [w for w, _ in runs],
                "cycles_per_second": DIAGNOSTIC_POINTS * prep.cycles / best,
            }
        log(
            "diagnostic: "
            + ", ".join(f"{k} {v['cycles_per_second'] / 1e6:.2f} M/s" for k, v in rows.items())
        )
        return {"label": label, "points": DIAGNOSTIC_POINTS, "rows": rows}
    except (
        Exception
    ) as exc:  # internals move under others' edits; the headline rows do not use them
        return {"label": label, "unavailable": f"{type(exc).__name__}: {exc}"}


def plant_rows(plants, cores: int, one_cpu: set[int], repeats: int, scale: float) -> list[dict]:
    """Every plant end to end: fpijax.sweep over 4096 points of one parameter, 1 and all devices."""
    import fpijax

    rows = []
    for plant in plants:
        key, grid, t_end = PLANTS[plant]
        cfg = {
            "plant": {"type": plant},
            "simulation": {"t_end": t_end * scale},
            "sweep": {key: {"start": grid[0], "stop": grid[1], "num": PLANT_POINTS}},
        }
        for d, cpus in ((1, one_cpu), (cores, None)):
            call = functools.partial(fpijax.sweep, cfg, devices=d)
            with pinned(cpus):
                first, _, res = timed(call)
                runs = [timed(call) for _ in range(repeats)]
            cycles = int(res.config.n_cycles)
            best = min(w for w, _, _ in runs)
            row = {
                "plant": plant,
                "key": key,
                "grid": list(grid),
                "points": PLANT_POINTS,
                "devices": d,
                "t_end": t_end * scale,
                "cycles": cycles,
                "first_call_seconds": first,
                "run_seconds": [w for w, _, _ in runs],
                "cores_used": statistics.median(c / w for w, c, _ in runs),
                "cycles_per_second": PLANT_POINTS * cycles / best,
                "diverged_points": int(np.sum(np.asarray(res.summary["diverged"]))),
            }
            rows.append(row)
            log(
                f"{plant:9s} devices {d}: {row['cycles_per_second'] / 1e6:7.3f} M cycles/s, run "
                f"{best:.2f} s, first call {first:.1f} s, {cycles} cycles"
            )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--quick",
        action="store_true",
        help="N = 61 and 4096, 2 rounds, plant horizons / 4 (5 min at load 8 on 2 cores)",
    )
    parser.add_argument("--points", type=int, nargs="+", help=f"grid sizes (default {POINTS})")
    parser.add_argument("--plants", nargs="*", choices=sorted(PLANTS), help="default: all four")
    parser.add_argument("--repeats", type=int, help="timed calls after the first (default 3)")
    parser.add_argument("--skip-cli", action="store_true")
    parser.add_argument("--skip-diagnostic", action="store_true")
    parser.add_argument(
        "--out", type=Path, help="also write the JSON here (e.g. benchmarks/result.json)"
    )
    args = parser.parse_args(argv)
    points = args.points or ((61, 4096) if args.quick else POINTS)
    plants = list(PLANTS) if args.plants is None else args.plants
    repeats = args.repeats or (2 if args.quick else 3)
    scale = 0.25 if args.quick else 1.0

    started = time.perf_counter()
    scratch = Path(tempfile.mkdtemp(prefix="fpijax-bench-"))
    # A fresh compile cache: a first call compiles, as on a user's first sweep.
    os.environ["FPIJAX_CACHE_DIR"] = str(scratch / "cache")
    timing_worker.isolate(str(ROOT))  # measure this tree's fpijax, not an editable install's
    cores = len(os.sched_getaffinity(0))
    import jax

    # One CPU device per core, fixed before anything starts JAX with fewer.
    jax.config.update("jax_num_cpu_devices", cores)
    jax.config.update("jax_enable_x64", True)
    jax.devices()
    one_cpu = {min(os.sched_getaffinity(0))}

    out = {
        "command": "python benchmarks/throughput.py "
        + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": machine(),
        "work": {
            "grid": "plant.m2 = linspace(0.5, 2, N), shipped defaults",
            "t_end": T_END,
            "cycles_per_second": "N x cycles / seconds (N: the user's points; the floor and "
            "the chunks' padding are part of the cost)",
            "repeats": repeats,
            "one_device": f"the whole process pinned to CPU {min(one_cpu)}",
        },
        "c_peer": {"unavailable": c_reference.unavailable()}
        if c_reference.unavailable()
        else {"command": c_reference.library().command, "source": "benchmarks/peers/c_reference.c"},
    }
    log(
        f"{out['machine']['cpu_model']} ({out['machine']['vector_isa']}), {cores} cores, "
        f"fpijax {out['machine']['fpijax_file']}"
    )
    out["sweep"] = [sweep_group(n, cores, one_cpu, repeats) for n in points]
    if not args.skip_diagnostic:
        out["diagnostic_compiled_call"] = diagnostic(cores, one_cpu, repeats)
    if not args.skip_cli:
        out["cli"] = [cli_runs(n, d, one_cpu, scratch) for n in points for d in (1, cores)]
        c_best = {
            g["points"]: {k: v["cycles_per_second"] for k, v in g["rows"].items()}
            for g in out["sweep"]
        }
        for row in out["cli"]:
            c = c_best[row["points"]].get("c_1_thread" if row["devices"] == 1 else "c_all_threads")
            row["ratio_warm_vs_c"] = row["cycles_per_second_warm"] / c if c else None
    out["plants"] = plant_rows(plants, cores, one_cpu, repeats, scale)
    out["machine"]["load_average_end"] = list(os.getloadavg())
    out["wall_seconds"] = time.perf_counter() - started
    shutil.rmtree(scratch, ignore_errors=True)
    text = json.dumps(out, indent=1)
    if args.out:
        args.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
