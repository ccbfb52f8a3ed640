"""``fpijax report DIR``: a result directory as one self-contained HTML page, DIR/report.html.

Parse, call :func:`fpijax.report.write_report`, print where it went. A directory that holds
no result fpijax can read back is a ResultsError, which the main CLI prints (exit 2).
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    """Add the ``report`` subcommand."""
    p = subparsers.add_parser(
        "report",
        help="write DIR/report.html: a result's table, figures, config and provenance in one "
        "self-contained page",
        description="Read the result in DIR (written by fpijax sweep, run or rank) and write "
        "DIR/report.html: the answer first (the table with its bands, sentences and "
        "footnotes), the directory's figures embedded, the statuses, the config as run and "
        "the provenance (versions, CPU, commit, config hash, times). One file that loads "
        "nothing from elsewhere, so it opens offline and on a cluster.",
    )
    p.add_argument("directory", type=Path, metavar="DIR", help="a result directory")
    p.set_defaults(handler=cmd_report)


def cmd_report(args) -> int:
    from fpijax.cli._args import use_agg
    from fpijax.report import load_result, write_report

    result = load_result(args.directory)  # refused before anything is drawn or written
    use_agg()
    path = write_report(args.directory, result)
    print(f"report written to {path} ({path.stat().st_size / 1e3:.0f} kB, self-contained)")
    return 0
