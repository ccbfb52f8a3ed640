"""The ``fpijax`` argument parser: the subcommands, their flags and their help texts (no
JAX import, so ``fpijax --help`` answers at once)."""

from __future__ import annotations

import argparse

from fpijax.cli._args import (
    add_config_arguments,
    add_max_hours_argument,
    add_output_arguments,
    add_plugin_argument,
)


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
    add_plugin_argument(keys)

    from fpijax.cli._analysis import register

    register(sub)  # rank, sensitivity, identify, gsa
    return parser
