"""The ``fpijax`` command: parse, load the config, call the library, write, report.

JAX is imported only inside the commands that compute, so ``fpijax --help`` and
``fpijax check`` answer at once.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .config import ConfigError, load_config, parse_set


def _common(p: argparse.ArgumentParser, out: bool = True) -> None:
    p.add_argument("config", help="YAML config file (e.g. sweeps/m2.yaml)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a dotted key, e.g. --set plant.m2=1.5 (repeatable; YAML scalars)",
    )
    if out:
        p.add_argument("--out", type=Path, help="result directory (default: results/<name>/)")
        p.add_argument("--force", action="store_true", help="overwrite an existing result")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="fpijax",
        description="Parameter-estimation-error significance metrics for FPI adaptive control.",
    )
    parser.add_argument("--version", action="version", version=f"fpijax {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="simulate one closed loop; write summary, traces, figures")
    _common(p)

    p = sub.add_parser("check", help="validate a config and print the resolved grid size")
    _common(p, out=False)

    sub.add_parser("keys", help="list every config key with its default and unit")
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
    from .run import run

    config = load_config(args.config, parse_set(args.overrides))
    out = args.out or Path("results") / config.name
    from .results import ResultsError

    if (out / "manifest.json").exists() and not args.force:
        raise ResultsError(
            f"{out} holds a sweep result; choose another --out or pass --force to overwrite"
        )
    _use_agg()
    result = run(config)
    result.save(out, force=args.force)
    print(f"run '{config.name}': {config.n_cycles} cycles in {result.summary['wall_seconds']:.2f} s")
    _print_summary(result.summary)
    print(f"results written to {out}/ (summary.json, traces.npz, config.yaml, *.png)")
    return 0


def cmd_check(args) -> int:
    config = load_config(args.config, parse_set(args.overrides))
    print(f"config '{config.name}' is valid: {config.n_cycles} cycles of {config.simulation.dt} s")
    if config.sweep is not None:
        from .grid import parse_grid

        grid = parse_grid(config)
        print(f"sweep grid: {' x '.join(str(n) for n in grid.shape)} = {grid.size} points")
        for axis in grid.axes:
            print(f"  {axis.name}: {axis.values.size} values from {axis.values[0]:g} to {axis.values[-1]:g}")
    return 0


def cmd_keys(args) -> int:
    from .config import describe_keys

    print(describe_keys())
    return 0


def _use_agg() -> None:
    import matplotlib

    matplotlib.use("Agg")


COMMANDS = {"run": cmd_run, "check": cmd_check, "keys": cmd_keys}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .results import ResultsError

    try:
        return COMMANDS[args.command](args)
    except (ConfigError, ResultsError) as exc:
        print(f"fpijax: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fpijax: interrupted; finished files are complete, nothing half-written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
