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


def _read_only(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & getattr(os, "ST_RDONLY", 1))
    except OSError:
        return False


def missing_folders(out: Path) -> list[Path]:
    """Refuse an ``out`` that is a file, lies under a file or cannot be written.

    **Arguments:**

    - `out`: an absolute path.

    **Returns:**

    The folders that must be made for it (outermost first); ResultsError if it is refused.
    """
    if out.exists() and not out.is_dir():
        raise ResultsError(f"{out} is a file, not a directory; choose another --out")
    missing = []
    anc = out
    while not anc.exists():
        if anc.is_symlink():
            raise ResultsError(f"{anc} is a broken symbolic link; choose another --out")
        missing.append(anc)
        if anc.parent == anc:
            break
        anc = anc.parent
    if anc.exists() and not anc.is_dir():
        raise ResultsError(f"cannot create {out}: {anc} is a file; choose another --out")
    if not os.access(anc, os.W_OK | os.X_OK):
        why = "read-only file system" if _read_only(anc) else "permission denied"
        raise ResultsError(
            f"cannot write to {anc if missing else out} ({why}); choose another --out"
        )
    return list(reversed(missing))


def check_target(out: str | Path) -> None:
    """Refuse (ResultsError) an ``out`` that is a file, lies under a file or cannot be
    written; changes nothing. :func:`~fpijax.io._claim.claim` checks the same, and then
    creates it.

    **Arguments:**

    - `out`: the result directory asked for.

    **Returns:**

    None.
    """
    missing_folders(Path(os.path.abspath(checked_path(out, "out"))))


def checked_path(value: Any, what: str) -> str | Path:
    """``value`` if it is a path, else a ResultsError naming ``what``.

    **Arguments:**

    - `value`: what was passed (a str or os.PathLike of str, not empty, no NUL).
    - `what`: its name, for the message.

    **Returns:**

    `value` itself.
    """
    if isinstance(value, (str, os.PathLike)) and isinstance(os.fspath(value), str):
        if not os.fspath(value) or "\x00" in os.fspath(value):
            raise ResultsError(f"{what}: got {os.fspath(value)[:200]!r}; allowed: a directory path")
        return value
    raise ResultsError(
        f"{what}: got {type(value).__name__} {describe(value)}; allowed: a directory path "
        "(str or pathlib.Path)"
    )
