"""Removing what fpijax wrote, and nothing else.

Why: ``--force`` and a resume's clean-up remove files in a directory that may also hold the
user's own files, links planted by someone else (issue 19), or a nested result directory
another process is writing. So fpijax removes only the files and folders its listing names
(outside a claim: the names the caller recognises), with the temporaries a killed write
left of them; no tree removals. The whole removal is planned, and every refusal (a link or
special file where a listed file is expected, a nested listing that cannot be trusted, a
nested directory whose lock is held) raised, before the first removal; a step whose target
changed since (a link planted, a folder replaced) is skipped.
"""

from __future__ import annotations

import os
import stat
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path

from fpijax._errors import DirectoryWarning, ResultsError
from fpijax._filekind import file_kind
from fpijax.io._held_claims import find_claim, located
from fpijax.io._listing import LISTING, read_listing_at
from fpijax.io._lock import LOCK, is_locked_at
from fpijax.io._reading import entries_text, entry_kind, list_folder
from fpijax.io._safe_paths import foreign, lstat_at, rel_parts, walk
from fpijax.io._temporaries import TEMPORARY


def plan_removal(
    dirfd: int,
    root: Path,
    files: set[str],
    dirs: set[str],
    keep: tuple[str, ...] = (),
    prefix: str = "",
) -> list[tuple[str, str]]:
    """What removing the listed ``files`` and (emptied) ``dirs`` below ``dirfd`` takes.

    **Arguments:**

    - `dirfd`: a descriptor of `root`.
    - `root`: the folder the paths are relative to, for messages.
    - `files`, `dirs`: relative POSIX paths of the files and folders to remove.
    - `keep`: top-level names whose files and folders stay.
    - `prefix`: prepended to each step's path (for a nested result directory).

    **Returns:**

    ("file", rel) and ("dir", rel) steps in order, rels relative to `dirfd`. Raises (before
    anything is removed) LinkError where a listed file or folder, or one on the way, is a
    link or special file, and ResultsError for a nested result directory whose listing
    cannot be trusted or that another process is writing.
    """
    kept = lambda rel: rel.split("/")[0] in keep  # noqa: E731
    steps: list[tuple[str, str]] = []
    by_folder: dict[str, set[str]] = {}
    for rel in files:
        if not kept(rel):
            folder, _, name = rel.rpartition("/")
            by_folder.setdefault(folder, set()).add(name)
    for folder in sorted(by_folder, reverse=True):
        names = by_folder[folder]
        at = lambda n: prefix + (f"{folder}/{n}" if folder else n)  # noqa: B023, E731
        try:
            pfd = walk(dirfd, rel_parts(folder), root)
        except (FileNotFoundError, NotADirectoryError):
            continue  # the folder is gone, or is a file now: nothing of fpijax's is there
        try:
            for name in sorted(names, reverse=True):
                st = lstat_at(pfd, name)
                if st is not None:
                    if stat.S_ISREG(st.st_mode):
                        steps.append(("file", at(name)))
                    elif not stat.S_ISDIR(st.st_mode):
                        raise foreign(root / at(name)[len(prefix) :], file_kind(st.st_mode))
            for other in os.listdir(pfd):  # the temporaries of a write that was killed
                m = TEMPORARY.match(other)
                if m and m["name"] in names:
                    st = lstat_at(pfd, other)
                    if st is not None and stat.S_ISREG(st.st_mode):
                        steps.append(("file", at(other)))
        finally:
            os.close(pfd)
    for rel in sorted(dirs, key=lambda r: r.count("/"), reverse=True):
        if kept(rel):
            continue
        try:
            dfd = walk(dirfd, rel_parts(rel), root)
        except (FileNotFoundError, NotADirectoryError):
            continue
        try:
            here = root / rel
            nested = read_listing_at(dfd, here)
            if nested is not None:  # a result directory fpijax wrote inside this one
                if is_locked_at(dfd):
                    raise ResultsError(
                        f"{here} is being written by another fpijax process; wait until it "
                        "finishes, or choose another --out"
                    )
                steps += plan_removal(dfd, here, nested.files, nested.dirs, (), f"{prefix}{rel}/")
                steps.append(("file", f"{prefix}{rel}/{LISTING}"))
            lock = lstat_at(dfd, LOCK)
            if lock is not None and stat.S_ISREG(lock.st_mode) and not is_locked_at(dfd):
                steps.append(("file", f"{prefix}{rel}/{LOCK}"))
        finally:
            os.close(dfd)
        steps.append(("dir", prefix + rel))
    return steps


def remove_steps(dirfd: int, root: Path, steps: list[tuple[str, str]]) -> set[str]:
    """Carry out :func:`plan_removal`'s steps; returns the rels removed. Anything that
    changed since (a link planted, a folder replaced) is left as it is."""
    done = set()
    for kind, rel in steps:
        parts = rel_parts(rel)
        try:
            pfd = walk(dirfd, parts[:-1], root)
        except (OSError, ResultsError):
            continue
        try:
            if kind == "file":
                st = lstat_at(pfd, parts[-1])
                if st is not None and stat.S_ISREG(st.st_mode):
                    os.unlink(parts[-1], dir_fd=pfd)
                    done.add(rel)
            else:
                os.rmdir(parts[-1], dir_fd=pfd)
                done.add(rel)
        except OSError:
            pass  # a folder that holds files fpijax did not write: they stay
        finally:
            os.close(pfd)
    return done


def remove_written(root: str | Path, rel: str, ours: Callable[[str], bool]) -> list[str]:
    """Remove folder ``root/rel``'s files that fpijax wrote, their temporaries, then the
    folder if that empties it.

    Inside a claimed directory "fpijax wrote" means the listing names it; outside one (a
    library caller without a claim), a name ``ours`` accepts. Nothing else is removed, and
    no link is followed (LinkError, before any removal, for one where a file is expected).

    **Arguments:**

    - `root`: the result directory.
    - `rel`: the folder below it.
    - `ours`: outside a claim, whether a file name is one fpijax gives.

    **Returns:**

    The names left in the folder (a DirectoryWarning names them).
    """
    root = Path(os.path.abspath(root))
    if entry_kind(root, rel) != "dir":
        return []  # missing, or a file or link there: nothing of fpijax's to remove, untouched
    with located(root / rel, root) as (fd, parts, c, top):
        try:
            dfd = walk(fd, parts, top)
        except (FileNotFoundError, NotADirectoryError):
            return []
        try:
            names = os.listdir(dfd)
        finally:
            os.close(dfd)
        here = "/".join(parts)
        if c is not None:
            files = {f for f in c.files if f.startswith(here + "/")}
            files = {f for f in files if "/" not in f[len(here) + 1 :]}
            dirs = {here} if here in c.dirs else set()
        else:
            files = {f"{here}/{n}" for n in names if ours(n)}
            dirs = {here}
        steps = plan_removal(fd, top, files, dirs)
        done = remove_steps(fd, top, steps)
        if c is not None:
            c.files -= done
            c.dirs -= done
        left = list_folder(root, rel) if here not in done else []
    if left:
        warnings.warn(
            f"{root / rel}: left in place, with {entries_text(left)} that fpijax did not write",
            DirectoryWarning,
            stacklevel=2,
        )
    return left


def owned(root: str | Path, rel: str) -> bool:
    """Whether fpijax wrote ``root/rel``, by the listing of the claim that holds it (a
    temporary counts as its file's); True outside a claim (the caller decides by name)."""
    found = find_claim(Path(os.path.abspath(root)) / rel)
    if found is None:
        return True
    c, r = found
    folder, _, name = r.rpartition("/")
    m = TEMPORARY.match(name)
    if m:
        r = f"{folder}/{m['name']}" if folder else m["name"]
    return r in c.files


def remove_files(root: str | Path, rels: Iterable[str], ours: Callable[[str], bool]) -> None:
    """Remove the files ``rels`` below ``root`` that fpijax wrote, and no other.

    "fpijax wrote" means listed in a claimed directory, else accepted by ``ours(name)``. No
    link is followed; the removal is decided whole before the first one (LinkError for a
    link or special file).

    **Arguments:**

    - `root`: the result directory.
    - `rels`: relative POSIX paths of the files.
    - `ours`: outside a claim, whether a file name is one fpijax gives.

    **Returns:**

    None.
    """
    root = Path(os.path.abspath(root))
    rels = sorted(set(rels))
    if not rels:
        return
    with located(root / rels[0], root) as (fd, parts, c, top):
        base = "/".join(parts[: len(parts) - len(rel_parts(rels[0]))])
        chosen = set()
        for rel in rels:
            full = f"{base}/{rel}" if base else rel
            name = rel_parts(rel)[-1]
            m = TEMPORARY.match(name)
            if c is not None:
                listed = full in c.files
                if m:
                    listed = "/".join([*rel_parts(full)[:-1], m["name"]]) in c.files
                if not listed:
                    continue
            elif not ours(m["name"] if m else name):
                continue
            chosen.add(full)
        steps = []
        for full in sorted(chosen):
            fparts = rel_parts(full)
            try:
                pfd = walk(fd, fparts[:-1], top)
            except (FileNotFoundError, NotADirectoryError):
                continue
            try:
                st = lstat_at(pfd, fparts[-1])
            finally:
                os.close(pfd)
            if st is None or stat.S_ISDIR(st.st_mode):
                continue
            if not stat.S_ISREG(st.st_mode):
                raise foreign(top / full, file_kind(st.st_mode))
            steps.append(("file", full))
        remove_steps(fd, top, steps)
