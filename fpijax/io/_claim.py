"""Claiming a result directory for writing, and giving it back.

A claim creates the directory (and its parents), takes its lock (:mod:`fpijax.io._lock`),
and from then on enters each file and folder this process writes there in the directory's
listing (:mod:`fpijax.io._listing`) before writing it. Its root is opened once, here
(following the ``--out`` path the user gave), and every file below it is reached from that
descriptor without following a link (:mod:`fpijax.io._safe_paths`).

Why, for killed processes and concurrent writers: the release rewrites the listing to what
is there and removes the lock; a process that is killed never releases, but the kernel
drops its flock, and its listing still names every file it may have made, so the next
writer can take the directory over and ``--force`` can clean it. At exit, the claims still
held are released as unfinished.
"""

from __future__ import annotations

import atexit
import os
from pathlib import Path

from fpijax._errors import ResultsError
from fpijax.io._held_claims import Claim, find_claim, held, held_claims, hold, let_go
from fpijax.io._listing import append_records, finish_listing
from fpijax.io._lock import LOCK, take_lock
from fpijax.io._os_errors import os_reason
from fpijax.io._safe_paths import lstat_at, open_root, rel_parts, walk
from fpijax.io._targets import checked_path, missing_folders

# The command named in lock files and listings when a writer does not name one (the CLI
# sets it to its subcommand with set_default_command).
_DEFAULT_COMMAND = ["fpijax"]


def set_default_command(command: str) -> None:
    """Name the writer in lock files and listings (the CLI sets its subcommand)."""
    _DEFAULT_COMMAND[0] = str(command)


def claim(out: str | Path, command: str | None = None) -> Path:
    """Take ``out`` for writing: create it (and its parents), take its lock, and enter what
    this process writes there in its listing. Re-entrant within a process; each call needs
    a :func:`release`.

    **Arguments:**

    - `out`: the result directory.
    - `command`: the writer, named in the lock and the listing (default: the one
        :func:`set_default_command` set).

    **Returns:**

    The absolute path of `out`. Raises ResultsError (before anything is written) if `out`
    is a file, lies under one, cannot be written, or another process holds it.
    """
    command = command or _DEFAULT_COMMAND[0]
    root = Path(os.path.abspath(checked_path(out, "out")))
    key = os.path.realpath(root)
    existing = held(root)
    if existing is not None:
        existing.depth += 1
        return root
    parent = find_claim(root)
    created: list[Path] = []
    if parent is not None:  # a result folder inside a claimed one (points/…): no link followed
        pclaim, rel = parent
        parts = rel_parts(rel)

        def record(i):
            d = "/".join(parts[: i + 1])
            if d not in pclaim.dirs:
                pclaim.dirs.add(d)
                append_records(pclaim, [{"dir": d}])

        try:
            dirfd = walk(pclaim.dirfd, parts, pclaim.root, make=record)
        except OSError as exc:
            raise ResultsError(
                f"cannot create {root} ({os_reason(exc)}); choose another --out"
            ) from None
    else:
        missing = missing_folders(root)
        try:
            for d in missing:
                d.mkdir()
                created.append(d)
            dirfd = open_root(root)
        except OSError as exc:
            for d in reversed(created):
                _rmdir(d)
            raise ResultsError(
                f"cannot create {root} ({os_reason(exc)}); choose another --out"
            ) from None
    try:
        fd = take_lock(dirfd, root, command)
    except BaseException:
        os.close(dirfd)
        for d in reversed(created):
            _rmdir(d)
        raise
    hold(Claim(root, key, fd, dirfd, command, created=created))
    return root


def _rmdir(d: Path) -> None:
    try:
        d.rmdir()
    except OSError:
        pass


def release(out: str | Path, complete: bool = True) -> None:
    """Give back a :func:`claim`. The last release of a claim rewrites the listing to what is
    there (ending it with ``{"complete": true}`` if ``complete``), removes the lock, and
    removes the folders the claim created if they were left empty.

    **Arguments:**

    - `out`: the result directory.
    - `complete`: whether the writer finished.

    **Returns:**

    None.
    """
    c = held(os.path.abspath(out))
    if c is None:
        return
    c.depth -= 1
    if c.depth > 0:
        return
    let_go(c)
    try:
        if c.header:  # this claim wrote to the listing (else it is a previous writer's)
            finish_listing(c, complete)
    finally:
        try:
            st = lstat_at(c.dirfd, LOCK)
            if st is not None and st.st_ino == os.fstat(c.fd).st_ino:
                os.unlink(LOCK, dir_fd=c.dirfd)  # ours, and not a link planted since
        except OSError:
            pass
        finally:
            os.close(c.fd)
            os.close(c.dirfd)
        for d in reversed(c.created):
            _rmdir(d)


def release_all(complete: bool = True) -> None:
    """Release every claim this process holds (the CLI calls it before it exits)."""
    for c in held_claims():
        c.depth = 1
        release(c.root, complete)


atexit.register(release_all, False)
