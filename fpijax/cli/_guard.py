"""What the ``fpijax`` commands refuse before they read, lock or compute anything: arguments
this machine cannot honour, and work that would not fit its memory, disk or --max-hours."""

from __future__ import annotations

import argparse

from fpijax._errors import ConfigError
from fpijax.cli._args import sweep_grid

# The commands that compute, and so need XLA_FLAGS checked before they start (issue 19).
COMPUTING = frozenset({"run", "sweep", "rank", "sensitivity", "identify", "gsa"})


def check_arguments(args: argparse.Namespace) -> None:
    """The checks every command shares, before its handler runs: the config is a regular
    file (a FIFO or device is refused unopened), --devices is a count this machine can
    have, and XLA accepts XLA_FLAGS (XLA would otherwise end the process later, lock held)."""
    from fpijax.config import _arguments as checks

    if isinstance(getattr(args, "config", None), str):
        checks.config_path(args.config)
    if getattr(args, "devices", None) is not None:
        checks.devices(args.devices, "--devices")
    if args.command in COMPUTING:
        checks.check_xla_flags()


def guard_resources(
    config, out, max_hours, sweep: bool, trace_points: int = 0, devices=None, processes: int = 1,
    grid=None,
) -> None:
    """The resource guard, before computing: the result directory's place, memory and disk
    (:func:`fpijax.config.check_resources`) and the estimated time against --max-hours
    (:func:`fpijax.config._cost.check_duration`). ``grid`` is the config's parsed grid where
    the caller has it (else it is parsed here). Raises ConfigError or ResultsError."""
    from fpijax.config._cost import check_duration, estimate_cost
    from fpijax.config._resources import check_resources
    from fpijax.io._targets import check_target

    if out is not None:
        check_target(out)  # a file in the way says so, not "no free space"
    if not (max_hours > 0):  # also NaN
        raise ConfigError(f"--max-hours: got {max_hours!r}; allowed: a number of hours > 0")
    grid = sweep_grid(config) if grid is None else grid
    cost = estimate_cost(config, grid, devices, processes)
    if sweep:
        check_resources(
            config,
            cost["points"],
            traces=False,
            out=out,
            hint="fewer grid points, a shorter simulation.t_end or a larger simulation.dt",
        )
        if trace_points:
            check_resources(
                config,
                2,
                traces=True,
                out=out,
                hint="fewer --trace-points, or a shorter simulation.t_end",
            )
    else:
        check_resources(config, 2, traces=True, out=out)
    check_duration(cost, max_hours, sweep)
