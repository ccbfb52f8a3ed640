"""What a user gets: ``fpijax.sweep`` and ``fpijax sweep`` end to end, beside the C peer.

Prints one JSON object on stdout (progress on stderr)::

    python benchmarks/throughput.py                       # the full run (estimated 6-7 min idle)
    python benchmarks/throughput.py --quick               # N = 61 and 4096, short plant rows
    python benchmarks/throughput.py --points 4096 --plants arm2 --skip-cli

The work is the user's: ``plant.m2 = linspace(0.5, 2, N)`` at t_end 1 s (1000 cycles) with
the shipped defaults, N = 61 (the m2 preset), 4096, 5000 and 65536, through the public API
on 1 device and on all devices (``devices=``). Every one-core row (1 device, C's 1 thread, the
diagnostic's and the plants' 1-device rows) comes from a worker process (this script with
``--one-core-worker``) whose CPU affinity is one core from its start, before JAX is imported,
as ``taskset -c 0 fpijax sweep ...`` runs: JAX and XLA's thread pool see one core. The
all-devices rows run in this process.
cycles/s = N × cycles / seconds: N is the user's points (the sweep also runs the exact-model
floor and pads its chunks; that is part of the cost).

- ``sweep``: ``fpijax.sweep(...)``, first call (compile included where the executable is
  not already in this process's cache; ``first_call_compile_cache`` says whether the
  persistent cache, a fresh one shared by both processes, was on and hit) and best of
  ``--repeats`` calls after it.
- ``c_peer``: the hand-vectorised C loop (``peers/c_reference.c``) on the same grid and
  horizon, 1 thread and all cores; its runs are interleaved with the API's of the same
  process (1 thread with 1 device in the worker, all with all here), round by round (the
  order reversed every round), so a shared machine's load falls on both alike.
- ``ratios``: fpijax / C, best against best (1 device against 1 thread, all against all),
  and the median of the per-round ratios.
- ``cli``: ``fpijax sweep`` as a subprocess on a temporary YAML preset, output to a temporary
  directory: wall time of a cold run (empty compile cache) and a warm run (the same cache),
  start-up, compile, the result files and the maps included.
- ``diagnostic_compiled_call``: the batched loop's compiled call alone on exactly 4096 points
  (no floor, no chunking, no host side); a diagnostic, not what a user gets.
- ``plants``: every shipped plant end to end (``fpijax.sweep``, 4096 points over one
  parameter at the plant's defaults, 1000 cycles) beside its own C peer (two_mass:
  ``peers/c_reference.c``; duffing, arm2, bergman: ``peers/c_plants.py``), interleaved round
  by round, one core and all cores, and ``user_arm2`` (arm2 written again as a user's
  ``Plant``, ``user_arm2.py``) beside arm2's peer; ``plants_table`` is their ratios.
"""

from __future__ import annotations

import argparse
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

import c_plants  # noqa: E402
import c_reference  # noqa: E402
import timing_worker  # noqa: E402

M2_GRID = (0.5, 2.0)
T_END = 1.0
POINTS = (61, 4096, 5000, 65536)
#: plant → (swept key, grid range, t_end in the plant's time unit: 1000 cycles each; no point
#: diverges). ``user_arm2`` is arm2 written again as a user's Plant (benchmarks/user_arm2.py).
PLANTS = {
    "two_mass": ("plant.m2", (0.5, 2.0), 1.0),
    "duffing": ("plant.k3", (5.0, 20.0), 1.0),
    "arm2": ("plant.m2", (0.5, 2.0), 1.0),
    "bergman": ("plant.p3", (2.5e-5, 1.0e-4), 1000.0),
    "user_arm2": ("plant.m2", (0.5, 2.0), 1.0),
}
#: the C peer of each plant: two_mass's is c_reference.c, the others' c_plants.py's.
PEER_OF = {"two_mass": "two_mass", "duffing": "duffing", "arm2": "arm2", "bergman": "bergman",
           "user_arm2": "arm2"}
PLANT_POINTS = 4096
DIAGNOSTIC_POINTS = 4096
#: (API label, C label): the one-core rows (the worker) and the all-cores rows (this process)
ONE_CORE = ("api_1_device", "c_1_thread")
ALL_CORES = ("api_all_devices", "c_all_threads")
DIAGNOSTIC_LABEL = (
    "DIAGNOSTIC: the compiled call alone (no floor, chunks, transfers or summaries' host side)"
)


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


def one_core_command(cpu: int, cmd: list[str]) -> list[str]:
    """``cmd`` run with CPU affinity ``{cpu}`` from its start: a launcher sets it, then execs."""
    # A launcher, not a preexec_fn: that would fork this multithreaded process.
    return [
        sys.executable,
        "-c",
        f"import os, sys; os.sched_setaffinity(0, {{{cpu}}}); os.execv(sys.argv[1], sys.argv[1:])",
        *cmd,
    ]


def start_jax(devices: int) -> None:
    """This tree's fpijax, ``devices`` CPU devices (fixed before anything starts JAX), float64."""
    timing_worker.isolate(str(ROOT))  # measure this tree's fpijax, not an editable install's
    import jax

    jax.config.update("jax_num_cpu_devices", devices)
    jax.config.update("jax_enable_x64", True)
    jax.devices()


def tag(rows, process: str) -> None:
    """Mark each row with the process that measured it and that process's CPU affinity."""
    for row in rows:
        row.update(process=process, affinity=sorted(os.sched_getaffinity(0)))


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


def sweep_group(points: int, devices: int, labels: tuple[str, str], repeats: int) -> dict:
    """The API on ``devices`` devices and the C peer on as many threads at N = ``points``:
    first calls, then interleaved rounds."""
    import fpijax

    cycles = int(round(T_END / 1e-3))
    cfg = m2_config(points)
    grid = {"m2": np.linspace(*M2_GRID, points)}
    api, c = labels
    calls = {api: lambda: fpijax.sweep(cfg, devices=devices)}
    if not c_reference.unavailable():
        calls[c] = lambda: c_reference.simulate(grid, T_END, threads=devices)
    out = {
        label: {"first_call_seconds": None, "run_seconds": [], "cpu_seconds": []} for label in calls
    }
    for label, fn in calls.items():
        wall, _, value = timed(fn)
        out[label]["first_call_seconds"] = wall
        if label == api:
            out[label]["first_call_compile_cache"] = value.manifest.get("compile_cache")
            out[label]["cycles"] = int(value.config.n_cycles)
            out[label]["diverged_points"] = int(np.sum(np.asarray(value.summary["diverged"])))
    for k in range(repeats):
        order = list(calls) if k % 2 == 0 else list(calls)[::-1]
        for label in order:
            wall, cpu, _ = timed(calls[label])
            out[label]["run_seconds"].append(wall)
            out[label]["cpu_seconds"].append(cpu)
    for row in out.values():
        best = min(row["run_seconds"])
        row["cycles_per_second"] = points * cycles / best
        row["cores_used"] = statistics.median(
            c / w for c, w in zip(row["cpu_seconds"], row["run_seconds"])
        )
    ratios = {}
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
        "cycles": cycles,
        "rows": out,
        "ratios": ratios,
        "load_average": list(os.getloadavg()),
    }


def merge_groups(one: dict, full: dict) -> dict:
    """One N's worker group and this process's in the layout of one process's group."""
    order = (ONE_CORE[0], ALL_CORES[0], ONE_CORE[1], ALL_CORES[1])
    rows = {**one["rows"], **full["rows"]}
    return {
        "points": full["points"],
        "cycles": full["cycles"],
        "rows": {label: rows[label] for label in order if label in rows},
        "ratios": {**one["ratios"], **full["ratios"]},
        "load_average": full["load_average"],
        "load_average_one_core_worker": one["load_average"],
    }


def cli_runs(points: int, devices: int, cpu: int, scratch: Path) -> dict:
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
    launch = [sys.executable, "-m", "fpijax.cli"]
    if devices == 1:
        launch = one_core_command(cpu, launch)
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


def diagnostic(devices: dict[str, int], repeats: int) -> dict:
    """The compiled batched loop alone (fpijax internals, via timing_worker.prepare), one row
    per name in ``devices`` (name -> device count)."""
    try:
        pkg = timing_worker.package()
        cfg = {"simulation": {"t_end": T_END}}
        rows = {}
        for name, d in devices.items():
            prep = timing_worker.prepare(pkg, cfg, "plant.m2", M2_GRID, DIAGNOSTIC_POINTS, d)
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
        return {"label": DIAGNOSTIC_LABEL, "points": DIAGNOSTIC_POINTS, "rows": rows}
    # Internals move under others' edits; the headline rows do not use them.
    except Exception as exc:
        return {"label": DIAGNOSTIC_LABEL, "unavailable": f"{type(exc).__name__}: {exc}"}


def merge_diagnostics(one: dict, full: dict) -> dict:
    """The worker's 1_device row and this process's all_devices row in one diagnostic."""
    if "unavailable" in one or "unavailable" in full:
        return {
            "label": DIAGNOSTIC_LABEL,
            "unavailable": one.get("unavailable") or full["unavailable"],
        }
    return {**full, "rows": {**one["rows"], **full["rows"]}}


def plant_type(plant: str):
    """``plant.type`` of a row: the shipped name, or the user plant's object."""
    if plant == "user_arm2":
        import user_arm2

        return user_arm2.PLANT
    return plant


def peer_call(plant: str, key: str, values, t_end: float, threads: int):
    """The C peer's run of ``plant`` over ``key`` = values (None where no compiler works)."""
    peer = PEER_OF[plant]
    name = key.split(".", 1)[1]
    if peer == "two_mass":
        if c_reference.unavailable():
            return None
        return lambda: c_reference.simulate({name: values}, t_end, threads=threads)
    if c_plants.unavailable(peer):
        return None
    return lambda: c_plants.simulate(peer, {name: values}, t_end, threads=threads)


def plant_rows(plants, devices: int, repeats: int, scale: float) -> list[dict]:
    """Every plant end to end beside its C peer: ``fpijax.sweep`` over 4096 points of one
    parameter on ``devices`` devices and the peer on as many threads, first calls, then
    ``repeats`` interleaved rounds (the order reversed every round)."""
    import fpijax

    rows = []
    for plant in plants:
        key, grid, t_end = PLANTS[plant]
        t_end = t_end * scale
        cfg = {
            "plant": {"type": plant_type(plant)},
            "simulation": {"t_end": t_end},
            "sweep": {key: {"start": grid[0], "stop": grid[1], "num": PLANT_POINTS}},
        }
        calls = {"api": functools.partial(fpijax.sweep, cfg, devices=devices)}
        peer = peer_call(plant, key, np.linspace(*grid, PLANT_POINTS), t_end, devices)
        if peer is not None:
            calls["c"] = peer
        first, _, res = timed(calls["api"])
        if peer is not None:
            timed(peer)  # compile and load
        runs = {label: [] for label in calls}
        for k in range(repeats):
            for label in (list(calls) if k % 2 == 0 else list(calls)[::-1]):
                runs[label].append(timed(calls[label]))
        cycles = int(res.config.n_cycles)
        best = {label: min(w for w, _, _ in r) for label, r in runs.items()}
        row = {
            "plant": plant,
            "key": key,
            "grid": list(grid),
            "points": PLANT_POINTS,
            "devices": devices,
            "t_end": t_end,
            "cycles": cycles,
            "first_call_seconds": first,
            "first_call_compile_cache": res.manifest.get("compile_cache"),
            "run_seconds": [w for w, _, _ in runs["api"]],
            "cores_used": statistics.median(c / w for w, c, _ in runs["api"]),
            "cycles_per_second": PLANT_POINTS * cycles / best["api"],
            "diverged_points": int(np.sum(np.asarray(res.summary["diverged"]))),
            "c_peer": PEER_OF[plant],
        }
        if peer is not None:
            row["c_run_seconds"] = [w for w, _, _ in runs["c"]]
            row["c_cycles_per_second"] = PLANT_POINTS * cycles / best["c"]
            row["ratio_vs_c"] = best["c"] / best["api"]
            row["ratio_vs_c_median_of_rounds"] = statistics.median(
                c[0] / a[0] for a, c in zip(runs["api"], runs["c"])
            )
        rows.append(row)
        log(
            f"{plant:9s} devices {devices}: {row['cycles_per_second'] / 1e6:7.3f} M cycles/s"
            + (f", C {row['c_cycles_per_second'] / 1e6:7.3f}, ratio {row['ratio_vs_c']:.2f}"
               if peer is not None else "")
            + f", first call {first:.1f} s, {cycles} cycles"
        )
    return rows


def plants_table(rows: list[dict]) -> dict:
    """Per plant: fpijax and its C peer (M cycles/s) and their ratio, one core and all cores."""
    table = {}
    for row in rows:
        side = "one_core" if row["devices"] == 1 else "all_cores"
        entry = table.setdefault(row["plant"], {"cycles": row["cycles"], "c_peer": row["c_peer"]})
        entry[side] = {
            "fpijax": row["cycles_per_second"] / 1e6,
            "c": row.get("c_cycles_per_second", float("nan")) / 1e6,
            "ratio": row.get("ratio_vs_c"),
            "ratio_median_of_rounds": row.get("ratio_vs_c_median_of_rounds"),
        }
    lines = ["| plant | C peer | 1 core: fpijax / C | ratio | all cores: fpijax / C | ratio |",
             "|---|---|---|---|---|---|"]
    for plant, e in table.items():
        cells = []
        for side in ("one_core", "all_cores"):
            v = e.get(side)
            cells += ([f"{v['fpijax']:.2f} / {v['c']:.2f}",
                       f"{v['ratio']:.2f}" if v["ratio"] is not None else "-"]
                      if v else ["-", "-"])
        lines.append(f"| {plant} | {e['c_peer']} | " + " | ".join(cells) + " |")
    return {"unit": "M cycles/s", "rows": table, "markdown": lines}


def one_core_worker(spec: dict) -> int:
    """The one-core rows, printed as one JSON line; run by :func:`one_core_rows`."""
    start_jax(1)
    import jax

    out = {
        "affinity": sorted(os.sched_getaffinity(0)),
        "jax_devices": jax.device_count(),
        "sweep": [sweep_group(n, 1, ONE_CORE, spec["repeats"]) for n in spec["points"]],
    }
    if spec["diagnostic"]:
        out["diagnostic"] = diagnostic({"1_device": 1}, spec["repeats"])
    out["plants"] = plant_rows(spec["plants"], 1, spec["repeats"], spec["scale"])
    for group in out["sweep"]:
        tag(group["rows"].values(), "one-core worker")
    tag(out.get("diagnostic", {}).get("rows", {}).values(), "one-core worker")
    tag(out["plants"], "one-core worker")
    print(json.dumps(out))
    return 0


def one_core_rows(cpu: int, spec: dict) -> dict:
    """This script as a worker whose affinity is ``{cpu}`` from its start (JAX sees one core, as
    under ``taskset -c CPU``); its progress goes to this stderr, its rows come back as JSON."""
    cmd = one_core_command(
        cpu, [sys.executable, str(Path(__file__).resolve()), "--one-core-worker", json.dumps(spec)]
    )
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)  # FPIJAX_CACHE_DIR inherited
    if proc.returncode:
        raise RuntimeError(f"the one-core worker failed ({proc.returncode}): {' '.join(cmd)}")
    out = json.loads(proc.stdout.splitlines()[-1])
    out["wall_seconds"] = time.perf_counter() - t0
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--quick",
        action="store_true",
        help="N = 61 and 4096, 2 rounds, plant horizons / 4 (5 min at load 8 on 2 cores)",
    )
    parser.add_argument("--points", type=int, nargs="+", help=f"grid sizes (default {POINTS})")
    parser.add_argument("--plants", nargs="*", choices=sorted(PLANTS), help="default: all five")
    parser.add_argument("--repeats", type=int, help="timed calls after the first (default 3)")
    parser.add_argument("--skip-cli", action="store_true")
    parser.add_argument("--skip-diagnostic", action="store_true")
    parser.add_argument(
        "--out", type=Path, help="also write the JSON here (e.g. benchmarks/result.json)"
    )
    parser.add_argument("--one-core-worker", metavar="SPEC", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one_core_worker:
        return one_core_worker(json.loads(args.one_core_worker))
    points = args.points or ((61, 4096) if args.quick else POINTS)
    plants = list(PLANTS) if args.plants is None else args.plants
    repeats = args.repeats or (2 if args.quick else 3)
    scale = 0.25 if args.quick else 1.0

    started = time.perf_counter()
    scratch = Path(tempfile.mkdtemp(prefix="fpijax-bench-"))
    # A fresh compile cache, shared with the one-core worker (inherited through the environment).
    os.environ["FPIJAX_CACHE_DIR"] = str(scratch / "cache")
    cores = len(os.sched_getaffinity(0))
    start_jax(cores)  # one CPU device per core
    cpu = min(os.sched_getaffinity(0))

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
            "one_device": f"a worker process started with affinity {{{cpu}}}: JAX sees one core "
            "(jax_num_cpu_devices 1); api_1_device, c_1_thread, the diagnostic's 1_device row "
            "and the plants' devices 1 rows come from it, the all-devices rows from the main "
            "process",
        },
        "c_peer": {"unavailable": c_reference.unavailable()}
        if c_reference.unavailable()
        else {"command": c_reference.library().command, "source": "benchmarks/peers/c_reference.c"},
    }
    log(
        f"{out['machine']['cpu_model']} ({out['machine']['vector_isa']}), {cores} cores, "
        f"fpijax {out['machine']['fpijax_file']}"
    )
    log(f"one-core worker (affinity {{{cpu}}}):")
    spec = {
        "points": list(points),
        "plants": plants,
        "repeats": repeats,
        "scale": scale,
        "diagnostic": not args.skip_diagnostic,
    }
    one = one_core_rows(cpu, spec)
    out["one_core_worker"] = {k: one[k] for k in ("affinity", "jax_devices", "wall_seconds")}
    log(f"main process ({cores} cores):")
    full = [sweep_group(n, cores, ALL_CORES, repeats) for n in points]
    for group in full:
        tag(group["rows"].values(), "main")
    out["sweep"] = [merge_groups(a, b) for a, b in zip(one["sweep"], full)]
    if not args.skip_diagnostic:
        diag = diagnostic({"all_devices": cores}, repeats)
        tag(diag.get("rows", {}).values(), "main")
        out["diagnostic_compiled_call"] = merge_diagnostics(one["diagnostic"], diag)
    if not args.skip_cli:
        out["cli"] = [cli_runs(n, d, cpu, scratch) for n in points for d in (1, cores)]
        c_best = {
            g["points"]: {k: v["cycles_per_second"] for k, v in g["rows"].items()}
            for g in out["sweep"]
        }
        for row in out["cli"]:
            c = c_best[row["points"]].get("c_1_thread" if row["devices"] == 1 else "c_all_threads")
            row["ratio_warm_vs_c"] = row["cycles_per_second_warm"] / c if c else None
    plants_full = plant_rows(plants, cores, repeats, scale)
    tag(plants_full, "main")
    # Per plant its 1-device row, then its all-devices row, as one process wrote them.
    out["plants"] = [row for pair in zip(one["plants"], plants_full) for row in pair]
    out["plants_table"] = plants_table(out["plants"])
    for line in out["plants_table"]["markdown"]:
        log(line)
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
