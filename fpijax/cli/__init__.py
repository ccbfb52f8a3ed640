"""The ``fpijax`` command: parse, load the config, check the output directory, call the
library, write, report.

JAX is imported only inside the commands that compute, so ``fpijax --help`` answers at
once; ``fpijax check`` imports it for the plant doctor's one small compiled call. Every
refusal (a bad config, an output directory that holds something, is locked, is a file or
cannot be written) comes before computing, as one
``fpijax: error: ...`` line and exit 2; warnings are ``fpijax: warning: ...`` lines.

Default result directories: ``results/<name>/`` for ``sweep``, ``results/<name>-run/`` for
``run`` and ``results/<name>-<command>/`` for the analyses, so no two commands of one config
share one. See :mod:`fpijax.io._files` for the lock, the listing of what fpijax wrote
(``fpijax-files.jsonl``) and what ``--force`` removes (only that).
"""

from __future__ import annotations

import argparse
import errno
import math
import signal
import sys
import warnings
from pathlib import Path

from fpijax._errors import ConfigError
from fpijax.cli._args import add_config_arguments, add_output_arguments, use_agg
from fpijax.config._load import load_config, parse_set

# Throughput measured on the development machine (2 CPU cores, 2 devices; sweeps at batch
# 4096 from benchmarks/throughput_result.json, runs from a second ``fpijax.run`` of each
# plant's default, traces and the floor run included), in cycles per second. ``fpijax check``
# turns them into an estimate; a plant not listed gets the slowest.
SWEEP_CYCLES_PER_SECOND = {"two_mass": 9e6, "duffing": 1.5e7, "arm2": 9e5, "bergman": 1e7}
RUN_CYCLES_PER_SECOND = {"two_mass": 3e4, "duffing": 6e4, "arm2": 1.3e4, "bergman": 3e4}
COMPILE_SECONDS = (2, 10)  # what compiling took, from a warm compile cache to a cold one


def build_parser() -> argparse.ArgumentParser:
    from fpijax import __version__

    parser = argparse.ArgumentParser(
        prog="fpijax",
        description="Parameter-estimation-error significance metrics for FPI adaptive control.",
    )
    parser.add_argument("--version", action="version", version=f"fpijax {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "run",
        help="simulate one closed loop; write summary, traces, figures",
        description="Simulate the config's point (its sweep: section, if any, is not used) "
        "with its exact-model floor run, print the summaries with units and write "
        "summary.json, traces.npz, config.yaml and the figures.",
    )
    add_config_arguments(p, example="sweeps/exact.yaml")
    add_output_arguments(p, "results/<name>-run/")
    _max_hours(p)

    p = sub.add_parser(
        "sweep",
        help="run the config's sweep grid; write summary maps",
        description="Run every point of the config's sweep: grid (and the exact-model floor "
        "runs) in vmapped chunks; write summary.npz, summary.csv (units in its header), "
        "manifest.json and the maps.",
    )
    add_config_arguments(p, example="sweeps/m2.yaml")
    add_output_arguments(p, "results/<name>/")
    _max_hours(p)
    p.add_argument(
        "--batch-size",
        type=int,
        default=None,
        metavar="N",
        help="grid points per vmapped chunk (default 8192)",
    )
    p.add_argument(
        "--devices",
        type=int,
        default=None,
        metavar="D",
        help="devices to shard each chunk over (default: all; on CPU one per core); "
        "per process under --num-processes",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted sweep in --out (same config and --set "
        "overrides): keep its finished chunks, compute the rest; a missing or empty "
        "--out starts the sweep",
    )
    p.add_argument(
        "--rebuild-plan",
        action="store_true",
        help="with --resume: rebuild a missing or damaged chunks/plan.json from the "
        "finished chunks' records (checked against the config)",
    )
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use JAX's persistent compile cache (default: "
        "$FPIJAX_CACHE_DIR, else ~/.cache/fpijax/jax-cache)",
    )
    group = p.add_argument_group(
        "several processes (jax.distributed)",
        "give --coordinator, --num-processes and --process-id together, or none: a SLURM "
        "srun or Open MPI mpirun job step with more than one task is then detected; "
        "otherwise one process runs",
    )
    group.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        help="address of process 0, which hosts the coordinator",
    )
    group.add_argument("--num-processes", type=int, metavar="P", help="number of processes")
    group.add_argument(
        "--process-id",
        type=int,
        metavar="I",
        help="this process's index, 0 to P-1 (process 0 writes the results)",
    )
    group.add_argument(
        "--peer-timeout",
        type=float,
        metavar="SECONDS",
        default=None,
        help="how long a silent peer process is waited for before every process stops with "
        "an error, the directory left resumable (default: $FPIJAX_PEER_TIMEOUT, else 60)",
    )
    p.add_argument(
        "--trace-points",
        nargs="+",
        default=[],
        metavar="AXIS=VALUE[,AXIS=VALUE]",
        help="also keep full traces and figures for these grid points (nearest), in "
        "points/ of --out, e.g. --trace-points plant.m2=0.5 plant.m2=2.0",
    )

    p = sub.add_parser(
        "check",
        help="validate a config and its plant; print the grid, and estimate run time and "
        "memory",
        description="Validate a config (and --set overrides) without simulating: print its "
        "cycles, its sweep grid, what the plant doctor checked at the initial state (states, "
        "outputs, relative order and gain, condition number, finite start and first force), "
        "and an estimate of the run time and memory of fpijax run and fpijax sweep from "
        "throughput measured on a 2-core machine.",
    )
    add_config_arguments(p, example="sweeps/m2_kc.yaml")

    keys = sub.add_parser("keys", help="list every config key with its default and unit")
    keys.add_argument(
        "--plant",
        default=None,
        metavar="TYPE",
        help="the plant type whose keys to list (default: two_mass)",
    )

    from fpijax.cli._analysis import register

    register(sub)  # rank, sensitivity, identify, gsa
    return parser


# ---------------------------------------------------------------------------------------
# Shared pieces
# ---------------------------------------------------------------------------------------


def _load(args):
    overrides = parse_set(args.overrides)
    return load_config(args.config, overrides), overrides


def _warn(message: str) -> None:
    print(f"fpijax: warning: {message}", file=sys.stderr, flush=True)


def _swept_keys(config) -> dict[str, str]:
    """Dotted key → the sweep axis that sets it."""
    if config.sweep is None:
        return {}
    from fpijax.batch._grid import parse_grid

    return {k: a.name for a in parse_grid(config).axes for k in a.keys}


def _warn_swept_overrides(config, overrides) -> None:
    swept = _swept_keys(config)
    for key, value in overrides.items():
        if key in swept:
            _warn(
                f"--set {key}={value!r} is not used: {key} is set at every grid point by the "
                f"sweep axis {swept[key]}; change the axis instead, e.g. "
                f"--set 'sweep.{key}={{values: [...]}}'"
            )


def _print_summary(summary: dict, plant) -> None:
    from fpijax.io._results import summary_table

    print(summary_table(summary, plant))


def _size(nbytes: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if nbytes < 1000 or unit == "PB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1000
    return f"{nbytes:.3g} PB"


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "forever"
    if seconds < 0.01:
        return "under 0.01 s"
    for unit, size in (("d", 86400), ("h", 3600), ("min", 60)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.2g} s"


# ---------------------------------------------------------------------------------------
# run
# ---------------------------------------------------------------------------------------


def cmd_run(args) -> int:
    from fpijax.io._results import RUN_FILES, prepare_directory, save_run

    config, _ = _load(args)
    if config.sweep is not None:
        axes = ", ".join(_swept_keys(config)) or "its axes"
        _warn(
            f"run simulates the config's point only: its sweep: section ({axes}) is not "
            "used (fpijax sweep runs the grid)"
        )
    out = args.out or Path("results") / f"{config.name}-run"
    _guard(config, out, args.max_hours, sweep=False)
    prepare_directory(out, args.force, command="run", produces=RUN_FILES)  # before computing
    use_agg()
    print(
        f"run '{config.name}' ({config.plant_type.name}): {config.n_cycles} cycles of "
        f"{config.simulation.dt:g} {config.plant_type.unit('t')}, with its exact-model floor "
        "run; compiling and simulating...",
        flush=True,
    )
    from fpijax.batch._run import run

    result = run(config)
    save_run(result, out, force=True)  # the directory was checked (and cleared) above
    print(
        f"done: {config.n_cycles} cycles in {result.summary['wall_seconds']:.2f} s "
        "(compile included)"
    )
    _print_summary(result.summary, config.plant_type)
    print(f"results written to {out}/ (summary.json, traces.npz, config.yaml, *.png)")
    return 0


# ---------------------------------------------------------------------------------------
# sweep
# ---------------------------------------------------------------------------------------


def _parse_trace_points(items, grid):
    """'plant.m2=0.5,plant.kc=1e4' → {axis name: value} for each item."""
    from fpijax.config._load import parse_yaml

    names = {a.name for a in grid.axes}
    points = []
    for item in items:
        point = {}
        for part in item.split(","):
            key, sep, text = part.partition("=")
            if not sep or key.strip() not in names:
                raise ConfigError(
                    f"--trace-points: got {item[:200]!r}; allowed: AXIS=VALUE pairs joined by "
                    f"commas, with AXIS one of {', '.join(sorted(names))}"
                )
            value = parse_yaml(text)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
            ):
                raise ConfigError(f"--trace-points: {key}: got {text[:100]!r}; allowed: a number")
            point[key.strip()] = float(value)
        points.append(point)
    return points


def cmd_sweep(args) -> int:
    from fpijax.batch._distributed import check_flags
    from fpijax.batch._grid import parse_grid

    config, overrides = _load(args)
    if config.sweep is None:
        raise ConfigError(
            f"{args.config}: no sweep: section, so there is no grid to sweep; add one (see "
            "sweeps/m2.yaml), give one with --set 'sweep.plant.m2={start: 0.5, stop: 2.0, "
            "num: 31}', or use fpijax run"
        )
    grid = parse_grid(config)
    _warn_swept_overrides(config, overrides)
    if args.batch_size is not None and args.batch_size < 1:
        raise ConfigError(f"--batch-size: got {args.batch_size}; allowed: an integer >= 1")
    if args.devices is not None and args.devices < 1:
        raise ConfigError(f"--devices: got {args.devices}; allowed: an integer >= 1")
    if args.rebuild_plan and not args.resume:
        raise ConfigError("--rebuild-plan goes with --resume (it repairs a sweep to resume)")
    if args.resume and args.force:
        raise ConfigError(
            "--resume and --force exclude each other: --resume continues the sweep in --out, "
            "--force starts it over"
        )
    trace_points = _parse_trace_points(args.trace_points, grid)
    flags = (args.coordinator, args.num_processes, args.process_id)
    explicit = check_flags(*flags)
    from fpijax.batch._distributed import resolve_peer_timeout

    resolve_peer_timeout(args.peer_timeout)  # refuse a bad value before anything starts
    out = args.out or Path("results") / config.name
    _guard(
        config,
        out,
        args.max_hours,
        sweep=True,
        trace_points=len(trace_points),
        devices=args.devices,
        processes=args.num_processes or 1,
    )
    from fpijax._errors import DistributedError
    from fpijax.batch._distributed import cluster_environment

    produces = ("summary.npz", "summary.csv", "manifest.json", "chunks")
    produces += ("points",) if trace_points else ()

    def open_store():
        return _open_store(args, config, out, produces)

    store = None
    if not explicit and cluster_environment() is None:
        store = open_store()  # one process: refuse before starting JAX, not after computing
    if args.devices is not None:
        from fpijax.batch._devices import request_cpu_devices

        request_cpu_devices(args.devices)  # before JAX starts
    try:
        return _sweep_processes(args, config, grid, out, store, open_store, trace_points)
    except DistributedError as exc:
        print(f"fpijax: error: {exc}", file=sys.stderr)
        return 1


def _open_store(args, config, out: Path, produces):
    """Take ``out`` (lock, refusals, --force clean-up) and open its chunk store."""
    from fpijax.io._resume import ChunkStore
    from fpijax.io._results import LISTING, adopt_sweep, is_empty, prepare_directory

    prepare_directory(out, args.force, command="sweep", resume=args.resume, produces=produces)
    # The directory is now held by this process and ready: empty, cleared by --force, or
    # the sweep to resume (which ChunkStore checks). fpijax's own lock file is in it, so a
    # fresh store is opened with force=True: there is nothing else left to clear.
    rebuild = args.rebuild_plan or None
    if args.resume and not is_empty(out):
        store = ChunkStore.open(out, config, resume=True, rebuild_plan=rebuild)
        if not (Path(out) / LISTING).exists():
            adopt_sweep(out)  # written by an fpijax without listings: its chunks are fpijax's
        return store
    if args.resume:
        _warn(
            f"--resume: {out}/ holds no interrupted sweep, so there is nothing to resume; "
            "starting the sweep"
        )
    return ChunkStore.open(out, config, force=True)


def _sweep_processes(args, config, grid, out, store, open_store, trace_points) -> int:
    from fpijax.batch import _distributed as distributed

    if store is None:
        if args.coordinator is not None:  # processes started alike, before JAX starts
            distributed.preflight(
                args.coordinator,
                args.num_processes,
                args.process_id,
                distributed.preflight_facts(config),
            )
        distributed.initialize(
            args.coordinator, args.num_processes, args.process_id, peer_timeout=args.peer_timeout
        )
        me = distributed.process_id()
        # Process 0 checks and prepares the result directory; the others learn its verdict.
        opened = {}

        def verdict():
            opened["store"] = open_store()
            return {"complete": opened["store"].complete}

        complete = distributed.share("result directory", verdict)["complete"]
        store = opened.get("store")
    else:
        me, complete = 0, store.complete
    if complete:
        if me == 0:
            store.remove()  # left over if a run stopped between its manifest and clean-up
            print(
                f"sweep '{config.name}' in {out}/ is already complete (same config); "
                "nothing to do (pass --force to run it again)"
            )
        return 0
    if not args.no_cache:
        from fpijax.batch._cache import enable_compile_cache

        enable_compile_cache()
    use_agg()
    from fpijax.batch._compile_options import compile_options
    from fpijax.batch._sweep import DEFAULT_BATCH, sweep

    processes = distributed.process_count()
    shape = " x ".join(str(n) for n in grid.shape)
    if me == 0:
        print(
            f"sweep '{config.name}' ({config.plant_type.name}): {shape} = {grid.size} points "
            f"x {config.n_cycles} cycles, with their exact-model floor runs"
            + (f" on {processes} processes" if processes > 1 else "")
            + f", into {out}/; compiling"
            + "".join(f" with {k}={v}" for k, v in compile_options().items())
            + "...",
            flush=True,
        )
        if store.resuming:
            planned = store.plan["batch_size"]
            print(
                f"resuming {out}/: {store.found()} finished chunk file(s) found"
                + (
                    f"; its chunks of {planned} points are kept (--batch-size "
                    f"{args.batch_size} does not change them)"
                    if args.batch_size not in (None, planned)
                    else ""
                ),
                flush=True,
            )
    result = sweep(
        config,
        batch_size=args.batch_size or DEFAULT_BATCH,
        progress=True,
        devices=args.devices,
        store=store,
    )
    m = result.manifest
    if me != 0:
        mine = m["processes"][0]
        print(
            f"process {me} of {processes}: computed its share of {mine['chunks']} chunk(s) "
            f"(compile {mine['compile_seconds']:.1f} s, run {mine['run_seconds']:.1f} s); "
            f"process 0 writes {out}/"
        )
        return 0
    from fpijax.io._results import save_sweep, summary_unit

    print(f"writing {out}/ (summary, manifest, maps)...", flush=True)
    save_sweep(result, out, force=True, keep=("chunks",))  # chunks go only once merged
    store.remove()
    speed = m["cycles_per_second"]
    cache = m["compile_cache"]
    print(
        f"done in {m['wall_seconds']:.1f} s (compile {m['compile_seconds']:.1f} s"
        + (", from the compile cache" if cache["hit"] else "")
        + f", run {m['run_seconds']:.1f} s"
        + (f", {speed:.3g} cycles/s" if speed else "")
        + f"); {m['diverged_points']} of {grid.size} points diverged"
    )
    if m["resumed_chunks"]:
        print(f"resumed {m['resumed_chunks']} of {m['chunks']} chunks from the interrupted run")
    _print_sweep_table(result, summary_unit)
    for point in trace_points:
        _write_trace_point(result, point, out)
    print(f"results written to {out}/ (summary.npz, summary.csv, manifest.json, map*.png)")
    return 0


def _print_sweep_table(result, summary_unit) -> None:
    """The floor and the range over the grid of each real summary, with units."""
    import numpy as np

    plant = result.config.plant_type
    names = [k for k, v in result.summary.items() if np.asarray(v).dtype.kind == "f"]
    rows = []
    for k in names:
        v = np.asarray(result.summary[k], dtype=float)
        finite = v[np.isfinite(v)]
        lo = f"{finite.min():.4e}" if finite.size else "-"
        hi = f"{finite.max():.4e}" if finite.size else "-"
        floor = result.floor.get(k)
        floor = f"{floor:.4e}" if isinstance(floor, float) and math.isfinite(floor) else "-"
        rows.append((k, floor, lo, hi, summary_unit(k, plant)))
    head = ("summary", "floor", "grid min", "grid max", "unit")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(5)]

    def line(r):
        cells = (
            f"{c:<{w}}" if i in (0, 4) else f"{c:>{w}}" for i, (c, w) in enumerate(zip(r, widths))
        )
        return "  " + "  ".join(cells)

    print(line(head).rstrip())
    for r in rows:
        print(line(r).rstrip())
    counts = {
        k: int(np.sum(np.asarray(result.summary[k]) != 0))
        for k in ("overflow", "overflow_q", "diverged", "floor_diverged", "start_failed")
        if k in result.summary
    }
    if counts:
        print(
            "  points with "
            + ", ".join(
                f"{CLIP_WORDS.get(k, k)}: {n}"
                for k, n in counts.items()
            )
        )


def _write_trace_point(result, point, out: Path) -> None:
    from fpijax.batch._run import run

    index = {
        a.name: int(abs(a.values - point[a.name]).argmin()) for a in result.axes if a.name in point
    }
    updates = {}
    label = []
    for axis in result.axes:
        if axis.name in index:
            i = index[axis.name]
            updates.update({k: float(axis.key_values[k][i]) for k in axis.keys})
            label.append(f"{axis.name}={axis.values[i]:.6g}")
    print(f"  computing traces at {', '.join(label)}...", flush=True)
    run_result = run(result.config, **updates)
    where = out / "points" / ",".join(label)
    run_result.save(where, force=True)
    print(f"  traces at {', '.join(label)}: {where}/")


# ---------------------------------------------------------------------------------------
# check
# ---------------------------------------------------------------------------------------


def _max_hours(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--max-hours",
        type=float,
        default=DEFAULT_MAX_HOURS,
        metavar="H",
        help="refuse, before computing, work estimated to take longer than H hours "
        f"(default {DEFAULT_MAX_HOURS:g}; the estimate is fpijax check's)",
    )


DEFAULT_MAX_HOURS = 24.0


def _rates(config, devices: int | None = None, processes: int = 1) -> tuple[float, float, bool]:
    """(sweep, run) cycles per second for ``config``'s plant, and whether measured. The
    sweep's scales with the devices (measured with 2) and processes."""
    import os

    name = config.plant_type.name
    measured = name in SWEEP_CYCLES_PER_SECOND
    sweep = SWEEP_CYCLES_PER_SECOND.get(name, min(SWEEP_CYCLES_PER_SECOND.values()))
    run = RUN_CYCLES_PER_SECOND.get(name, min(RUN_CYCLES_PER_SECOND.values()))
    devices = devices or os.cpu_count() or 2
    return sweep * max(devices, 1) / 2 * max(processes, 1), run, measured


def estimate(config, devices: int | None = None, processes: int = 1) -> dict:
    """What ``run`` and ``sweep`` of ``config`` will take, estimated without computing:
    points, cycles, seconds (compilation not included), bytes of memory and of disk
    (:func:`fpijax.config.estimate_memory` and ``estimate_disk``)."""
    from fpijax.config._resources import estimate_disk, estimate_memory

    sweep_rate, run_rate, measured = _rates(config, devices, processes)
    cycles = config.n_cycles
    out = {
        "cycles": cycles,
        "measured": measured,
        "sweep_rate": sweep_rate,
        "run_rate": run_rate,
        "run_seconds": 2 * cycles / run_rate,  # the run and its floor run
        "run_memory_bytes": estimate_memory(config, 2, traces=True),
        "run_disk_bytes": estimate_disk(config, 1, traces=True),
    }
    if config.sweep is not None:
        from fpijax.batch._grid import parse_grid

        grid = parse_grid(config)
        plant_only = all(k.startswith("plant.") for a in grid.axes for k in a.keys)
        floors = 1 if plant_only else grid.size  # at most one floor run per grid point
        points = grid.size + floors
        out.update(
            {
                "points": points,
                "grid_points": grid.size,
                "sweep_seconds": points * cycles / sweep_rate,
                "sweep_memory_bytes": estimate_memory(config, points, traces=False),
                "sweep_disk_bytes": estimate_disk(config, points, traces=False),
            }
        )
    return out


def _guard(
    config, out, max_hours, sweep: bool, trace_points: int = 0, devices=None, processes: int = 1
) -> None:
    """The resource guard, before computing: memory and disk
    (:func:`fpijax.config.check_resources`) and the estimated time against --max-hours."""
    from fpijax.config._resources import check_resources
    from fpijax.io._results import check_target

    if out is not None:
        check_target(out)  # a file in the way says so, not "no free space"
    if not (max_hours > 0):  # also NaN
        raise ConfigError(f"--max-hours: got {max_hours!r}; allowed: a number of hours > 0")
    e = estimate(config, devices, processes)
    if sweep:
        check_resources(
            config,
            e["points"],
            traces=False,
            out=out,
            hint="fewer grid points, a shorter simulation.t_end or a larger simulation.dt",
        )
        if trace_points:
            check_resources(
                config,
                2,
                traces=True,
                out=out,
                hint="fewer --trace-points, or a shorter simulation.t_end",
            )
        seconds, what = e["sweep_seconds"], f"{e['points']} points x {e['cycles']} cycles"
        rate = e["sweep_rate"]
        fix = (
            "fewer grid points, a shorter simulation.t_end, more --devices, or a cluster "
            "(--num-processes)"
        )
    else:
        check_resources(config, 2, traces=True, out=out)
        seconds, what = e["run_seconds"], f"2 x {e['cycles']} cycles (the run and its floor)"
        rate = e["run_rate"]
        fix = "a shorter simulation.t_end or a larger simulation.dt"
    if seconds > max_hours * 3600:
        raise ConfigError(
            f"resources: {what} take about {_duration(seconds)} at the {rate:.2g} cycles/s "
            f"measured on a 2-core machine, more than --max-hours {max_hours:g}; use {fix}, "
            "or pass a larger --max-hours if this machine is faster"
        )


def cmd_check(args) -> int:
    config, overrides = _load(args)
    t = config.plant_type.unit("t")
    print(
        f"config '{config.name}' ({config.plant_type.name}) is valid: {config.n_cycles} "
        f"cycles of {config.simulation.dt:g} {t} (t_end {config.simulation.t_end:g} {t})"
    )
    if config.sweep is not None:
        from fpijax.batch._grid import parse_grid

        grid = parse_grid(config)
        print(f"sweep grid: {' x '.join(str(n) for n in grid.shape)} = {grid.size} points")
        for axis in grid.axes:
            unit = config.unit(axis.keys[0]) if hasattr(config, "unit") else ""
            unit = f" {unit}" if unit else ""
            tied = f" (tied: {', '.join(axis.keys)})" if len(axis.keys) > 1 else ""
            print(
                f"  {axis.name}: {axis.values.size} values from {axis.values[0]:g} "
                f"to {axis.values[-1]:g}{unit}{tied}"
            )
        _warn_swept_overrides(config, overrides)
    _print_doctor(config)
    e = estimate(config)
    from fpijax.config._resources import available_memory

    basis = (
        f"from throughput measured for {config.plant_type.name} on a 2-core machine"
        if e["measured"]
        else f"assuming the slowest shipped plant's throughput ({config.plant_type.name} was "
        "not measured)"
    )
    print(f"estimates ({basis}; compiling adds {COMPILE_SECONDS[0]}-{COMPILE_SECONDS[1]} s):")
    print(
        f"  fpijax run:   about {_duration(e['run_seconds'])} ({e['run_rate']:.2g} cycles/s), "
        f"memory about {_size(e['run_memory_bytes'])} (traces), "
        f"{_size(e['run_disk_bytes'])} on disk"
    )
    if "points" in e:
        print(
            f"  fpijax sweep: {e['grid_points']} points + up to {e['points'] - e['grid_points']} "
            f"floor run(s) x {e['cycles']} cycles: about {_duration(e['sweep_seconds'])} "
            f"({e['sweep_rate']:.2g} cycles/s), memory about "
            f"{_size(e['sweep_memory_bytes'])}, {_size(e['sweep_disk_bytes'])} on disk "
            "(summaries only: memory does not grow with the cycles)"
        )
    free = available_memory()
    if free is not None:
        print(f"  memory available now: {_size(free)}")
    for command, is_sweep in (("run", False), ("sweep", True))[: 2 if "points" in e else 1]:
        try:
            _guard(config, None, DEFAULT_MAX_HOURS, sweep=is_sweep)
        except ConfigError as exc:
            _warn(f"fpijax {command} would refuse this config: {exc}")
    return 0


def _print_doctor(config) -> None:
    """The plant doctor's checks at the config's point, one line each (a failure raises)."""
    from fpijax._doctor import diagnose

    # A sweep marks its points that cannot start; a run at this point would be refused.
    diagnosis = diagnose(config, exact="report" if config.sweep is not None else "raise")
    for line in diagnosis.lines():
        print(line)
    if not diagnosis.exact_can_start:
        _warn(
            f"fpijax run would refuse this config: plant {config.plant_type.name!r} cannot "
            "start at its plant.* values (initial state or first force not finite); sweep "
            "points where it cannot start are marked start_failed"
        )


def cmd_keys(args) -> int:
    from fpijax.config._keys_table import describe_keys

    print(describe_keys(args.plant))
    return 0


COMMANDS = {"run": cmd_run, "sweep": cmd_sweep, "check": cmd_check, "keys": cmd_keys}


CLIP_WORDS = {"overflow": "overflow (clipped cycles)", "overflow_q": "sigma_q clipped at D_q"}


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    text = str(message).replace("\n", " ")
    print(f"fpijax: warning: {text}", file=sys.stderr, flush=True)


class _Terminated(BaseException):
    """SIGTERM, raised where Python next runs, so that the directory is released cleanly."""


def _terminate(signum, frame):
    import gc

    # An exception raised inside a gc callback or a __del__ (JAX runs one at every
    # collection) is printed and dropped: deliver the signal again a moment later instead.
    callbacks = {getattr(cb, "__code__", None) for cb in gc.callbacks}
    if frame is not None and (frame.f_code in callbacks or frame.f_code.co_name == "__del__"):
        import os
        import threading

        threading.Timer(0.05, os.kill, (os.getpid(), signum)).start()
        return
    raise KeyboardInterrupt() if signum == signal.SIGINT else _Terminated()


# What the commands that compute need checked before they start (issue 19).
_COMPUTING = frozenset({"run", "sweep", "rank", "sensitivity", "identify", "gsa"})
_OS_REASONS = {errno.EROFS: "read-only file system", errno.ENOSPC: "no space left on device"}


def _check_arguments(args) -> None:
    """The checks every command shares, before its handler runs: the config is a regular
    file (a FIFO or device is refused unopened), --devices is a count this machine can
    have, and XLA accepts XLA_FLAGS (XLA would otherwise end the process later, lock held)."""
    from fpijax.config import _arguments as checks

    if isinstance(getattr(args, "config", None), str):
        checks.config_path(args.config)
    if getattr(args, "devices", None) is not None:
        checks.devices(args.devices, "--devices")
    if args.command in _COMPUTING:
        checks.check_xla_flags()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from fpijax.io._results import ResultsError, release_all, set_default_command

    set_default_command(args.command)
    code = 1
    resume_hint = " (continue it with --resume)" if args.command == "sweep" else ""
    previous = {}
    for signum, default in (
        (signal.SIGTERM, signal.SIG_DFL),
        (signal.SIGINT, signal.default_int_handler),
    ):
        if signal.getsignal(signum) is default:
            try:
                previous[signum] = signal.signal(signum, _terminate)
            except ValueError:  # not the main thread: leave signals alone
                pass
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        try:
            _check_arguments(args)  # issue 19: before anything is read, locked or computed
            handler = getattr(args, "handler", None) or COMMANDS[args.command]
            code = handler(args)
        except (ConfigError, ResultsError) as exc:
            print(f"fpijax: error: {exc}", file=sys.stderr)
            code = 2
        except (KeyboardInterrupt, _Terminated) as exc:
            what = "interrupted" if isinstance(exc, KeyboardInterrupt) else "terminated (SIGTERM)"
            print(
                f"fpijax: {what}; the files written are complete, none half-written" + resume_hint,
                file=sys.stderr,
            )
            code = 130 if isinstance(exc, KeyboardInterrupt) else 143
        except OSError as exc:  # a disk that fills up or goes away while writing
            reason = _OS_REASONS.get(exc.errno) or exc.strerror or str(exc)
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"fpijax: error: {where}{reason}", file=sys.stderr)
            code = 2
        finally:
            release_all(complete=code == 0)
            for signum, handler in previous.items():
                signal.signal(signum, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
