"""Looking into a result directory without following a link: what is at a name, what a
folder holds, the bytes of a file.

Why: a result directory may hold links or special files planted by someone else (issue
19); reading through one would report, or load, a file fpijax never wrote, and opening a
FIFO would hang. Each folder below the root is opened without following a link, and only a
regular file is opened, never blocking.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from fpijax._errors import ResultsError
from fpijax._filekind import file_kind
from fpijax.io._held_claims import located
from fpijax.io._safe_paths import CLOEXEC, NONBLOCK, foreign, lstat_at, walk


def entry_kind(root: str | Path, rel: str) -> str | None:
    """What is at ``root/rel``, no link followed below ``root``.

    **Arguments:**

    - `root`: the directory `rel` is relative to.
    - `rel`: a relative POSIX path.

    **Returns:**

    ``"file"``, ``"dir"``, ``"link"`` (a link or special file) or None (missing). A link on
    the way is a LinkError.
    """
    try:
        with located(Path(root) / rel, root) as (fd, parts, _, top):
            pfd = walk(fd, parts[:-1], top)
            try:
                st = lstat_at(pfd, parts[-1])
            finally:
                os.close(pfd)
    except (FileNotFoundError, NotADirectoryError):
        return None
    if st is None:
        return None
    if stat.S_ISREG(st.st_mode):
        return "file"
    return "dir" if stat.S_ISDIR(st.st_mode) else "link"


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


def read_file(root: str | Path, rel: str, limit: int | None = None) -> bytes:
    """The bytes of ``root/rel``, read without following a link at any level below ``root``.

    **Arguments:**

    - `root`: the directory `rel` is relative to.
    - `rel`: a relative POSIX path.
    - `limit`: the most bytes such a file holds (None: no limit).

    **Returns:**

    Its bytes. FileNotFoundError if it is missing; LinkError if it is not a regular file
    (nothing else is opened); ResultsError if larger than `limit` bytes.
    """
    where = Path(root) / rel
    with located(where, root) as (fd, parts, _, top):
        pfd = walk(fd, parts[:-1], top)
        try:
            st = lstat_at(pfd, parts[-1])
            if st is None:
                raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(where))
            if not stat.S_ISREG(st.st_mode):
                raise foreign(where, file_kind(st.st_mode))
            ffd = os.open(parts[-1], os.O_RDONLY | os.O_NOFOLLOW | NONBLOCK | CLOEXEC, dir_fd=pfd)
        finally:
            os.close(pfd)
    try:
        st = os.fstat(ffd)
        if not stat.S_ISREG(st.st_mode):  # swapped between the look and the open
            raise foreign(where, file_kind(st.st_mode))
        if limit is not None and st.st_size > limit:
            raise ResultsError(f"{where}: {st.st_size} bytes, more than such a file holds")
        chunks = []
        while True:
            chunk = os.read(ffd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
            if limit is not None and sum(map(len, chunks)) > limit:
                raise ResultsError(f"{where}: more than {limit} bytes, more than such a file holds")
        return b"".join(chunks)
    finally:
        os.close(ffd)


def entries_text(entries: list[str], limit: int = 5) -> str:
    """A folder's entries in words for a message: ``"3 entries (a, b, c)"``, the first
    ``limit`` named, each cut to 100 characters."""
    shown = ", ".join(e[:100] for e in entries[:limit]) + (
        f" and {len(entries) - limit} more" if len(entries) > limit else ""
    )
    return f"{len(entries)} entr{'y' if len(entries) == 1 else 'ies'} ({shown})"
