"""Operating-system errors in words: a write or a claim that failed, naming what to do.

Why: a full disk, a read-only file system or a denied permission reaches fpijax as an
``OSError`` from deep inside a write; the user needs the file it hit and a way out (free
some space, choose another ``--out``), as a :class:`~fpijax._errors.ResultsError` (exit 2).
"""

from __future__ import annotations

import errno
from pathlib import Path

from fpijax._errors import ResultsError


def write_failure(path: Path, exc: OSError) -> ResultsError:
    """A failed write as a ResultsError that names the file and says what to do.

    **Arguments:**

    - `path`: the file that was being written.
    - `exc`: the error the write raised.

    **Returns:**

    The ResultsError to raise (``from None``).
    """
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        why = "no space left on device" if exc.errno == errno.ENOSPC else "disk quota exceeded"
        return ResultsError(f"{path}: not written: {why}; free some space, or choose another --out")
    if exc.errno == errno.EROFS:
        return ResultsError(f"{path}: not written: read-only file system; choose another --out")
    return ResultsError(f"{path}: not written ({exc.strerror or exc}); choose another --out")


def os_reason(exc: OSError) -> str:
    """Why an operation failed, in a few words (``"read-only file system"``, the strerror)."""
    if exc.errno == errno.EROFS:
        return "read-only file system"
    return exc.strerror or type(exc).__name__
