"""The ``fpijax`` argument parser: the subcommands, their flags and their help texts (no
JAX import, so ``fpijax --help`` answers at once)."""

from __future__ import annotations

import argparse
from pathlib import Path

from fpijax.cli._args import (
    add_config_arguments,
    add_max_hours_argument,
    add_output_arguments,
    add_plugin_argument,
)
from fpijax.cli._removed import add_removed_flags


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``fpijax``: run, sweep, check and keys here, the analyses (rank,
    sensitivity, identify, gsa) from :func:`fpijax.cli._analysis.register`."""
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
    add_max_hours_argument(p)
    p.add_argument(
        "--layout",
        choices=("separate", "paper"),
        default="separate",
        help="separate: one PNG per figure (default); paper: also paper.png, the paper's "
        "2 x 2 run layout (tracking, error, sigma_d and sigma_q, force)",
    )

    p = sub.add_parser(
        "sweep",
        help="run the config's sweep grid; write summary maps",
        description="Run every point of the config's sweep: grid (and the exact-model floor "
        "runs) in vmapped chunks; write summary.npz, summary.csv (units in its header), "
        "manifest.json and the maps.",
    )
    add_config_arguments(p, example="sweeps/m2.yaml")
    add_output_arguments(p, "results/<name>/")
    add_max_hours_argument(p)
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
        help="devices to split each chunk over (default: all; on CPU one per core); "
        "per worker with --scheduler or --workers (default there: the worker's own)",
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
    group = p.add_argument_group(
        "a Dask cluster (pip install 'fpijax[dask]')",
        "each chunk is one task; this process alone writes --out, chunk by chunk, so "
        "--resume continues whatever ran before; the results are bitwise those of one process",
    )
    group.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help="send the chunks to the running Dask scheduler at this address",
    )
    group.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="start a Dask LocalCluster of N worker processes on this machine for the "
        "sweep, and stop it at the end",
    )
    group.add_argument(
        "--retries",
        type=int,
        default=3,
        metavar="R",
        help="how often a chunk lost with its worker (killed, preempted, out of memory) "
        "runs again (default 3); an error of the computation is not retried",
    )
    add_removed_flags(p)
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
    add_plugin_argument(keys)

    p = sub.add_parser(
        "compare",
        help="several runs or one-axis sweeps in one figure with shared axes",
        description="Draw two or more results in one figure with shared axes and one legend "
        "entry per input, named by what differs between their configs: runs overlaid "
        "(tracking error, r_des, sigma_d, force: adaptive against fixed, exact against "
        "perturbed), or one-axis sweeps on one scale (sigma_d's ratio and the tracking error: "
        "m1 against m2). Each input is a result directory (read back) or a config: swept where "
        "it has a sweep: section, its point run with --vary.",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="result directories or YAML configs (e.g. results/m1 results/m2)")
    p.add_argument(
        "--vary",
        metavar="KEY=V1,V2",
        default=None,
        help="take each config input once per value, e.g. --vary controller.adaptive=true,false",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a dotted key of every config input (repeatable; YAML scalars)",
    )
    p.add_argument("--label", dest="labels", action="append", default=None, metavar="TEXT",
                   help="a legend name per input, in order (repeat; default: what differs)")
    p.add_argument("--out", type=Path, default=None, metavar="PNG",
                   help="the figure's file (default: results/compare-<inputs>.png)")
    add_max_hours_argument(p)
    add_plugin_argument(p)

    from fpijax.cli._analysis import register

    register(sub)  # rank, sensitivity, identify, gsa

    from fpijax.cli._report import register as register_report

    register_report(sub)  # report
    return parser
