"""The listing of what fpijax wrote in a result directory, ``DIR/fpijax-files.jsonl``.

One JSON record per line: a header naming the writer, then ``{"dir": rel}`` and
``{"file": rel}`` records. Why, for killed processes: each record is appended and flushed
to disk *before* its file or folder is created, so the listing names even the files of a
run killed half-way, and ``--force`` can remove them. When the writer finishes, the listing
is rewritten atomically to what is there, ending with ``{"complete": true}``.

Why a listing at all: fpijax removes only what it wrote, never a file of the user's beside
it. A listing that cannot be trusted (a record that is not one, a path leading out of the
directory, a link in its place) is refused, so nothing is removed on its word.
"""

from __future__ import annotations

import errno
import json
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fpijax._errors import ResultsError
from fpijax._filekind import file_kind
from fpijax.io._held_claims import Claim, located
from fpijax.io._lock import LOCK, holder_record
from fpijax.io._os_errors import write_failure
from fpijax.io._safe_paths import (
    CLOEXEC,
    NONBLOCK,
    exists_at,
    foreign,
    is_folder_at,
    lstat_at,
    open_own_file,
    walk,
)
from fpijax.io._temporaries import new_temporary

LISTING = "fpijax-files.jsonl"
BOOKKEEPING = frozenset({LISTING, LOCK})
LISTING_FORMAT = 1
# A listing is one short line per file: far below this (it is read whole).
_MAX_LISTING_BYTES = 64 << 20


@dataclass
class Listing:
    """A listing as read: the files and folders it names, its writer, and whether it
    finished."""

    files: set[str] = field(default_factory=set)
    dirs: set[str] = field(default_factory=set)
    command: str | None = None
    holder: dict | None = None
    complete: bool = False


def append_records(claim: Claim, records: list[dict]) -> None:
    """Append ``records`` to ``claim``'s listing and flush them to disk (the header first,
    once per claim); a failed write is a ResultsError naming the listing."""
    if not claim.header:
        header = {"fpijax": LISTING_FORMAT, **holder_record(claim.command)}
        records = [header, *records]
        claim.header = True
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
    where = claim.root / LISTING
    try:
        fd = open_own_file(claim.dirfd, LISTING, os.O_WRONLY | os.O_APPEND, where)
        try:
            os.write(fd, text.encode())
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise write_failure(where, exc) from None


def _safe_rel(rel: Any) -> bool:
    if not isinstance(rel, str) or not rel or "\x00" in rel or rel.startswith("/"):
        return False
    parts = rel.split("/")
    return all(p not in ("", ".", "..") for p in parts)


def read_listing(root: Path) -> Listing | None:
    """The listing of a result directory.

    **Arguments:**

    - `root`: the result directory.

    **Returns:**

    Its :class:`Listing`, or None without one. ResultsError if it cannot be trusted
    (LinkError if it is a link).
    """
    root = Path(root)
    try:
        with located(root / LISTING, root) as (fd, parts, _, top):
            pfd = walk(fd, parts[:-1], top)
            try:
                return read_listing_at(pfd, root)
            finally:
                os.close(pfd)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise ResultsError(f"{root / LISTING}: unreadable ({exc.strerror})") from None


def read_listing_at(dirfd: int, root: Path) -> Listing | None:
    """The listing in the folder ``dirfd`` (``root`` is its path, for messages); as
    :func:`read_listing`."""
    path = root / LISTING
    st = lstat_at(dirfd, LISTING)
    if st is None:
        return None
    if not stat.S_ISREG(st.st_mode):
        raise foreign(path, file_kind(st.st_mode))
    if st.st_size > _MAX_LISTING_BYTES:
        raise ResultsError(f"{path}: {st.st_size} bytes, more than a listing holds")
    try:
        fd = os.open(LISTING, os.O_RDONLY | os.O_NOFOLLOW | NONBLOCK | CLOEXEC, dir_fd=dirfd)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.EMLINK):
            raise foreign(path, "a symbolic link") from None
        raise ResultsError(f"{path}: unreadable ({exc.strerror})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise foreign(path, file_kind(os.fstat(fd).st_mode))
        with os.fdopen(os.dup(fd), "rb") as f:
            raw = f.read(_MAX_LISTING_BYTES + 1)
    finally:
        os.close(fd)
    listing = Listing()
    lines = raw.split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line.decode())
            if not isinstance(rec, dict):
                raise ValueError("not a record")
        except (ValueError, UnicodeDecodeError, RecursionError):
            if i == len(lines) - 1:
                continue  # a last line cut short by a kill: nothing was written after it
            raise ResultsError(
                f"{path}: line {i + 1} is not a listing record, so fpijax cannot tell its "
                "files from yours; remove the files yourself, or choose another --out"
            ) from None
        for kind in ("file", "dir"):
            if kind in rec:
                if not _safe_rel(rec[kind]):
                    raise ResultsError(
                        f"{path}: line {i + 1} names {str(rec[kind])[:200]!r}, not a path "
                        "inside the directory; remove the files yourself, or choose another --out"
                    )
                (listing.files if kind == "file" else listing.dirs).add(rec[kind])
        if "fpijax" in rec:
            listing.command = str(rec.get("command"))[:40] if rec.get("command") else None
            listing.holder = rec
            listing.complete = False
        if rec.get("complete") is True:
            listing.complete = True
    return listing


def finish_listing(c: Claim, complete: bool) -> None:
    """Rewrite ``c``'s listing atomically to what of it is there, ending it with
    ``{"complete": true}`` if ``complete`` (an unfinished one keeps every line); remove it
    if nothing it names is left."""
    files = sorted(f for f in c.files if exists_at(c.dirfd, f, c.root))
    dirs = sorted(d for d in c.dirs if is_folder_at(c.dirfd, d, c.root))
    if not files and not dirs:
        st = lstat_at(c.dirfd, LISTING)
        if st is not None and stat.S_ISREG(st.st_mode):
            os.unlink(LISTING, dir_fd=c.dirfd)
        return
    if not complete:
        return  # keep every line: an unfinished writer's listing names all it may have made
    header = {"fpijax": LISTING_FORMAT, **holder_record(c.command)}
    records = [header, *({"dir": d} for d in dirs), *({"file": f} for f in files)]
    records.append({"complete": True})
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
    tmp, fd = new_temporary(c.dirfd, LISTING)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, LISTING, src_dir_fd=c.dirfd, dst_dir_fd=c.dirfd)  # a link there: replaced
    except OSError as exc:
        try:
            os.unlink(tmp, dir_fd=c.dirfd)
        except OSError:
            pass
        raise write_failure(c.root / LISTING, exc) from None


def entries_at(dirfd: int) -> list[str]:
    """Names in the folder ``dirfd`` other than the lock and the listing."""
    return sorted(n for n in os.listdir(dirfd) if n not in BOOKKEEPING)
