"""Checks of an ``--out`` before anything is computed or written.

Why: a sweep that runs for an hour and then fails to write its results wastes the hour. An
``--out`` that is not a path, is a file, lies under a file, ends in a broken link, or cannot
be written (permission denied, a read-only file system) is refused at once, naming why.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from fpijax._errors import ResultsError, describe


def missing_folders(out: Path) -> list[Path]:
    """The folders to make for the absolute path ``out`` (outermost first); ResultsError if
    it is a file, lies under one, ends in a broken link or cannot be written."""
    if out.exists() and not out.is_dir():
        raise ResultsError(f"{out} is a file, not a directory; choose another --out")
    missing, anc = [], out
    while not anc.exists() and anc.parent != anc:
        if anc.is_symlink():
            raise ResultsError(f"{anc} is a broken symbolic link; choose another --out")
        missing.append(anc)
        anc = anc.parent
    if not anc.is_dir():
        raise ResultsError(f"cannot create {out}: {anc} is a file; choose another --out")
    if not os.access(anc, os.W_OK | os.X_OK):
        try:
            read_only = bool(os.statvfs(anc).f_flag & os.ST_RDONLY)
        except OSError:
            read_only = False
        why = "read-only file system" if read_only else "permission denied"
        where = anc if missing else out
        raise ResultsError(f"cannot write to {where} ({why}); choose another --out")
    return missing[::-1]


def check_target(out: str | Path) -> None:
    """Refuse (ResultsError) an ``out`` that :func:`missing_folders` refuses; changes nothing."""
    missing_folders(Path(os.path.abspath(checked_path(out, "out"))))


def checked_path(value: Any, what: str) -> str | Path:
    """``value`` if it is a path (a str or os.PathLike of str, not empty, no NUL), else a
    ResultsError naming ``what``."""
    if isinstance(value, (str, os.PathLike)) and isinstance(os.fspath(value), str):
        if not os.fspath(value) or "\x00" in os.fspath(value):
            raise ResultsError(f"{what}: got {os.fspath(value)[:200]!r}; allowed: a directory path")
        return value
    raise ResultsError(
        f"{what}: got {type(value).__name__} {describe(value)}; allowed: a directory path "
        "(str or pathlib.Path)"
    )
