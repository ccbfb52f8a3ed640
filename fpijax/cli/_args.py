"""Arguments and settings shared by every ``fpijax`` subcommand (no JAX import)."""

from __future__ import annotations

import argparse


def add_config_arguments(p: argparse.ArgumentParser, example: str = "sweeps/m2.yaml") -> None:
    """The CONFIG positional and the repeatable --set KEY=VALUE, shared by every command."""
    p.add_argument("config", help=f"YAML config file (e.g. {example})")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a dotted key, e.g. --set plant.m2=1.5 (repeatable; YAML scalars)",
    )


def use_agg() -> None:
    """Draw figures off-screen: the CLI only writes PNG files."""
    import matplotlib

    matplotlib.use("Agg")
