"""Arguments and settings shared by every ``fpijax`` subcommand, and what they load (no JAX
import)."""

from __future__ import annotations

import argparse
from pathlib import Path

from fpijax.cli._messages import warn
from fpijax.config._load import load_config, parse_set

#: hours of estimated work beyond which run and sweep refuse to start (``--max-hours``)
DEFAULT_MAX_HOURS = 24.0


def add_plugin_argument(p: argparse.ArgumentParser) -> None:
    """The repeatable --plugin FILE.py, on every command."""
    p.add_argument(
        "--plugin",
        dest="plugins",
        action="append",
        default=[],
        type=Path,
        metavar="FILE.py",
        help="import this Python file first: the plants, laws, kinematic designs and nominals "
        "it declares become names a config can use (repeatable)",
    )


def add_cache_argument(p: argparse.ArgumentParser) -> None:
    """--no-cache, on every command that compiles."""
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="do not use the persistent compile cache (default: $FPIJAX_CACHE_DIR, else "
        "the user cache directory's fpijax/jax-cache)",
    )


def load_plugins(args: argparse.Namespace) -> None:
    """Import every --plugin file, in order, before any config is read; and turn the compile
    cache off for --no-cache."""
    from fpijax.config._register import load_plugin

    for path in getattr(args, "plugins", ()):
        load_plugin(path)
    if getattr(args, "no_cache", False):
        from fpijax._compile_cache import disable_compile_cache

        disable_compile_cache()


def add_config_arguments(p: argparse.ArgumentParser, example: str = "sweeps/m2.yaml") -> None:
    """The CONFIG positional, the repeatable --set KEY=VALUE and --plugin FILE.py, and
    --no-cache, shared by every command that reads a config."""
    p.add_argument("config", help=f"YAML config file (e.g. {example})")
    add_plugin_argument(p)
    add_cache_argument(p)
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a dotted key, e.g. --set plant.m2=1.5 (repeatable; YAML scalars; "
        "a sweep axis: --set 'sweep.plant.m2={values: [0.5, 2.0]}')",
    )


def add_output_arguments(p: argparse.ArgumentParser, default: str) -> None:
    """--out and --force, shared by every command that writes a result directory."""
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help=f"result directory (default: {default}); it must be missing or empty, unless --force",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the result in --out: removes only the files fpijax wrote there "
        "(listed in its fpijax-files.jsonl), never others",
    )
    p.add_argument(
        "--break-lock",
        action="store_true",
        help="take over the lock of --out although its holder is not proven gone (it may be "
        "on another node): only when you know that process has stopped",
    )


def add_max_hours_argument(p: argparse.ArgumentParser) -> None:
    """--max-hours, the time guard of the commands that simulate."""
    p.add_argument(
        "--max-hours",
        type=float,
        default=DEFAULT_MAX_HOURS,
        metavar="H",
        help="refuse, before computing, work estimated to take longer than H hours "
        f"(default {DEFAULT_MAX_HOURS:g}; the estimate is fpijax check's)",
    )


def load_arguments(args: argparse.Namespace):
    """(the validated Config, the --set overrides as a dict) from CONFIG and --set."""
    overrides = parse_set(args.overrides)
    return load_config(args.config, overrides), overrides


def sweep_grid(config):
    """The config's parsed sweep grid, or None without a sweep: section."""
    if config.sweep is None:
        return None
    from fpijax.batch._grid import parse_grid

    return parse_grid(config)


def swept_keys(config) -> dict[str, str]:
    """Dotted key → the sweep axis that sets it."""
    grid = sweep_grid(config)
    return {} if grid is None else {k: a.name for a in grid.axes for k in a.keys}


def warn_swept_overrides(config, overrides: dict) -> None:
    """Warn of each --set override that a sweep axis sets at every grid point."""
    swept = swept_keys(config)
    for key, value in overrides.items():
        if key in swept:
            warn(
                f"--set {key}={value!r} is not used: {key} is set at every grid point by the "
                f"sweep axis {swept[key]}; change the axis instead, e.g. "
                f"--set 'sweep.{key}={{values: [...]}}'"
            )


def use_agg() -> None:
    """Draw figures off-screen: the CLI only writes PNG files."""
    import matplotlib

    matplotlib.use("Agg")
