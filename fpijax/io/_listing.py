"""The listing of what fpijax wrote in a result directory, ``DIR/fpijax-files.jsonl``.

One JSON record per line: a header naming the writer, then ``{"dir": rel}`` and
``{"file": rel}`` records. Why, for killed processes: each record is appended and flushed
to disk *before* its file or folder is created, so the listing names even the files of a
run killed half-way, and ``--force`` can remove them. A writer that finishes rewrites it
atomically to what is there, ending with ``{"complete": true}``; the temporary of a rewrite
that was killed is removed by the next writer.

Why a listing at all: fpijax removes only what it wrote, never a file of the user's beside
it. A listing that cannot be trusted (a record that is not one, a path leading out of the
directory, a link in its place) is refused, so nothing is removed on its word.
"""

from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

from fpijax._errors import ResultsError
from fpijax.io._held_claims import located
from fpijax.io._lock import LOCK, holder_record
from fpijax.io._safe_paths import (
    TEMPORARY,
    kind_at,
    lstat_at,
    new_temporary,
    open_file,
    walk,
    write_failure,
)

LISTING = "fpijax-files.jsonl"
BOOKKEEPING = frozenset({LISTING, LOCK})
LISTING_FORMAT = 1
_MAX_LISTING_BYTES = 64 << 20  # one short line per file: far below this (it is read whole)


@dataclass
class Listing:
    """A listing as read: what it names, its writer, and whether it finished."""

    files: set[str] = field(default_factory=set)
    dirs: set[str] = field(default_factory=set)
    command: str | None = None
    holder: dict | None = None
    complete: bool = False


def _lines(records: list[dict]) -> bytes:
    return "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records).encode()


def append_records(claim, records: list[dict]) -> None:
    """Append ``records`` to ``claim``'s listing and flush them to disk (its header first,
    once per claim); a failed write is a ResultsError naming the listing."""
    claim.check()
    if not claim.header:
        records = [{"fpijax": LISTING_FORMAT, **holder_record(claim.command)}, *records]
    where = claim.root / LISTING
    try:
        fd = open_file(claim.dirfd, LISTING, where, os.O_WRONLY | os.O_APPEND, own=True)
        try:
            os.write(fd, _lines(records))
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise write_failure(where, exc) from None
    claim.header = True


def _safe_rel(rel) -> bool:
    if not isinstance(rel, str) or not rel or "\x00" in rel or rel.startswith("/"):
        return False
    return all(p not in ("", ".", "..") for p in rel.split("/"))


def read_listing(root: Path) -> Listing | None:
    """The listing of the result directory ``root`` (None without one); ResultsError if it
    cannot be trusted (LinkError if it is a link)."""
    try:
        with located(Path(root) / LISTING, root) as (fd, parts, _, top):
            dfd = walk(fd, parts[:-1], top)
            try:
                return read_listing_at(dfd, Path(root))
            finally:
                os.close(dfd)
    except (FileNotFoundError, NotADirectoryError):
        return None


def read_listing_at(dirfd: int, root: Path) -> Listing | None:
    """The listing in the folder ``dirfd`` (``root`` is its path, for messages)."""
    path = root / LISTING
    try:
        fd = open_file(dirfd, LISTING, path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ResultsError(f"{path}: unreadable ({exc.strerror})") from None
    try:
        if os.fstat(fd).st_size > _MAX_LISTING_BYTES:
            raise ResultsError(f"{path}: {os.fstat(fd).st_size} bytes, more than a listing holds")
        lines = b"".join(iter(lambda: os.read(fd, 1 << 20), b"")).split(b"\n")
    finally:
        os.close(fd)
    listing = Listing()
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
        for kind, names in (("file", listing.files), ("dir", listing.dirs)):
            if kind in rec:
                if not _safe_rel(rec[kind]):
                    raise ResultsError(
                        f"{path}: line {i + 1} names {str(rec[kind])[:200]!r}, not a path "
                        "inside the directory; remove the files yourself, or choose another --out"
                    )
                names.add(rec[kind])
        if "fpijax" in rec:
            listing.command = str(rec.get("command"))[:40] if rec.get("command") else None
            listing.holder, listing.complete = rec, False
        listing.complete |= rec.get("complete") is True
    return listing


def finish_listing(c, complete: bool) -> None:
    """Rewrite ``c``'s listing atomically to what of it is there, ending it with
    ``{"complete": true}`` if ``complete`` (an unfinished one keeps every line); remove it
    if nothing it names is left."""
    files = sorted(f for f in c.files if kind_at(c.dirfd, f, c.root) == "file")
    dirs = sorted(d for d in c.dirs if kind_at(c.dirfd, d, c.root) == "dir")
    if not files and not dirs:
        st = lstat_at(c.dirfd, LISTING)
        if st is not None and stat.S_ISREG(st.st_mode):
            os.unlink(LISTING, dir_fd=c.dirfd)
        return
    if not complete:
        return  # every line stays: an unfinished writer's listing names all it may have made
    records = [{"fpijax": LISTING_FORMAT, **holder_record(c.command)}]
    records += [*({"dir": d} for d in dirs), *({"file": f} for f in files), {"complete": True}]
    tmp, fd = new_temporary(c.dirfd, LISTING)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(_lines(records))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, LISTING, src_dir_fd=c.dirfd, dst_dir_fd=c.dirfd)
    except OSError as exc:
        _unlink(c.dirfd, tmp)
        raise write_failure(c.root / LISTING, exc) from None


def remove_stale_temporaries(dirfd: int) -> None:
    """Remove the temporaries of a listing rewrite that was killed (fpijax's own name)."""
    for name in os.listdir(dirfd):
        m = TEMPORARY.match(name)
        st = lstat_at(dirfd, name) if m and m["name"] == LISTING else None
        if st is not None and stat.S_ISREG(st.st_mode):
            _unlink(dirfd, name)


def _unlink(dirfd: int, name: str) -> None:
    try:
        os.unlink(name, dir_fd=dirfd)
    except OSError:
        pass


def entries_at(dirfd: int) -> list[str]:
    """Names in the folder ``dirfd`` other than the lock, the listing and a killed
    rewrite's temporary of the listing."""
    return sorted(
        n for n in os.listdir(dirfd)
        if n not in BOOKKEEPING and not ((m := TEMPORARY.match(n)) and m["name"] == LISTING)
    )
