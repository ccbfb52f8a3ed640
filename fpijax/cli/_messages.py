"""How the ``fpijax`` command speaks on stderr: one ``fpijax: error: ...`` or ``fpijax:
warning: ...`` line each, Python warnings included."""

from __future__ import annotations

import errno
import sys

_OS_REASONS = {errno.EROFS: "read-only file system", errno.ENOSPC: "no space left on device"}


def warn(message: str) -> None:
    """Print ``fpijax: warning: <message>`` on stderr."""
    print(f"fpijax: warning: {message}", file=sys.stderr, flush=True)


def error(message: str) -> None:
    """Print ``fpijax: error: <message>`` on stderr."""
    print(f"fpijax: error: {message}", file=sys.stderr)


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A ``warnings.showwarning`` that prints a Python warning as one fpijax warning line."""
    warn(str(message).replace("\n", " "))


def os_error_text(exc: OSError) -> str:
    """An OSError met while writing (a disk that fills up or goes away), as
    '<file>: <reason>'."""
    reason = _OS_REASONS.get(exc.errno) or exc.strerror or str(exc)
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{reason}"
