"""The result directories this process holds, and the one holding a path.

A claim (:func:`fpijax.io._claim.claim`) keeps the descriptor of its root, opened once when
it was claimed: every file below it is reached from that descriptor, never from the path
looked up again, and the claim holding a path is found lexically (by its absolute path), so
an ``--out`` swapped for a link mid-run is never followed.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from fpijax.io._lock import still_ours
from fpijax.io._safe_paths import open_root, rel_parts


@dataclass
class Claim:
    """One result directory held by this process: its lock, its root and what it listed."""

    root: Path  # absolute, the registry key
    fd: int  # the lock file's
    dirfd: int  # root's: every file below it is reached from here
    command: str
    token: str
    depth: int = 1
    files: set[str] = field(default_factory=set)  # listed, relative POSIX paths
    dirs: set[str] = field(default_factory=set)
    created: list[str] = field(default_factory=list)  # folders made for it, innermost last
    parent: int | None = None  # the descriptor those folders are made in
    header: bool = False  # this claim's header line is in the listing
    prepared: bool = False  # prepare_directory has checked (and cleared) it

    def check(self) -> None:
        """Refuse (ResultsError) if another process took this directory's lock over."""
        still_ours(self.fd, self.token, self.root)


_CLAIMS: dict[Path, Claim] = {}


def held(path: str | Path) -> Claim | None:
    """The claim on the directory ``path`` (by its absolute path), or None."""
    return _CLAIMS.get(Path(os.path.abspath(path)))


def hold(claim: Claim) -> None:
    """Enter ``claim`` in the registry."""
    _CLAIMS[claim.root] = claim


def let_go(claim: Claim) -> None:
    """Take ``claim`` out of the registry."""
    _CLAIMS.pop(claim.root, None)


def held_claims() -> list[Claim]:
    """Every claim this process holds."""
    return list(_CLAIMS.values())


def find_claim(path: Path) -> tuple[Claim, str] | None:
    """The innermost claim holding ``path`` and the path relative to its root, found
    lexically (no link resolved: a link below a root must not lead out of it)."""
    p = Path(os.path.abspath(path))
    for top in [p, *p.parents]:
        if top in _CLAIMS and top != p:
            return _CLAIMS[top], p.relative_to(top).as_posix()
    return None


@contextmanager
def located(path: Path, root=None,
            make: bool = False) -> Iterator[tuple[int, list, Claim | None, Path]]:
    """(descriptor, parts below it, claim or None, its path) to reach ``path`` from without
    following a link: the claim that holds it, else ``root`` if it lies under it, else its
    own folder (made if ``make``). The descriptor is closed on exit."""
    path = Path(os.path.abspath(path))
    found = find_claim(path)
    if found is not None:
        c, rel = found
        fd, parts, top = os.dup(c.dirfd), rel_parts(rel), c.root
    else:
        c, top = None, Path(os.path.abspath(root)) if root is not None else None
        if top is None or not path.is_relative_to(top) or path == top:
            top = path.parent
        parts = list(path.relative_to(top).parts)
        if make:
            top.mkdir(parents=True, exist_ok=True)
        fd = open_root(top)
    try:
        yield fd, parts, c, top
    finally:
        os.close(fd)
