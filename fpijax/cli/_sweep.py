"""``fpijax sweep``: every point of the config's grid in vmapped chunks, resumable, in this
process or on a Dask cluster (:mod:`fpijax.io._sweep_job` does the work), then the table of
each summary's range over the grid and the optional traces at chosen points."""

from __future__ import annotations

import math
from pathlib import Path

from fpijax._errors import ConfigError
from fpijax.cli._args import load_arguments, use_agg, warn_swept_overrides
from fpijax.cli._guard import guard_resources
from fpijax.cli._messages import error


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
    """``fpijax sweep``: parse, call the library's sweep into a directory, print.

    Everything that cannot run is refused before anything starts (no sweep: section, bad
    flags, too much work, a directory that is not ours). Returns the exit code (1 when a
    Dask cluster cannot go on: the directory stays resumable)."""
    from fpijax._errors import DistributedError
    from fpijax.batch._grid import parse_grid
    from fpijax.batch._sweep import DEFAULT_BATCH
    from fpijax.io._sweep_job import SweepJob

    config, overrides = load_arguments(args)  # the one load of the config
    if config.sweep is None:
        raise ConfigError(
            f"{args.config}: no sweep: section, so there is no grid to sweep; add one (see "
            "sweeps/m2.yaml), give one with --set 'sweep.plant.m2={start: 0.5, stop: 2.0, "
            "num: 31}', or use fpijax run"
        )
    grid = parse_grid(config)  # the one parse of the grid (the store and sweep share it)
    warn_swept_overrides(config, overrides)
    _check_flags(args)
    trace_points = _parse_trace_points(args.trace_points, grid)
    out = args.out or Path("results") / config.name
    guard_resources(
        config,
        out,
        args.max_hours,
        sweep=True,
        trace_points=len(trace_points),
        devices=args.devices,
        processes=args.workers or 1,
        grid=grid,
    )
    cluster = args.scheduler is not None or args.workers is not None
    if args.devices is not None and not cluster:
        from fpijax.batch._devices import request_cpu_devices

        request_cpu_devices(args.devices)  # before JAX starts
    job = SweepJob.claim(config, grid, out, resume=args.resume, force=args.force,
                         rebuild_plan=args.rebuild_plan, trace_points=bool(trace_points))
    if job.complete:
        job.store.remove()  # left over if a run stopped between its manifest and clean-up
        print(
            f"sweep '{config.name}' in {out}/ is already complete (same config); "
            "nothing to do (pass --force to run it again)"
        )
        return 0
    if not args.no_cache:
        from fpijax.batch._cache import enable_compile_cache

        enable_compile_cache()
    use_agg()
    _print_start(args, job)
    try:
        result = job.run(batch_size=args.batch_size or DEFAULT_BATCH, progress=True,
                         devices=args.devices, scheduler=args.scheduler,
                         workers=args.workers, retries=args.retries)
    except DistributedError as exc:
        error(f"{exc} ({out}/ is left resumable: --resume continues it)")
        return 1
    print(f"writing {out}/ (summary, manifest, maps)...", flush=True)
    job.write(result)
    _print_done(result, grid)
    for point in trace_points:
        label = ", ".join(f"{k}={v:.6g}" for k, v in point.items())
        print(f"  computing traces near {label}...", flush=True)
        label, where = job.trace(result, point)
        print(f"  traces at {label}: {where}/")
    print(f"results written to {out}/ (summary.npz, summary.csv, manifest.json, map*.png)")
    return 0


def _check_flags(args) -> None:
    """The sweep's own flags, refused before anything is read or locked."""
    if args.batch_size is not None and args.batch_size < 1:
        raise ConfigError(f"--batch-size: got {args.batch_size}; allowed: an integer >= 1")
    if args.devices is not None and args.devices < 1:
        raise ConfigError(f"--devices: got {args.devices}; allowed: an integer >= 1")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: got {args.workers}; allowed: an integer >= 1")
    if args.retries < 0:
        raise ConfigError(f"--retries: got {args.retries}; allowed: an integer >= 0")
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError(
            "--scheduler and --workers exclude each other: --scheduler sends the chunks to "
            "a running Dask cluster, --workers starts one on this machine"
        )
    if args.scheduler is not None and "://" not in args.scheduler:
        raise ConfigError(
            f"--scheduler: got {args.scheduler[:100]!r}; allowed: a Dask scheduler address "
            "such as tcp://HOST:8786"
        )


def _print_start(args, job) -> None:
    from fpijax.batch._compile_options import compile_options

    config, grid, out, store = job.config, job.grid, job.out, job.store
    shape = " x ".join(str(n) for n in grid.shape)
    where = (f" on the Dask cluster at {args.scheduler}" if args.scheduler
             else f" on a local Dask cluster of {args.workers} worker(s)" if args.workers
             else "")
    print(
        f"sweep '{config.name}' ({config.plant_type.name}): {shape} = {grid.size} points "
        f"x {config.n_cycles} cycles, with their exact-model floor runs{where}, "
        f"into {out}/; compiling"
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


def _print_done(result, grid) -> None:
    m = result.manifest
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
    print(result.table())  # the floor and the range over the grid of each summary, with units
