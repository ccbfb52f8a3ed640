"""Removing what fpijax wrote, and nothing else.

Why: ``--force`` and a resume's clean-up remove files in a directory that may also hold the
user's own files, links planted by someone else, or a nested result directory another
process is writing. So fpijax removes only the files and folders its listing names
(outside a claim: the names the caller recognises), with the temporaries a killed write
left of them; never a tree (``shutil.rmtree`` would take the user's files with it). The
whole removal is planned, and every refusal raised, before the first removal; a step whose
target changed since (a link planted, a folder replaced) is skipped.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path

from fpijax._errors import DirectoryWarning, ResultsError
from fpijax.io._held_claims import find_claim, located
from fpijax.io._listing import LISTING, read_listing_at
from fpijax.io._lock import LOCK, is_locked_at
from fpijax.io._reading import entries_text, entry_kind, list_folder
from fpijax.io._safe_paths import TEMPORARY, foreign, kind_at, rel_parts, walk


def plan_removal(dirfd: int, root: Path, files: set[str], dirs: set[str], keep=(),
                 prefix="") -> list:
    """The ("file", rel) and ("dir", rel) steps that remove the listed ``files`` and
    (emptied) ``dirs`` below ``dirfd`` (``root`` is its path), but those under ``keep``.
    Raises before any removal: LinkError for a link on the way, ResultsError for a nested
    result directory that cannot be trusted or that another process is writing."""
    steps: list[tuple[str, str]] = []
    by_folder: dict[str, set[str]] = {}
    for rel in files:
        if rel.split("/")[0] not in keep:
            folder, _, name = rel.rpartition("/")
            by_folder.setdefault(folder, set()).add(name)
    for folder in sorted(by_folder, reverse=True):
        try:
            pfd = walk(dirfd, rel_parts(folder), root)
        except (FileNotFoundError, NotADirectoryError):
            continue  # gone, or a file now: nothing of fpijax's is there
        try:
            at = (folder + "/") if folder else ""
            for name in sorted(by_folder[folder], reverse=True):
                kind = kind_at(pfd, name, root)
                if kind == "link":
                    raise foreign(root / f"{at}{name}", "a symbolic link or special file")
                if kind == "file":
                    steps.append(("file", prefix + at + name))
            for other in sorted(os.listdir(pfd)):  # the temporaries of a killed write
                m = TEMPORARY.match(other)
                if m and m["name"] in by_folder[folder] and kind_at(pfd, other, root) == "file":
                    steps.append(("file", prefix + at + other))
        finally:
            os.close(pfd)
    for rel in sorted(dirs, key=lambda r: r.count("/"), reverse=True):
        if rel.split("/")[0] in keep:
            continue
        try:
            dfd = walk(dirfd, rel_parts(rel), root)
        except (FileNotFoundError, NotADirectoryError):
            continue
        try:
            nested = read_listing_at(dfd, root / rel)
            if nested is not None:  # a result directory fpijax wrote inside this one
                if is_locked_at(dfd):
                    raise ResultsError(
                        f"{root / rel} is being written by another fpijax process; wait until "
                        "it finishes, or choose another --out"
                    )
                steps += plan_removal(dfd, root / rel, nested.files, nested.dirs, (),
                                      f"{prefix}{rel}/")
                steps.append(("file", f"{prefix}{rel}/{LISTING}"))
            if kind_at(dfd, LOCK, root) == "file" and not is_locked_at(dfd):
                steps.append(("file", f"{prefix}{rel}/{LOCK}"))
        finally:
            os.close(dfd)
        steps.append(("dir", prefix + rel))
    return steps


def remove_steps(dirfd: int, root: Path, steps: list) -> set[str]:
    """Carry out :func:`plan_removal`'s steps; returns the rels removed. Anything that
    changed since (a link planted, a folder replaced, a folder holding the user's files)
    is left as it is."""
    done = set()
    for kind, rel in steps:
        parts = rel_parts(rel)
        try:
            pfd = walk(dirfd, parts[:-1], root)
        except (OSError, ResultsError):
            continue
        try:
            if kind == "dir":
                os.rmdir(parts[-1], dir_fd=pfd)
            elif kind_at(pfd, parts[-1], root) == "file":
                os.unlink(parts[-1], dir_fd=pfd)
            else:
                continue
            done.add(rel)
        except OSError:
            pass
        finally:
            os.close(pfd)
    return done


def _chosen(c, here: str, names: Iterable[str], ours: Callable[[str], bool]) -> set[str]:
    """Of ``here/name`` for ``names``: those fpijax wrote (listed in the claim ``c``, a
    temporary counting as its file; without a claim, the names ``ours`` accepts)."""
    out = set()
    for name in names:
        m = TEMPORARY.match(name)
        base = m["name"] if m else name
        listed = (f"{here}/{base}" if here else base) in c.files if c is not None else None
        if listed or (c is None and ours(base)):
            out.add(f"{here}/{name}" if here else name)
    return out


def remove_written(root: str | Path, rel: str, ours: Callable[[str], bool]) -> list[str]:
    """Remove folder ``root/rel``'s files that fpijax wrote (listed in the claim holding
    it, else named as ``ours`` accepts), their temporaries, then the folder if that empties
    it; no link followed (LinkError before any removal). Returns the names left (a
    DirectoryWarning names them)."""
    root = Path(os.path.abspath(root))
    if entry_kind(root, rel) != "dir":
        return []  # missing, or a file or link there: nothing of fpijax's, untouched
    with located(root / rel, root) as (fd, parts, c, top):
        here = "/".join(parts)
        files = _chosen(c, here, list_folder(root, rel), ours)
        dirs = {here} if c is None or here in c.dirs else set()
        done = remove_steps(fd, top, plan_removal(fd, top, files, dirs))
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
    """Whether fpijax wrote ``root/rel`` by the listing of the claim that holds it (a
    temporary counts as its file's); True outside a claim (the caller decides by name)."""
    found = find_claim(Path(os.path.abspath(root)) / rel)
    if found is None:
        return True
    c, r = found
    folder, _, name = r.rpartition("/")
    return bool(_chosen(c, folder, [name], lambda n: True))


def remove_files(root: str | Path, rels: Iterable[str], ours: Callable[[str], bool]) -> None:
    """Remove the files ``rels`` below ``root`` that fpijax wrote (listed in a claimed
    directory, else accepted by ``ours(name)``), and no other; no link followed, decided
    whole before the first removal (LinkError for a link or special file)."""
    root = Path(os.path.abspath(root))
    rels = sorted(set(rels))
    if not rels:
        return
    with located(root / rels[0], root) as (fd, parts, c, top):
        base = "/".join(parts[: len(parts) - len(rel_parts(rels[0]))])
        chosen = set()
        for rel in rels:
            full = f"{base}/{rel}" if base else rel
            folder, _, name = full.rpartition("/")
            chosen |= _chosen(c, folder, [name], ours)
        steps = []
        for f in sorted(chosen):
            kind = kind_at(fd, f, top)
            if kind == "link":
                raise foreign(top / f, "a symbolic link or special file")
            if kind == "file":
                steps.append(("file", f))
        remove_steps(fd, top, steps)
