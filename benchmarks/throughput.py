"""Throughput of the fpijax sweep engine: four plants, the pre-redesign package, NumPy, Numba.

All in one run; prints one JSON object on stdout (progress on stderr)::

    python benchmarks/throughput.py                    # batches 1, 64, 1024, 4096
    python benchmarks/throughput.py --batch 16384      # add more batch sizes
    python benchmarks/throughput.py --skip-references --skip-pre-redesign

Three parts, all timed the same way: AOT ``lower().compile()`` timed on its own, then the
minimum of ``--repeats`` runs, each ended by ``block_until_ready``; cycles_per_second is
points × cycles / run seconds.

1. ``results``: every plant over a grid of one of its parameters (two_mass ``plant.m2``,
   duffing ``plant.k3``, arm2 ``plant.m2``, bergman ``plant.p3``), on the generic autodiff
   path (``from_config(cfg, closed_form=False)``), and two_mass also on its closed forms (the
   default), on one and on all CPU devices. The horizon is picked per measurement so that a
   run takes about ``--target-seconds`` (a short pilot compile estimates the rate for the
   first batch of a series; the later ones extrapolate from it and recompile once only when
   the run falls outside 0.3–1 s).
2. ``pre_redesign``: two_mass at batch 4096 against the package before the redesign (git
   commit 763b24f, the parent of the layout move). That code is not in the tree: it is
   extracted at run time (``git archive``) into a temporary directory, and two worker
   processes (``timing_worker.py``), one per package, compile the same grid and horizon; their
   runs are interleaved round by round (ABBA order), on one and on all CPU devices. Each
   worker reports the ``fpijax.__file__`` it imported (and that no ``fpijax.*`` module came
   from elsewhere), and the two must agree on the summaries (the same SPEC defaults). The
   ratio is reported from wall time (cycles per second) and, steadier on a shared machine,
   from the worker's CPU time per run.
3. The NumPy and Numba references (two_mass only) on the same m2 grid: the NumPy loop on a
   short horizon and few points (it is slow), scaled to cycles per second.
4. ``peers``: fpijax against the two performance peers, in the same run and on the same work
   (two_mass closed forms, plant.m2 grid, batch 4096, 1000 cycles): the hand-vectorised C
   loop (``c_reference.c``, compiled on the fly; skipped with a message where no C compiler
   works) on 1 thread and on all, and the Numba peer (``numba_peer.py``) with ``prange``;
   fpijax on 1 device and on all, pinned to one core (a worker process: a 1-device program
   runs independent kernels on XLA's thread pool, so "1 device" may use two cores), and
   with ``--xla_cpu_prefer_vector_width=512`` (a worker: XLA reads its flags at start). Their runs alternate round by round;
   reported are the best wall-clock cycles/s, the cycles per CPU-second, and the ratios
   fpijax/C (1 device against 1 thread, all against all), best and median of the rounds.
5. ``startup``: wall time of ``import fpijax``, of ``fpijax --help``, ``keys`` and
   ``check`` (and whether they imported JAX), and the compile time of the m2 preset's sweep,
   cold (an empty persistent cache) and cached (a second process on the same cache).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import resource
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
sys.path.insert(0, str(HERE))

import timing_worker  # noqa: E402

#: plant → (swept key, grid range); the grid is linspace over the range.
PLANTS = {
    "two_mass": ("plant.m2", (0.5, 2.0)),
    "duffing": ("plant.k3", (5.0, 20.0)),
    "arm2": ("plant.m2", (0.5, 2.0)),
    "bergman": ("plant.p3", (2.5e-5, 1.0e-4)),
}
#: (plant, closed_form) pairs timed in part 1.
PATHS = [
    ("two_mass", True),
    ("two_mass", False),
    ("duffing", False),
    ("arm2", False),
    ("bergman", False),
]
PRE_REDESIGN = "763b24f"
PILOT_CYCLES = 50
MIN_CYCLES = 20
MAX_CYCLES = 2_000_000
RANGE = (0.3, 1.0)  # run seconds accepted without a retune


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
    return np.linspace(*PLANTS["two_mass"][1], points)


def plant_dt(pkg, plant: str) -> float:
    return float(pkg.config.load_config({"plant": {"type": plant}}).simulation.dt)


def plant_config(plant: str, cycles: int, dt: float) -> dict:
    return {"plant": {"type": plant}, "simulation": {"t_end": cycles * dt}}


def path_name(closed_form: bool) -> str:
    return "closed_form" if closed_form else "autodiff"


# --------------------------------------------------------------------------------------
# 1. Every plant, this package
# --------------------------------------------------------------------------------------


def clamp_cycles(target: float, seconds_per_cycle: float) -> int:
    return int(min(MAX_CYCLES, max(MIN_CYCLES, round(target / seconds_per_cycle))))


def estimate_per_cycle(series: list[tuple[int, float]], batch: int) -> float | None:
    """Seconds per cycle for ``batch`` from the series' measured (batch, seconds per cycle):
    a line through the two nearest measured batches, or proportional to one."""
    if not series:
        return None
    near = sorted(series, key=lambda bt: abs(math.log(bt[0] / batch)))[:2]
    if len(near) == 1 or near[0][0] == near[1][0]:
        b, t = near[0]
        return t * batch / b
    (b1, t1), (b2, t2) = near
    slope = (t2 - t1) / (b2 - b1)
    est = t1 + slope * (batch - b1)
    return est if est > 0 else t1 * batch / b1


def time_point(pkg, plant, closed_form, batch, devices, estimate, target, repeats) -> dict:
    """One measurement; the horizon gives a run of about ``target`` seconds."""
    key, grid = PLANTS[plant]
    dt = plant_dt(pkg, plant)
    retunes = 0

    def attempt(cycles, reps):
        prep = timing_worker.prepare(
            pkg, plant_config(plant, cycles, dt), key, grid, batch, devices, closed_form
        )
        return prep, timing_worker.time_runs(prep, reps)

    if estimate is None:
        prep, runs = attempt(PILOT_CYCLES, 1)
        estimate = min(runs) / PILOT_CYCLES
        if RANGE[0] <= min(runs) <= RANGE[1]:
            runs += timing_worker.time_runs(prep, repeats - 1)
        else:
            prep = None
    else:
        prep = None
    if prep is None:
        prep, runs = attempt(clamp_cycles(target, estimate), repeats)
        if not RANGE[0] <= min(runs) <= RANGE[1]:
            retunes += 1
            prep, runs = attempt(clamp_cycles(target, min(runs) / prep.cycles), repeats)
    best = min(runs)
    last = prep.compiled(prep.params)
    return {
        "plant": plant,
        "path": path_name(closed_form),
        "key": key,
        "grid": list(grid),
        "batch": batch,
        "devices": prep.devices,
        "cycles": prep.cycles,
        "t_end": prep.cycles * dt,
        "cycles_per_second": batch * prep.cycles / best,
        "compile_seconds": prep.compile_seconds,
        "run_seconds": best,
        "run_seconds_all": runs,
        "horizon_retunes": retunes,
        "diverged_points": int(np.sum(np.asarray(last["diverged"]))),
        "peak_rss_mb": peak_rss_mb(),
        "xla_flops": prep.flops,
    }


def time_plants(pkg, batches, device_counts, target, repeats, paths, log) -> list[dict]:
    results = []
    for plant, closed_form in paths:
        for d in device_counts:
            series: list[tuple[int, float]] = []
            for b in sorted(batches, reverse=True):
                if b % d:
                    continue
                est = estimate_per_cycle(series, b)
                r = time_point(pkg, plant, closed_form, b, d, est, target, repeats)
                series.append((b, r["run_seconds"] / r["cycles"]))
                results.append(r)
                log(
                    f"{plant:9s} {r['path']:11s} batch {b:5d} devices {d}: "
                    f"{r['cycles_per_second'] / 1e6:7.3f} M cycles/s, run {r['run_seconds']:.3f} s,"
                    f" compile {r['compile_seconds']:.2f} s, {r['cycles']} cycles"
                )
    return results


def flops_per_cycle(pkg, plant: str, closed_form: bool, batch: int = 64) -> dict:
    """XLA's cost_analysis flop count of the batched loop, per point and cycle.

    XLA counts a while loop's body once, whatever its trip count, so compiling the same
    loop for two horizons and seeing the same count tells that the count is one cycle's."""
    key, grid = PLANTS[plant]
    dt = plant_dt(pkg, plant)
    a, b = (
        timing_worker.prepare(pkg, plant_config(plant, n, dt), key, grid, batch, 1, closed_form)
        for n in (PILOT_CYCLES, 2 * PILOT_CYCLES)
    )
    same = math.isclose(a.flops, b.flops, rel_tol=1e-6)
    per_cycle = a.flops / batch if same else (b.flops - a.flops) / batch / a.cycles
    return {
        "flops_per_cycle": per_cycle,
        "method": "XLA cost_analysis, body counted once"
        if same
        else "XLA cost_analysis, difference of two horizons",
    }


# --------------------------------------------------------------------------------------
# 2. Against the pre-redesign package
# --------------------------------------------------------------------------------------


def compare_pre_redesign(commit, device_counts, target, rounds, repeats, batch, log) -> dict:
    """two_mass at ``batch``: this package against ``commit``'s, interleaved in one run."""
    key, grid = PLANTS["two_mass"]
    tmp = Path(tempfile.mkdtemp(prefix="fpijax-pre-redesign-"))
    workers = {}
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, "fpijax"],
            check=True,
            capture_output=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
        sha = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", commit],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
        workers = {"new": timing_worker.Worker(ROOT, tmp), "old": timing_worker.Worker(tmp, tmp)}
        hello = {name: w.ask(op="hello") for name, w in workers.items()}
        for name, where in (("new", ROOT), ("old", tmp)):
            expected = (where / "fpijax" / "__init__.py").resolve()
            if Path(hello[name]["file"]).resolve() != expected:
                raise RuntimeError(f"{name} worker imported {hello[name]['file']}, not {expected}")
        foreign = {name: h["foreign_modules"] for name, h in hello.items() if h["foreign_modules"]}
        if foreign:
            raise RuntimeError(f"modules from outside the package: {foreign}")
        if hello["old"]["layout"] != "pre-redesign" or hello["new"]["layout"] != "redesign":
            raise RuntimeError(f"unexpected layouts: {hello}")
        log(f"pre-redesign worker: {hello['old']['file']}; new worker: {hello['new']['file']}")

        out = {
            "commit": sha,
            "batch": batch,
            "key": key,
            "grid": list(grid),
            "imported": {name: h["file"] for name, h in hello.items()},
            "rounds": rounds,
            "repeats_per_round": repeats,
            "order": "ABBA: new first in even rounds, old first in odd rounds",
            "by_devices": {},
        }
        names = ["sigma_d_max", "sigma_q_max", "error_max", "force_max", "diverged"]
        cycles = {}
        for d in device_counts:
            # Pilot on the new package for the horizon; both then compile the same one.
            workers["new"].ask(
                op="prepare",
                id="pilot",
                config={"simulation": {"t_end": PILOT_CYCLES * 1e-3}},
                key=key,
                grid=list(grid),
                batch=batch,
                devices=d,
            )
            pilot = min(workers["new"].ask(op="time", id="pilot", repeats=2)["seconds"])
            cycles[d] = clamp_cycles(target, pilot / PILOT_CYCLES)
            compile_s, flops = {}, {}
            for name, w in workers.items():
                reply = w.ask(
                    op="prepare",
                    id=f"d{d}",
                    config={"simulation": {"t_end": cycles[d] * 1e-3}},
                    key=key,
                    grid=list(grid),
                    batch=batch,
                    devices=d,
                )
                if reply["foreign_modules"]:
                    raise RuntimeError(f"{name}: modules from outside: {reply['foreign_modules']}")
                if reply["cycles"] != cycles[d] or reply["devices"] != d:
                    raise RuntimeError(f"{name} worker compiled {reply}, wanted {cycles[d]}, {d}")
                compile_s[name] = reply["compile_seconds"]
                flops[name] = reply["flops"] * d / batch
            sums = {
                name: w.ask(op="summary", id=f"d{d}", names=names) for name, w in workers.items()
            }
            diff = 0.0
            for n in names:
                a, b = np.asarray(sums["new"][n], float), np.asarray(sums["old"][n], float)
                scale = np.maximum(np.abs(b), 1e-300)
                diff = max(diff, float(np.nanmax(np.abs(a - b) / scale)))
            out["by_devices"][str(d)] = {
                "devices": d,
                "cycles": cycles[d],
                "t_end": cycles[d] * 1e-3,
                "compile_seconds": compile_s["new"],
                "pre_redesign_compile_seconds": compile_s["old"],
                "summary_max_rel_diff_new_vs_old": diff,
                "xla_flops_per_point_cycle": flops["new"],
                "pre_redesign_xla_flops_per_point_cycle": flops["old"],
            }
        runs = {(name, d): [] for name in workers for d in device_counts}
        cpu = {(name, d): [] for name in workers for d in device_counts}
        for rnd in range(rounds):
            order = ("new", "old") if rnd % 2 == 0 else ("old", "new")
            for d in device_counts:
                for name in order:
                    reply = workers[name].ask(op="time", id=f"d{d}", repeats=repeats)
                    runs[name, d].append(reply["seconds"])
                    cpu[name, d].append(reply["cpu_seconds"])
            log(
                f"round {rnd + 1}/{rounds}, new/old (wall, cpu): "
                + ", ".join(
                    f"{d} dev {min(runs['old', d][-1]) / min(runs['new', d][-1]):.3f}, "
                    f"{min(cpu['old', d][-1]) / min(cpu['new', d][-1]):.3f}"
                    for d in device_counts
                )
            )
        for d in device_counts:
            entry = out["by_devices"][str(d)]
            points_cycles = batch * cycles[d]
            new_best = min(min(r) for r in runs["new", d])
            old_best = min(min(r) for r in runs["old", d])
            per_round = [min(o) / min(n) for n, o in zip(runs["new", d], runs["old", d])]
            cpu_new = min(min(r) for r in cpu["new", d])
            cpu_old = min(min(r) for r in cpu["old", d])
            entry.update(
                {
                    "cycles_per_second": points_cycles / new_best,
                    "pre_redesign_cycles_per_second": points_cycles / old_best,
                    "ratio_new_over_old": old_best / new_best,
                    "ratio_per_round": per_round,
                    "ratio_median_of_rounds": statistics.median(per_round),
                    "cpu_ratio_new_over_old": cpu_old / cpu_new,
                    "cpu_seconds_min_new": cpu_new,
                    "cpu_seconds_min_old": cpu_old,
                    "run_seconds_new": runs["new", d],
                    "run_seconds_old": runs["old", d],
                    "cpu_seconds_new": cpu["new", d],
                    "cpu_seconds_old": cpu["old", d],
                    "keeps_90_percent": old_best / new_best >= 0.9,
                }
            )
        return out
    finally:
        for w in workers.values():
            w.close()
        shutil.rmtree(tmp, ignore_errors=True)


# --------------------------------------------------------------------------------------
# 3. NumPy and Numba references
# --------------------------------------------------------------------------------------


def time_reference(fn, points: int, t_end: float, repeats: int) -> float:
    plant = {"m2": m2_values(points)}
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(plant, t_end, True)
        best = min(best, time.perf_counter() - t0)
    return points * round(t_end / 1e-3) / best


def references(t_end: float, repeats: int) -> dict:
    import numpy_reference as npref

    out = {
        "numpy_loop_cycles_per_second": time_reference(npref.simulate_loop, 4, 0.1, 1),
        "numpy_vectorized_cycles_per_second": time_reference(
            npref.simulate_vectorized, 4096, 0.05, 1
        ),
        "numpy_horizons": {"loop": "4 points x 0.1 s", "vectorized": "4096 points x 0.05 s"},
    }
    try:
        import numba_reference as nbref
    except ImportError:
        out["numba"] = 'not installed: pip install -e ".[bench]"'
        return out
    nbref.simulate_serial({"m2": m2_values(2)}, 0.01, True)  # compile outside the timing
    nbref.simulate_parallel({"m2": m2_values(2)}, 0.01, True)
    out["numba_serial_cycles_per_second"] = time_reference(
        nbref.simulate_serial, 4096, t_end, repeats
    )
    out["numba_parallel_cycles_per_second"] = time_reference(
        nbref.simulate_parallel, 4096, t_end, repeats
    )
    out["numba_threads"] = int(nbref.numba.get_num_threads())
    out["numba_horizon"] = f"4096 points x {t_end} s"
    return out


# --------------------------------------------------------------------------------------
# 4. The performance peers, same run, same work
# --------------------------------------------------------------------------------------

PEER_BATCH = 4096
PEER_CYCLES = 1000


def _cpu_run(fn) -> tuple[float, float]:
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def compare_peers(pkg, device_counts, rounds, repeats, log) -> dict:
    """fpijax, the C peer and the Numba peer on the same grid and horizon, interleaved."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before any OpenMP runtime starts
    import c_reference

    grid = {"m2": m2_values(PEER_BATCH)}
    t_end = PEER_CYCLES * 1e-3
    cores = len(os.sched_getaffinity(0))
    out: dict = {
        "batch": PEER_BATCH,
        "cycles": PEER_CYCLES,
        "t_end": t_end,
        "grid": "plant.m2 = linspace(0.5, 2.0, 4096), two_mass, closed forms, frictionless",
        "rounds": rounds,
        "repeats_per_round": repeats,
        "order": "rotated and reversed every round",
        "load_average_at_start": os.getloadavg(),
    }
    runners: dict = {}
    reason = c_reference.unavailable()
    if reason:
        out["c_simd"] = f"skipped: {reason}"
        log(f"C peer skipped: {reason}")
    else:
        lib = c_reference.library()
        out["c_compile_command"] = lib.command
        for threads in sorted({1, cores}):
            runners[f"c_simd_{threads}_threads"] = lambda th=threads: c_reference.simulate(
                grid, t_end, threads=th
            )
    try:
        import numba_peer

        numba_peer.simulate({"m2": m2_values(8)}, 0.01)  # compile outside the timing
        runners["numba_peer_parallel"] = lambda: numba_peer.simulate(grid, t_end)
        out["numba_threads"] = int(numba_peer.numba.get_num_threads())
    except ImportError:
        out["numba_peer"] = 'skipped: numba not installed (pip install -e ".[bench]")'
    import jax

    preps = {}
    for d in device_counts:
        prep = timing_worker.prepare(
            pkg, {"simulation": {"t_end": t_end}}, "plant.m2", (0.5, 2.0), PEER_BATCH, d, True
        )
        preps[d] = prep
        runners[f"fpijax_{d}_devices"] = lambda p=prep: jax.block_until_ready(p.compiled(p.params))
        out[f"fpijax_{d}_devices_compile_seconds"] = prep.compile_seconds
    # Two worker processes: fpijax with 512-bit vectors (XLA reads XLA_FLAGS at start), and
    # fpijax pinned to one core (a 1-device program runs independent kernels on XLA's thread
    # pool, so on an idle machine "1 device" uses more than one core).
    flags = "--xla_cpu_prefer_vector_width=512"
    workers = {
        "vw512": timing_worker.Worker(ROOT, ROOT, env={"XLA_FLAGS": flags}),
        "one_core": timing_worker.Worker(
            ROOT, ROOT, args=("--cpus", str(min(os.sched_getaffinity(0))))
        ),
    }
    try:
        remotes = {}
        for wname, worker in workers.items():
            worker.ask(op="hello")
            for d in device_counts if wname == "vw512" else [1]:
                worker.ask(
                    op="prepare",
                    id=f"d{d}",
                    config={"simulation": {"t_end": t_end}},
                    key="plant.m2",
                    grid=[0.5, 2.0],
                    batch=PEER_BATCH,
                    devices=d,
                    closed_form=True,
                )
                label = (
                    f"fpijax_{d}_devices_vector_width_512" if wname == "vw512" else "fpijax_1_core"
                )
                remotes[label] = (worker, d)

        def remote(spec):
            worker, d = spec
            reply = worker.ask(op="time", id=f"d{d}", repeats=1)
            return reply["seconds"][0], reply["cpu_seconds"][0]

        # Agreement: the C peer and fpijax on the same 4096 points.
        if not reason:
            c = c_reference.simulate(grid, t_end)
            f = preps[max(device_counts)].compiled(preps[max(device_counts)].params)
            out["c_vs_fpijax_max_rel_diff"] = {
                n: float(np.nanmax(np.abs(np.asarray(f[n]) - c[n]) / np.abs(c[n]).clip(1e-300)))
                for n in ("sigma_d_max", "sigma_d_rms", "sigma_q_max", "error_max", "force_max")
            }
        names = list(runners) + list(remotes)
        for name in names:  # warm
            if name in runners:
                runners[name]()
            else:
                remote(remotes[name])
        wall = {n: [] for n in names}
        cpu = {n: [] for n in names}
        for r in range(rounds):
            order = names[r % len(names) :] + names[: r % len(names)]
            if r % 2:
                order = order[::-1]
            for name in order:
                for _ in range(repeats):
                    w, c_ = remote(remotes[name]) if name in remotes else _cpu_run(runners[name])
                    wall[name].append(w)
                    cpu[name].append(c_)
            log(
                f"peers round {r + 1}/{rounds}: "
                + ", ".join(
                    f"{n} {PEER_BATCH * PEER_CYCLES / min(wall[n][-repeats:]) / 1e6:.2f}M"
                    for n in names
                )
            )
    finally:
        for worker in workers.values():
            worker.close()
    pc = PEER_BATCH * PEER_CYCLES
    table = {}
    for n in names:
        table[n] = {
            "cycles_per_second": pc / min(wall[n]),
            "cycles_per_cpu_second": pc / min(cpu[n]),
            "run_seconds": wall[n],
            "cpu_seconds": cpu[n],
        }
    out["results"] = table
    out["load_average_at_end"] = os.getloadavg()
    for n in names:  # CPU seconds per wall second of the best run: the cores it really had
        i = min(range(len(wall[n])), key=lambda j: wall[n][j])
        table[n]["cores_used_in_best_run"] = cpu[n][i] / wall[n][i]
    if not reason:
        out["c_simd_cycles_per_second"] = {
            str(t): table[f"c_simd_{t}_threads"]["cycles_per_second"] for t in sorted({1, cores})
        }

        def per_round(a, b):
            ra = [min(wall[a][i : i + repeats]) for i in range(0, len(wall[a]), repeats)]
            rb = [min(wall[b][i : i + repeats]) for i in range(0, len(wall[b]), repeats)]
            return [y / x for x, y in zip(ra, rb)]

        ratios = {}
        for d in device_counts:
            threads = 1 if d == 1 else cores
            for label, name in (
                ("", f"fpijax_{d}_devices"),
                ("_vector_width_512", f"fpijax_{d}_devices_vector_width_512"),
            ):
                c_name = f"c_simd_{threads}_threads"
                rounds_ratio = per_round(name, c_name)
                ratios[f"fpijax_{d}_devices{label}_over_c_{threads}_threads"] = {
                    "best": table[name]["cycles_per_second"] / table[c_name]["cycles_per_second"],
                    "median_of_rounds": statistics.median(rounds_ratio),
                    "per_round": rounds_ratio,
                    "cpu_time": table[name]["cycles_per_cpu_second"]
                    / table[c_name]["cycles_per_cpu_second"],
                }
        name = "fpijax_1_core"
        rounds_ratio = per_round(name, "c_simd_1_threads")
        ratios["fpijax_1_core_over_c_1_threads"] = {
            "best": table[name]["cycles_per_second"]
            / table["c_simd_1_threads"]["cycles_per_second"],
            "median_of_rounds": statistics.median(rounds_ratio),
            "per_round": rounds_ratio,
            "cpu_time": table[name]["cycles_per_cpu_second"]
            / table["c_simd_1_threads"]["cycles_per_cpu_second"],
        }
        out["ratios"] = ratios
    return out


# --------------------------------------------------------------------------------------
# 5. Start-up
# --------------------------------------------------------------------------------------

_PROBE = """
import sys, time, runpy
t0 = time.perf_counter()
sys.argv = ["fpijax"] + sys.argv[1:]
try:
    runpy.run_module("fpijax.cli", run_name="__main__")
except SystemExit:
    pass
print("\\nPROBE", time.perf_counter() - t0, "jax" in sys.modules, file=sys.stderr)
"""

_COMPILE = """
import json, sys, time
t0 = time.perf_counter()
import fpijax
from fpijax.batch._cache import enable_compile_cache
enable_compile_cache(sys.argv[1])
r = fpijax.sweep("sweeps/m2.yaml")
m = r.manifest
print(json.dumps({"compile_seconds": m["compile_seconds"], "cache": m["compile_cache"],
                  "wall_seconds": time.perf_counter() - t0}))
"""


def _wall(cmd, repeats=3, **kw) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=False, **kw)
        best = min(best, time.perf_counter() - t0)
    return best


def startup(log) -> dict:
    """Import and command start-up times (fresh processes), and the m2 preset's compile."""
    py = sys.executable
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    out = {
        "python_startup_seconds": _wall([py, "-c", "pass"]),
        "import_fpijax_seconds": _wall([py, "-c", "import fpijax"], env=env, cwd=ROOT),
        "import_jax_seconds": _wall([py, "-c", "import jax"], env=env, cwd=ROOT),
    }
    script = shutil.which("fpijax")
    if script:
        out["fpijax_help_console_script_seconds"] = _wall([script, "--help"], cwd=ROOT)
    commands = {
        "help": ["--help"],
        "keys": ["keys"],
        "check": ["check", "sweeps/m2.yaml"],
    }
    for name, args in commands.items():
        best, jax_seen = math.inf, None
        for _ in range(3):
            t0 = time.perf_counter()
            proc = subprocess.run(
                [py, "-c", _PROBE, *args], capture_output=True, text=True, env=env, cwd=ROOT
            )
            wall = time.perf_counter() - t0
            line = [x for x in proc.stderr.splitlines() if x.startswith("PROBE")]
            if line:
                jax_seen = line[-1].split()[2] == "True"
            best = min(best, wall)
        out[f"{name}_seconds"] = best
        out[f"{name}_imports_jax"] = jax_seen
    with tempfile.TemporaryDirectory() as cache:
        for label in ("cold", "cached"):
            proc = subprocess.run(
                [py, "-c", _COMPILE, cache], capture_output=True, text=True, env=env, cwd=ROOT
            )
            try:
                res = json.loads(proc.stdout.strip().splitlines()[-1])
            except (IndexError, ValueError):
                res = {"error": proc.stderr[-500:]}
            out[f"m2_preset_compile_{label}"] = res
    log(
        "start-up: import {:.2f} s, help {:.2f} s (jax imported: {}), m2 compile cold {} s, "
        "cached {} s".format(
            out["import_fpijax_seconds"],
            out["help_seconds"],
            out["help_imports_jax"],
            out["m2_preset_compile_cold"].get("compile_seconds"),
            out["m2_preset_compile_cached"].get("compile_seconds"),
        )
    )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--batch", type=int, action="append", default=[], help="add a batch size (repeatable)"
    )
    parser.add_argument(
        "--batches", type=int, nargs="*", default=[1, 64, 1024, 4096], help="base batch sizes"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--target-seconds", type=float, default=0.5, help="aimed run time of one timing"
    )
    parser.add_argument(
        "--plants", nargs="*", default=None, help="only these plants (default: all four)"
    )
    parser.add_argument("--rounds", type=int, default=8, help="interleaved rounds, pre-redesign")
    parser.add_argument("--pre-redesign-commit", default=PRE_REDESIGN)
    parser.add_argument("--skip-pre-redesign", action="store_true")
    parser.add_argument("--skip-references", action="store_true")
    parser.add_argument("--skip-peers", action="store_true")
    parser.add_argument("--skip-startup", action="store_true")
    parser.add_argument("--peer-rounds", type=int, default=5, help="interleaved rounds, peers")
    parser.add_argument("--reference-t-end", type=float, default=1.0, help="Numba horizon (s)")
    args = parser.parse_args(argv)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    started = time.perf_counter()
    pkg = timing_worker.start()
    import jax

    batches = sorted(set(args.batches + args.batch))
    device_counts = sorted({1, len(jax.local_devices())})
    paths = [p for p in PATHS if args.plants is None or p[0] in args.plants]
    out = {
        "command": "python benchmarks/" + " ".join([Path(__file__).name, *(argv or sys.argv[1:])]),
        "device": str(jax.devices()[0]),
        "device_kind": jax.devices()[0].device_kind,
        "device_counts": device_counts,
        "cores": len(os.sched_getaffinity(0)),
        "cpu": platform.processor() or platform.machine(),
        "jax": jax.__version__,
        "target_run_seconds": args.target_seconds,
        "repeats": args.repeats,
    }
    if not args.skip_pre_redesign:
        out["pre_redesign"] = compare_pre_redesign(
            args.pre_redesign_commit,
            device_counts,
            args.target_seconds,
            args.rounds,
            args.repeats,
            4096,
            log,
        )
    results = time_plants(
        pkg, batches, device_counts, args.target_seconds, args.repeats, paths, log
    )
    out["results"] = results
    out["at_batch_4096"] = _by_path(results, 4096)
    flops = {f"{p}/{path_name(cf)}": flops_per_cycle(pkg, p, cf) for p, cf in paths}
    out["flops_per_cycle"] = {k: v["flops_per_cycle"] for k, v in flops.items()}
    out["flops_method"] = sorted({v["method"] for v in flops.values()})
    peak, assumed = cpu_peak_gflops()
    out["gflops_achieved"] = {
        k: max(cps.values()) * out["flops_per_cycle"][k] / 1e9
        for k, cps in out["at_batch_4096"].items()
    }
    out["gflops_peak"] = peak
    out["peak_assumptions"] = assumed
    if not args.skip_references and "two_mass/closed_form" in out["at_batch_4096"]:
        out.update(references(args.reference_t_end, args.repeats))
        at4096 = max(out["at_batch_4096"]["two_mass/closed_form"].values())
        ratios = {
            "vs_numpy_loop": at4096 / out["numpy_loop_cycles_per_second"],
            "vs_numpy_vectorized": at4096 / out["numpy_vectorized_cycles_per_second"],
        }
        if "numba_parallel_cycles_per_second" in out:
            ratios["vs_numba_serial"] = at4096 / out["numba_serial_cycles_per_second"]
            ratios["vs_numba_parallel"] = at4096 / out["numba_parallel_cycles_per_second"]
        out["ratios_at_batch_4096"] = ratios
    if not args.skip_peers:
        out["peers"] = compare_peers(pkg, device_counts, args.peer_rounds, 2, log)
        if "c_simd_cycles_per_second" in out["peers"]:
            out["c_simd_cycles_per_second"] = out["peers"]["c_simd_cycles_per_second"]
            out["fpijax_over_c_simd"] = {k: v["best"] for k, v in out["peers"]["ratios"].items()}
    if not args.skip_startup:
        out["startup"] = startup(log)
    out["peak_rss_mb"] = peak_rss_mb()
    out["wall_seconds"] = time.perf_counter() - started
    print(json.dumps(out, indent=2))
    return 0


def _by_path(results: list[dict], batch: int) -> dict:
    """{"plant/path": {"devices": cycles_per_second}} at one batch size."""
    table: dict[str, dict[str, float]] = {}
    for r in results:
        if r["batch"] == batch:
            table.setdefault(f"{r['plant']}/{r['path']}", {})[str(r["devices"])] = r[
                "cycles_per_second"
            ]
    return table


if __name__ == "__main__":
    sys.exit(main())
