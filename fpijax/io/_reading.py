"""Looking into a result directory without following a link: what is at a name, what a
folder holds, the bytes of a file (:mod:`fpijax.io._safe_paths` says why)."""

from __future__ import annotations

import errno
import os
from pathlib import Path

from fpijax._errors import ResultsError
from fpijax.io._held_claims import located
from fpijax.io._safe_paths import kind_at, open_file, walk


def entry_kind(root: str | Path, rel: str) -> str | None:
    """``"file"``, ``"dir"``, ``"link"`` (a link or special file) or None (missing) for
    ``root/rel``, no link followed below ``root`` (a link on the way: LinkError)."""
    try:
        with located(Path(root) / rel, root) as (fd, parts, _, top):
            return kind_at(fd, "/".join(parts), top)
    except (FileNotFoundError, NotADirectoryError):
        return None


def list_folder(root: str | Path, rel: str) -> list[str]:
    """The sorted names in folder ``root/rel`` ([] if it is missing); LinkError if it, or a
    folder on the way, is a link."""
    try:
        with located(Path(root) / rel, root) as (fd, parts, _, top):
            dfd = walk(fd, parts, top)
            try:
                return sorted(os.listdir(dfd))
            finally:
                os.close(dfd)
    except (FileNotFoundError, NotADirectoryError):
        return []


def open_below(root: str | Path, rel: str) -> int:
    """A read-only descriptor of the regular file ``root/rel``, reached without following a
    link (FileNotFoundError if missing, LinkError if not a regular file)."""
    where = Path(root) / rel
    with located(where, root) as (fd, parts, _, top):
        pfd = walk(fd, parts[:-1], top)
        try:
            return open_file(pfd, parts[-1], where)
        finally:
            os.close(pfd)


def read_file(root: str | Path, rel: str, limit: int | None = None) -> bytes:
    """The bytes of ``root/rel`` (see :func:`open_below`); ResultsError if it holds more
    than ``limit`` bytes (None: no limit)."""
    where = Path(root) / rel
    try:
        fd = open_below(root, rel)
    except (FileNotFoundError, NotADirectoryError):
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(where)) from None
    try:
        size = os.fstat(fd).st_size
        if limit is not None and size > limit:
            raise ResultsError(f"{where}: {size} bytes, more than such a file holds")
        chunks, total = [], 0
        while chunk := os.read(fd, 1 << 20):  # never a buffer of the limit's size up front
            chunks.append(chunk)
            total += len(chunk)
            if limit is not None and total > limit:
                raise ResultsError(f"{where}: more than {limit} bytes, more than such a file holds")
        return b"".join(chunks)
    finally:
        os.close(fd)


def entries_text(entries: list[str], limit: int = 5) -> str:
    """A folder's entries in words: ``"3 entries (a, b, c)"``, the first ``limit`` named."""
    shown = ", ".join(e[:100] for e in entries[:limit])
    more = f" and {len(entries) - limit} more" if len(entries) > limit else ""
    return f"{len(entries)} entr{'y' if len(entries) == 1 else 'ies'} ({shown}{more})"
