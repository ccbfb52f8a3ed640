"""Arguments and settings shared by every ``fpijax`` subcommand (no JAX import)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_config_arguments(p: argparse.ArgumentParser, example: str = "sweeps/m2.yaml") -> None:
    """The CONFIG positional and the repeatable --set KEY=VALUE, shared by every command."""
    p.add_argument("config", help=f"YAML config file (e.g. {example})")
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


def use_agg() -> None:
    """Draw figures off-screen: the CLI only writes PNG files."""
    import matplotlib

    matplotlib.use("Agg")
