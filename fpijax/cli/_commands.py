"""The ``fpijax`` commands ``run``, ``check`` and ``keys`` (``sweep`` in :mod:`._sweep`), and
the table :data:`COMMANDS` that :func:`fpijax.cli.main` dispatches on. Each handler takes
the parsed arguments and returns the exit code; ConfigError and ResultsError propagate to
``main``, which prints them and exits 2."""

from __future__ import annotations

from pathlib import Path

from fpijax._errors import ConfigError
from fpijax.cli._args import (
    DEFAULT_MAX_HOURS,
    load_arguments,
    sweep_grid,
    swept_keys,
    use_agg,
    warn_swept_overrides,
)
from fpijax.cli._guard import guard_resources
from fpijax.cli._messages import warn
from fpijax.cli._sweep import cmd_sweep
from fpijax.config._resources import size_text


def cmd_run(args) -> int:
    """``fpijax run``: the config's point and its exact-model floor run, written to --out."""
    from fpijax._run_result import summary_table
    from fpijax.io._directories import RUN_FILES, prepare_directory
    from fpijax.io._results import save_run

    config, _ = load_arguments(args)
    if config.sweep is not None:
        axes = ", ".join(swept_keys(config)) or "its axes"
        warn(
            f"run simulates the config's point only: its sweep: section ({axes}) is not "
            "used (fpijax sweep runs the grid)"
        )
    out = args.out or Path("results") / f"{config.name}-run"
    guard_resources(config, out, args.max_hours, sweep=False)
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
    result.layout = getattr(args, "layout", "separate")  # paper: the figures add paper.png
    save_run(result, out, force=True)  # the directory was checked (and cleared) above
    print(
        f"done: {config.n_cycles} cycles in {result.summary['wall_seconds']:.2f} s "
        "(compile included)"
    )
    print(summary_table(result.summary, config.plant_type))
    print(f"results written to {out}/ (summary.json, traces.npz, config.yaml, *.png)")
    return 0


def cmd_check(args) -> int:
    """``fpijax check``: validate without simulating; print the grid, the plant doctor's
    checks and the cost estimates, and warn of what run or sweep would refuse."""
    from fpijax.config._cost import COMPILE_SECONDS, duration_text, estimate_cost
    from fpijax.config._resources import available_memory

    config, overrides = load_arguments(args)
    t = config.plant_type.unit("t")
    print(
        f"config '{config.name}' ({config.plant_type.name}) is valid: {config.n_cycles} "
        f"cycles of {config.simulation.dt:g} {t} (t_end {config.simulation.t_end:g} {t})"
    )
    grid = sweep_grid(config)
    if grid is not None:
        print(f"sweep grid: {' x '.join(str(n) for n in grid.shape)} = {grid.size} points")
        for axis in grid.axes:
            unit = config.unit(axis.keys[0]) if hasattr(config, "unit") else ""
            unit = f" {unit}" if unit else ""
            tied = f" (tied: {', '.join(axis.keys)})" if len(axis.keys) > 1 else ""
            print(
                f"  {axis.name}: {axis.values.size} values from {axis.values[0]:g} "
                f"to {axis.values[-1]:g}{unit}{tied}"
            )
        warn_swept_overrides(config, overrides)
    _print_doctor(config)
    e = estimate_cost(config, grid)
    basis = (
        f"from throughput measured for {config.plant_type.name} on a 2-core machine"
        if e["measured"]
        else f"assuming the slowest shipped plant's throughput ({config.plant_type.name} was "
        "not measured)"
    )
    print(f"estimates ({basis}; compiling adds {COMPILE_SECONDS[0]}-{COMPILE_SECONDS[1]} s):")
    print(
        f"  fpijax run:   about {duration_text(e['run_seconds'])} ({e['run_rate']:.2g} "
        f"cycles/s), memory about {size_text(e['run_memory_bytes'])} (traces), "
        f"{size_text(e['run_disk_bytes'])} on disk"
    )
    if "points" in e:
        print(
            f"  fpijax sweep: {e['grid_points']} points + up to {e['points'] - e['grid_points']} "
            f"floor run(s) x {e['cycles']} cycles: about {duration_text(e['sweep_seconds'])} "
            f"({e['sweep_rate']:.2g} cycles/s), memory about "
            f"{size_text(e['sweep_memory_bytes'])}, {size_text(e['sweep_disk_bytes'])} on disk "
            "(summaries only: memory does not grow with the cycles)"
        )
    free = available_memory()
    if free is not None:
        print(f"  memory available now: {size_text(free)}")
    for command, is_sweep in (("run", False), ("sweep", True))[: 2 if "points" in e else 1]:
        try:
            guard_resources(config, None, DEFAULT_MAX_HOURS, sweep=is_sweep)
        except ConfigError as exc:
            warn(f"fpijax {command} would refuse this config: {exc}")
    return 0


def _print_doctor(config) -> None:
    """The plant doctor's checks at the config's point, one line each (a failure raises)."""
    from fpijax._doctor import diagnose

    # A sweep marks its points that cannot start; a run at this point would be refused.
    diagnosis = diagnose(config, exact="report" if config.sweep is not None else "raise")
    for line in diagnosis.lines():
        print(line)
    if not diagnosis.exact_can_start:
        warn(
            f"fpijax run would refuse this config: plant {config.plant_type.name!r} cannot "
            "start at its plant.* values (initial state or first force not finite); sweep "
            "points where it cannot start are marked start_failed"
        )


def cmd_keys(args) -> int:
    """``fpijax keys``: every config key of a plant type, with its default and unit."""
    from fpijax.config._keys_table import describe_keys

    print(describe_keys(args.plant))
    return 0


def _vary(text: str | None) -> dict:
    """``--vary KEY=V1,V2`` as {key: [values]} (YAML scalars), refused without '=' or values."""
    if text is None:
        return {}
    from fpijax._yaml import loads

    key, sep, values = text.partition("=")
    parts = [v.strip() for v in values.split(",") if v.strip()]
    if not sep or not key.strip() or len(parts) < 1:
        raise ConfigError(
            f"--vary: got {text!r}; allowed: KEY=V1,V2 (e.g. controller.adaptive=true,false)"
        )
    return {key.strip(): [loads(v) for v in parts]}


def cmd_compare(args) -> int:
    """``fpijax compare``: several results in one figure with shared axes, written as PNG."""
    from fpijax.config._load import load_config, parse_set
    from fpijax.io._figures import write_figure
    from fpijax.plots._compare import compare_figure, expand, resolve

    overrides = parse_set(args.overrides)
    vary = _vary(args.vary)
    pairs = expand(args.inputs, vary)
    if len(pairs) < 2:
        raise ConfigError(
            f"compare: got {len(pairs)} input(s); allowed: two or more (or one config with "
            "--vary KEY=V1,V2)"
        )
    for item, extra in pairs:  # every config is checked before the first one runs
        if not Path(item).is_dir():
            config = load_config(item, {**overrides, **extra})
            guard_resources(config, None, args.max_hours,
                            sweep=config.sweep is not None and not vary)
    use_agg()
    print(f"compare: {len(pairs)} inputs; running the configs among them...", flush=True)
    results = [resolve(item, {**overrides, **extra}, runs=bool(vary)) for item, extra in pairs]
    try:
        fig = compare_figure(results, args.labels)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    stems = "-".join(Path(str(item)).stem for item, _ in pairs[:4])
    out = args.out or Path("results") / f"compare-{stems}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_figure(out, fig)
    legend = fig.legends[0] if fig.legends else None
    names = [t.get_text() for t in legend.get_texts()] if legend else []
    print(f"figure written to {out} ({', '.join(names)})")
    return 0


COMMANDS = {"run": cmd_run, "sweep": cmd_sweep, "check": cmd_check, "keys": cmd_keys,
            "compare": cmd_compare}
