"""Claiming a result directory for writing, and giving it back.

A claim creates the directory (and its parents), takes its lock (:mod:`fpijax.io._lock`),
opens its root once and keeps that descriptor: every file below it is reached from there
(:mod:`fpijax.io._safe_paths`), never by resolving the path again, so an ``--out`` swapped
for a link mid-run is never followed. The claim holding a path is found lexically, by its
absolute path. Each file and folder the claim writes is entered in the directory's listing
(:mod:`fpijax.io._listing`) before it is written.

Why, for killed processes: the release rewrites the listing to what is there and removes
the lock; a killed process never releases, but its listing names every file it may have
made and its lock record names a process that is gone, so the next writer takes it over
and ``--force`` cleans it. At exit, the claims still held are released as unfinished.
"""

from __future__ import annotations

import atexit
import os
from pathlib import Path

from fpijax._errors import ResultsError
from fpijax.io._held_claims import Claim, find_claim, held, held_claims, hold, let_go
from fpijax.io._held_claims import located as located
from fpijax.io._listing import append_records, finish_listing
from fpijax.io._lock import LOCK, take_lock
from fpijax.io._safe_paths import lstat_at, open_root, os_reason, rel_parts, walk
from fpijax.io._targets import checked_path, missing_folders

_DEFAULT_COMMAND = ["fpijax"]  # the CLI names its subcommand (set_default_command)


def set_default_command(command: str) -> None:
    """Name the writer in lock files and listings (the CLI sets its subcommand)."""
    _DEFAULT_COMMAND[0] = str(command)


def claim(out: str | Path, command: str | None = None) -> Path:
    """Take the result directory ``out`` for ``command`` (default: the CLI's): create it,
    lock it, and list what this process writes there. Re-entrant; each call needs a
    :func:`release`. Returns its absolute path; ResultsError (nothing left behind) if it is
    a file, lies under one, cannot be written, or another process holds it."""
    command = command or _DEFAULT_COMMAND[0]
    root = Path(os.path.abspath(checked_path(out, "out")))
    if held(root) is not None:
        held(root).depth += 1
        return root
    found = find_claim(root)
    if found is not None:  # a result folder inside a claimed one (points/…): no link followed
        outer, rel = found
        start, parts = os.dup(outer.dirfd), rel_parts(rel)
    else:
        missing = missing_folders(root)
        base = missing[0].parent if missing else root
        parts = [m.name for m in missing]
        try:
            start = open_root(base)
        except OSError as exc:
            raise ResultsError(
                f"cannot create {root} ({os_reason(exc)}); choose another --out") from None
    made: list[str] = []

    def record(i):
        made.append(parts[i])
        if found is not None:
            d = "/".join(rel_parts(found[1])[: i + 1])
            if d not in outer.dirs:
                outer.dirs.add(d)
                append_records(outer, [{"dir": d}])

    dirfd = None
    try:
        dirfd = walk(start, parts, root.parents[len(parts) - 1] if parts else root, make=record)
        fd, token = take_lock(dirfd, root, command)
    except BaseException as exc:
        if dirfd is not None:
            os.close(dirfd)
        if found is None:
            _remove_made(start, made)
        os.close(start)
        if isinstance(exc, OSError):
            raise ResultsError(
                f"cannot create {root} ({os_reason(exc)}); choose another --out") from None
        raise
    c = Claim(root, fd, dirfd, command, token, created=made if found is None else [], parent=start)
    hold(c)
    return root


def _remove_made(start: int, made: list[str]) -> None:
    """Remove the folders made for a claim, innermost first, if they are empty."""
    for i in range(len(made), 0, -1):
        try:
            pfd = walk(start, made[: i - 1], Path("."))
            try:
                os.rmdir(made[i - 1], dir_fd=pfd)
            finally:
                os.close(pfd)
        except OSError:
            return


def release(out: str | Path, complete: bool = True) -> None:
    """Give back a :func:`claim` of ``out``. The last release rewrites the listing to what is
    there (marked complete if ``complete``: the writer finished), removes the lock and the
    folders made for the claim if empty; ResultsError if the lock was taken over since."""
    c = held(out)
    if c is None:
        return
    c.depth -= 1
    if c.depth > 0:
        return
    let_go(c)
    try:
        c.check()
        ours = True
    except ResultsError:
        ours = False
        if complete:
            raise
    finally:
        try:
            # this claim wrote to the listing, or adopted one (a resume) that may name
            # files removed since (a rewrite killed before it was renamed into place)
            if ours and (c.header or (complete and (c.files or c.dirs))):
                finish_listing(c, complete)
        finally:
            st = lstat_at(c.dirfd, LOCK)
            if ours and st is not None and st.st_ino == os.fstat(c.fd).st_ino:
                os.unlink(LOCK, dir_fd=c.dirfd)  # ours, and not a link planted since
            os.close(c.fd)
            os.close(c.dirfd)
            _remove_made(c.parent, c.created)
            os.close(c.parent)


def release_all(complete: bool = True) -> None:
    """Release every claim this process holds (the CLI calls it before it exits)."""
    for c in reversed(held_claims()):
        c.depth = 1
        try:
            release(c.root, complete)
        except ResultsError:
            if complete:
                raise


atexit.register(release_all, False)
