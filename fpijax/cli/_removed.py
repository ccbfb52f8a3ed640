"""Flags that fpijax no longer has: each refused with one line that says what to use
instead (exit 2), not argparse's "unrecognized arguments"."""

from __future__ import annotations

import argparse
import sys

#: flag → what replaces it (the lockstep multi-process sweep became Dask tasks)
REMOVED = {
    "--coordinator": "--scheduler tcp://HOST:PORT (a running Dask scheduler) or --workers N "
    "(a LocalCluster on this machine)",
    "--num-processes": "--workers N, or as many `dask worker` processes as you like on a "
    "--scheduler",
    "--process-id": "nothing: start the sweep once, with --scheduler or --workers",
    "--peer-timeout": "--retries R (a chunk lost with its worker runs again on another)",
}


class _Removed(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        print(
            f"fpijax: error: {option_string} was removed (the multi-process sweep now runs "
            f"on Dask); use {REMOVED[option_string]}",
            file=sys.stderr,
        )
        raise SystemExit(2)


def add_removed_flags(parser: argparse.ArgumentParser) -> None:
    """Add the removed flags to ``parser``, hidden from --help, each refusing itself."""
    for flag in REMOVED:
        parser.add_argument(flag, nargs="?", action=_Removed, help=argparse.SUPPRESS)
