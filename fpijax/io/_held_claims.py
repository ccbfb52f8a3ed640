"""The result directories this process holds, and how a path is found below one.

A claim (:func:`fpijax.io._claim.claim`) is kept here with the descriptor of its root, opened
once when it was claimed: every file below it is reached from that descriptor, never from a
path looked up again. Why: a folder on the way swapped for a link after the claim (a
planted symlink) must not redirect a write out of the directory, so the claim holding a
path is found lexically (no link is resolved to find it).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from fpijax.io._safe_paths import open_root, rel_parts


@dataclass
class Claim:
    """One result directory held by this process: its lock, its root and what it listed."""

    root: Path  # absolute
    real: str  # os.path.realpath(root), the registry key
    fd: int  # the lock file's
    dirfd: int  # root's: every file below it is reached from here
    command: str
    depth: int = 1
    files: set[str] = field(default_factory=set)  # listed, relative POSIX paths
    dirs: set[str] = field(default_factory=set)
    created: list[Path] = field(default_factory=list)  # folders this claim made, outermost first
    header: bool = False  # this session's header line is in the listing
    prepared: bool = False  # prepare_directory has checked (and cleared) it for this claim


_CLAIMS: dict[str, Claim] = {}


def held(path: str | Path) -> Claim | None:
    """The claim on the directory ``path`` (by its real path), or None if none is held."""
    return _CLAIMS.get(os.path.realpath(path))


def hold(claim: Claim) -> None:
    """Enter ``claim`` in the registry."""
    _CLAIMS[claim.real] = claim


def let_go(claim: Claim) -> None:
    """Take ``claim`` out of the registry."""
    del _CLAIMS[claim.real]


def held_claims() -> list[Claim]:
    """Every claim this process holds."""
    return list(_CLAIMS.values())


def find_claim(path: Path) -> tuple[Claim, str] | None:
    """The innermost claim holding ``path`` and the path relative to its root, found
    lexically (no link resolved: a link below a root must not lead out of it)."""
    p = os.path.abspath(path)
    best, best_len, best_rel = None, -1, ""
    for c in _CLAIMS.values():
        for top in {str(c.root), c.real}:
            if p.startswith(top + os.sep) and len(top) > best_len:
                best, best_len, best_rel = c, len(top), p[len(top) + 1 :]
    if best is None:
        return None
    return best, Path(best_rel).as_posix()


@contextmanager
def located(
    path: Path, root: str | Path | None = None, make: bool = False
) -> Iterator[tuple[int, list[str], Claim | None, Path]]:
    """Where to reach ``path`` from, without following a link below its top.

    **Arguments:**

    - `path`: the file or folder to reach.
    - `root`: outside a claim, the folder to reach it from if `path` lies under it (else
        its own folder).
    - `make`: create that folder (the user's path, outside any claim) if it is missing.

    **Returns:**

    A context manager yielding (descriptor, parts below it, claim or None, its path): below
    the claim that holds `path` (found lexically), else below `root`, else below its own
    folder. The descriptor is closed on exit.
    """
    path = Path(os.path.abspath(path))
    found = find_claim(path)
    if found is not None:
        c, rel = found
        fd, parts, top = os.dup(c.dirfd), rel_parts(rel), c.root
    else:
        c = None
        top = Path(os.path.abspath(root)) if root is not None else None
        if top is None or not path.is_relative_to(top):
            top = path.parent
        parts = list(path.relative_to(top).parts)
        if make:
            top.mkdir(parents=True, exist_ok=True)
        fd = open_root(top)
    try:
        yield fd, parts, c, top
    finally:
        os.close(fd)
