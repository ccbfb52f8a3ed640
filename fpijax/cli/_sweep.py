"""``fpijax sweep``: every point of the config's grid in vmapped chunks, resumable, on one
process or several (jax.distributed), then the table of each summary's range over the grid
and the optional traces at chosen points."""

from __future__ import annotations

import math
from pathlib import Path

from fpijax._errors import ConfigError
from fpijax.cli._args import load_arguments, use_agg, warn_swept_overrides
from fpijax.cli._guard import guard_resources
from fpijax.cli._messages import error, warn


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
    """``fpijax sweep``: refuse what cannot run before anything starts (no sweep: section,
    bad flags, too much work, a directory that is not ours), then sweep, write and report.
    Returns the exit code (1 when the processes of a multi-process sweep fail)."""
    from fpijax.batch._distributed import check_flags
    from fpijax.batch._grid import parse_grid

    config, overrides = load_arguments(args)
    if config.sweep is None:
        raise ConfigError(
            f"{args.config}: no sweep: section, so there is no grid to sweep; add one (see "
            "sweeps/m2.yaml), give one with --set 'sweep.plant.m2={start: 0.5, stop: 2.0, "
            "num: 31}', or use fpijax run"
        )
    grid = parse_grid(config)
    warn_swept_overrides(config, overrides)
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
    guard_resources(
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
        error(str(exc))
        return 1


def _open_store(args, config, out: Path, produces):
    """Take ``out`` (lock, refusals, --force clean-up) and open its chunk store."""
    from fpijax.io._directories import adopt_sweep, is_empty, prepare_directory
    from fpijax.io._listing import LISTING
    from fpijax.io._resume import ChunkStore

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
        warn(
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
    from fpijax.io._results import save_sweep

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
    print(result.table())  # the floor and the range over the grid of each summary, with units
    for point in trace_points:
        _write_trace_point(result, point, out)
    print(f"results written to {out}/ (summary.npz, summary.csv, manifest.json, map*.png)")
    return 0



def _write_trace_point(result, point, out: Path) -> None:
    """Run the grid point nearest ``point`` with traces, into points/<axis=value,...>/."""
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

