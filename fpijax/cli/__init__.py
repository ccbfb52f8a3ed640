"""The ``fpijax`` command: parse, load the config, call the library, write, report.

JAX is imported only inside the commands that compute, so ``fpijax --help`` and
``fpijax check`` answer at once.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fpijax.cli._args import add_config_arguments, use_agg
from fpijax.io._config import ConfigError, load_config, parse_set


def _common(p: argparse.ArgumentParser, out: bool = True) -> None:
    add_config_arguments(p)
    if out:
        p.add_argument("--out", type=Path, help="result directory (default: results/<name>/)")
        p.add_argument("--force", action="store_true", help="overwrite an existing result")


def build_parser() -> argparse.ArgumentParser:
    from fpijax import __version__

    parser = argparse.ArgumentParser(
        prog="fpijax",
        description="Parameter-estimation-error significance metrics for FPI adaptive control.",
    )
    parser.add_argument("--version", action="version", version=f"fpijax {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="simulate one closed loop; write summary, traces, figures")
    _common(p)

    p = sub.add_parser("sweep", help="run the config's sweep grid; write summary maps")
    _common(p)
    p.add_argument(
        "--batch-size", type=int, default=None, help="grid points per vmapped chunk (default 4096)"
    )
    p.add_argument(
        "--devices",
        type=int,
        default=None,
        help="devices to shard each chunk over (default: all; on CPU one per core); "
        "per process under --num-processes",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted sweep in --out (same config and --set "
        "overrides): keep its finished chunks, compute the rest",
    )
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use JAX's persistent compile cache (default: "
        "$FPIJAX_CACHE_DIR, else ~/.cache/fpijax/jax-cache)",
    )
    group = p.add_argument_group(
        "several processes (jax.distributed)",
        "give all three, or none: a SLURM srun or Open MPI mpirun job step with more "
        "than one task is then detected; otherwise one process runs",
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
    p.add_argument(
        "--trace-points",
        nargs="+",
        default=[],
        metavar="AXIS=VALUE[,AXIS=VALUE]",
        help="also keep full traces and figures for these grid points (nearest), "
        "e.g. --trace-points plant.m2=0.5 plant.m2=2.0",
    )

    p = sub.add_parser("check", help="validate a config and print the resolved grid size")
    _common(p, out=False)

    keys = sub.add_parser("keys", help="list every config key with its default and unit")
    keys.add_argument("--plant", default=None, metavar="TYPE",
                      help="the plant type whose keys to list (default: two_mass)")

    from fpijax.cli._analysis import register

    register(sub)  # sensitivity, identify, gsa
    return parser


def _print_summary(summary: dict) -> None:
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        if isinstance(value, float):
            text = f"{value:.6e}"
        else:
            text = str(value)
        print(f"  {key:<{width}}  {text}")


def cmd_run(args) -> int:
    from fpijax._run import run

    config = load_config(args.config, parse_set(args.overrides))
    out = args.out or Path("results") / config.name
    from fpijax.io._results import ResultsError

    if (out / "manifest.json").exists() and not args.force:
        raise ResultsError(
            f"{out} holds a sweep result; choose another --out or pass --force to overwrite"
        )
    use_agg()
    result = run(config)
    result.save(out, force=args.force)
    print(
        f"run '{config.name}': {config.n_cycles} cycles in {result.summary['wall_seconds']:.2f} s"
    )
    _print_summary(result.summary)
    print(f"results written to {out}/ (summary.json, traces.npz, config.yaml, *.png)")
    return 0


def _parse_trace_points(items, grid):
    """'plant.m2=0.5,plant.kc=1e4' → {axis name: value} for each item."""
    from fpijax.io._config import parse_yaml

    names = {a.name for a in grid.axes}
    points = []
    for item in items:
        point = {}
        for part in item.split(","):
            key, sep, text = part.partition("=")
            if not sep or key.strip() not in names:
                raise ConfigError(
                    f"--trace-points: got {item!r}; allowed: AXIS=VALUE pairs joined by commas, "
                    f"with AXIS one of {', '.join(sorted(names))}"
                )
            value = parse_yaml(text)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"--trace-points: {key}: got {text!r}; allowed: a number")
            point[key.strip()] = float(value)
        points.append(point)
    return points


def cmd_sweep(args) -> int:
    from fpijax.batch._distributed import check_flags
    from fpijax.batch._grid import parse_grid

    config = load_config(args.config, parse_set(args.overrides))
    grid = parse_grid(config)
    if args.batch_size is not None and args.batch_size < 1:
        raise ConfigError(f"--batch-size: got {args.batch_size}; allowed: an integer >= 1")
    if args.devices is not None and args.devices < 1:
        raise ConfigError(f"--devices: got {args.devices}; allowed: an integer >= 1")
    trace_points = _parse_trace_points(args.trace_points, grid)
    flags = (args.coordinator, args.num_processes, args.process_id)
    explicit = check_flags(*flags)
    out = args.out or Path("results") / config.name
    from fpijax.batch._distributed import DistributedError, cluster_environment
    from fpijax.batch._resume import ChunkStore

    def open_store():
        return ChunkStore.open(out, config, resume=args.resume, force=args.force)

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


def _sweep_processes(args, config, grid, out, store, open_store, trace_points) -> int:
    from fpijax.batch import _distributed as distributed

    if store is None:
        distributed.initialize(args.coordinator, args.num_processes, args.process_id)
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
    from fpijax.batch._sweep import DEFAULT_BATCH, sweep

    processes = distributed.process_count()
    shape = " x ".join(str(n) for n in grid.shape)
    if me == 0:
        print(
            f"sweep '{config.name}': {shape} = {grid.size} points x {config.n_cycles} cycles"
            + (f" on {processes} processes" if processes > 1 else "")
        )
        if store.resuming:
            planned = store.plan["batch_size"]
            print(
                f"resuming {out}/: {store.found()} finished chunk file(s) found"
                + (
                    f"; its chunks have {planned} points, --batch-size {args.batch_size} "
                    "is not used"
                    if args.batch_size not in (None, planned)
                    else ""
                )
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
    floor = result.floor
    print(
        f"exact-model floor: sigma_d_max {floor['sigma_d_max']:.3e} rad, "
        f"sigma_q_max {floor['sigma_q_max']:.3e} rad"
    )
    for point in trace_points:
        _write_trace_point(result, point, out)
    print(f"results written to {out}/ (summary.npz, summary.csv, manifest.json, map*.png)")
    return 0


def _write_trace_point(result, point, out: Path) -> None:
    from fpijax._run import run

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
    run_result = run(result.config, **updates)
    where = out / "points" / ",".join(label)
    run_result.save(where, force=True)
    print(f"  traces at {', '.join(label)}: {where}/")


def cmd_check(args) -> int:
    config = load_config(args.config, parse_set(args.overrides))
    print(f"config '{config.name}' is valid: {config.n_cycles} cycles of {config.simulation.dt} s")
    if config.sweep is not None:
        from fpijax.batch._grid import parse_grid

        grid = parse_grid(config)
        print(f"sweep grid: {' x '.join(str(n) for n in grid.shape)} = {grid.size} points")
        for axis in grid.axes:
            print(
                f"  {axis.name}: {axis.values.size} values from {axis.values[0]:g} "
                f"to {axis.values[-1]:g}"
            )
    return 0


def cmd_keys(args) -> int:
    from fpijax.io._config import describe_keys

    print(describe_keys(args.plant))
    return 0


COMMANDS = {"run": cmd_run, "sweep": cmd_sweep, "check": cmd_check, "keys": cmd_keys}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from fpijax.io._results import ResultsError

    try:
        handler = getattr(args, "handler", None) or COMMANDS[args.command]
        return handler(args)
    except (ConfigError, ResultsError) as exc:
        print(f"fpijax: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "fpijax: interrupted; finished files are complete, nothing half-written "
            "(a sweep continues with --resume)",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
