"""Making a result directory ready for a writer, before computing: refusals, ``--force``
and ``--resume``.

- A directory that holds anything is refused unless ``force`` (or a sweep's ``--resume``),
  saying what it holds and what works: an hour of results must not be replaced by a typo.
- ``force`` removes exactly what the listing names (:mod:`fpijax.io._removal`); a directory
  with entries but no listing (the user's own folder) is refused even with ``force``. The
  user's files beside fpijax's stay, and a writer never replaces a file it did not list.
- Every refusal (a planted link, an untrusted nested listing, a user's file with a name the
  writer produces) comes before the first removal, and leaves the directory as it was.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from fpijax._errors import DirectoryWarning, ResultsError, describe
from fpijax.io._claim import claim, held, release
from fpijax.io._listing import (
    LISTING,
    Listing,
    append_records,
    entries_at,
    read_listing_at,
    remove_stale_temporaries,
)
from fpijax.io._reading import entries_text, entry_kind, list_folder
from fpijax.io._removal import plan_removal, remove_steps
from fpijax.io._safe_paths import TEMPORARY, check_own, foreign, kind_at, lstat_at, open_root

RUN_FILES = ("summary.json", "traces.npz", "config.yaml")
SWEEP_FILES = ("summary.npz", "summary.csv", "manifest.json")
_SWEEP_ENTRIES = ("chunks", *SWEEP_FILES)  # what --resume adopts without a listing
_CHUNK_NAMES = re.compile(r"^(?:plan\.json|\d+-\d+\.(?:npz|json))$")
_RESULTS = {"summary.json": "a run (summary.json)", "sensitivity.json": "a sensitivity result",
            "identify.json": "an identify result", "gsa.json": "a gsa result",
            "rank.json": "a rank result"}


def is_empty(out: str | Path) -> bool:
    """Whether ``out`` is missing or holds nothing but fpijax's lock and listing."""
    c = held(out)
    if c is not None:
        return not entries_at(c.dirfd)
    if not Path(out).is_dir():
        return True
    fd = open_root(Path(out))
    try:
        return not entries_at(fd)
    finally:
        os.close(fd)


def _what(root: Path, dirfd: int, entries: list[str], listing: Listing | None) -> str:
    """What a directory holds, in words, for a refusal."""
    if "manifest.json" in entries:
        return "a finished sweep (manifest.json)"
    if kind_at(dirfd, "chunks/plan.json", root) == "file":
        return "an interrupted sweep (chunks/plan.json)"
    for name, what in _RESULTS.items():
        if name in entries:
            return what
    if listing is not None and listing.command:
        unfinished = "" if listing.complete else "unfinished "
        return f"the files of an {unfinished}fpijax {listing.command}"
    return entries_text(entries)


def prepare_directory(out, force: bool, keep: tuple[str, ...] = (), *, command: str | None = None,
                      resume: bool = False, produces: tuple[str, ...] = ()) -> None:
    """Claim ``out`` and make it ready for a writer, before computing; the claim stays held
    (the writer releases it), except on a refusal, which leaves nothing behind.

    **Arguments:**

    - `out`: the result directory: taken as it is if empty or missing, else refused unless
        `force` or `resume`, saying what it holds and what works.
    - `force`: remove what its listing names (nothing without one); the user's files stay.
    - `keep`: top-level names whose listed files stay under `force`.
    - `command`: the writer, named in the lock, the listing and the refusals.
    - `resume`: keep what is there, for a sweep's ``--resume``.
    - `produces`: the top-level names the writer will write (a user's file there: refused).
    """
    if not isinstance(force, (bool, np.bool_)):
        raise ResultsError(f"force: got {describe(force)}; allowed: True or False")
    root = claim(out, command)
    c = held(root)
    try:
        _prepare(root, c, bool(force), keep, command or c.command, resume, produces)
        c.prepared = True
    except BaseException:
        release(root, complete=False)
        raise


def _prepare(root, c, force, keep, command, resume, produces) -> None:
    check_own(lstat_at(c.dirfd, LISTING), root / LISTING)  # appended to in place
    remove_stale_temporaries(c.dirfd)
    entries = entries_at(c.dirfd)
    listing = read_listing_at(c.dirfd, root)
    theirs = listing or Listing()
    files, dirs = c.files | theirs.files, c.dirs | theirs.dirs
    ours = {r.split("/")[0] for r in files | dirs}
    for name in entries:  # fpijax's names must hold fpijax's files, not links out
        if (name in ours or name in produces) and kind_at(c.dirfd, name, root) == "link":
            raise foreign(root / name, "a symbolic link or special file")
    if not entries:
        if listing is not None and not c.header:
            os.unlink(LISTING, dir_fd=c.dirfd)  # lists nothing that is still there
        return
    clash = [n for n in produces if n in entries and n not in ours]
    if resume:  # a produced file fpijax did not list would be refused after computing
        clash = [n for n in clash if kind_at(c.dirfd, n, root) == "file"]
        if clash and listing is not None:
            raise ResultsError(_clash(root, clash))
        c.files, c.dirs = files, dirs
        return
    if not force:
        raise ResultsError(_refusal(root, c.dirfd, command, entries, listing))
    unlisted = [e for e in entries if e not in ours and not _ours_tmp(e, ours)]
    if listing is None and not c.header and unlisted == entries and not c.prepared:
        raise ResultsError(
            f"{root} holds {entries_text(entries)} that fpijax did not write (there is no "
            f"{LISTING} naming fpijax's files); fpijax never deletes files it did not "
            "write, not even with --force: choose another --out, or empty the directory yourself"
        )
    if clash:
        raise ResultsError(_clash(root, clash))
    remove_steps(c.dirfd, root, plan_removal(c.dirfd, root, files, dirs, keep))
    if not c.header and kind_at(c.dirfd, LISTING, root) == "file":
        os.unlink(LISTING, dir_fd=c.dirfd)
    c.files = {f for f in files if f.split("/")[0] in keep}
    c.dirs = {d for d in dirs if d.split("/")[0] in keep}
    if c.files or c.dirs:
        append_records(c, [*({"dir": d} for d in sorted(c.dirs)),
                           *({"file": f} for f in sorted(c.files))])
    kept = {r.split("/")[0] for r in c.files | c.dirs}
    users = [e for e in entries_at(c.dirfd) if e not in kept]
    if users and not c.prepared:
        warnings.warn(
            f"{root}: --force left {entries_text(users)} in place: "
            f"{'it is, or holds,' if len(users) == 1 else 'they are, or hold,'} files "
            "fpijax did not write",
            DirectoryWarning,
            stacklevel=3,
        )


def _clash(root: Path, clash: list[str]) -> str:
    return (
        f"{root} holds {', '.join(clash)}, which fpijax did not write (it is not in "
        f"{LISTING}); fpijax does not replace it: move it away, or choose another --out"
    )


def _ours_tmp(name: str, ours: set[str]) -> bool:
    m = TEMPORARY.match(name)
    return bool(m) and m["name"] in ours


def _refusal(root: Path, dirfd: int, command: str, entries: list[str], listing) -> str:
    what = _what(root, dirfd, entries, listing)
    interrupted = command == "sweep" and "manifest.json" not in entries and (
        kind_at(dirfd, "chunks/plan.json", root) == "file")
    resume = "pass --resume to continue it (with the same config and --set overrides)"
    if listing is None:
        unlisted = (
            f"no {LISTING} lists it as fpijax's (results of an older fpijax have none), so "
            "fpijax will not delete it, not even with --force"
        )
        if interrupted:
            return f"{root} already holds {what}; {resume}, or choose another --out ({unlisted})"
        return (f"{root} already holds {what}, and {unlisted}; choose another --out, or empty "
                "the directory yourself")
    if interrupted:
        return (f"{root} already holds {what}; {resume}, --force to start over, or choose "
                "another --out")
    return (f"{root} already holds {what}; pass --force to replace it (fpijax removes only the "
            f"files its {LISTING} names), or choose another --out")


def adopt_sweep(out: str | Path) -> None:
    """For ``--resume`` of a sweep written without a listing: enter its chunk files (the
    names fpijax gives them, nothing else of chunks/) and its sweep outputs in the listing
    of this process's claim (the resume has checked them). Nothing without a claim."""
    root, c = Path(os.path.abspath(out)), held(out)
    if c is None:
        return
    records = []
    for name in _SWEEP_ENTRIES:
        kind = kind_at(c.dirfd, name, root)
        if kind == "link":
            raise foreign(root / name, "a symbolic link or special file")
        found = [name] if kind == "file" else []
        if kind == "dir":
            if name not in c.dirs:
                c.dirs.add(name)
                records.append({"dir": name})
            found = [f"{name}/{q}" for q in list_folder(root, name)
                     if _CHUNK_NAMES.match(q) and entry_kind(root, f"{name}/{q}") == "file"]
        for rel in found:
            if rel not in c.files:
                c.files.add(rel)
                records.append({"file": rel})
    if records:
        append_records(c, records)


@contextmanager
def result_directory(out, force: bool = False, *, command: str | None = None,
                     keep: tuple[str, ...] = (), produces: tuple[str, ...] = ()) -> Iterator[Path]:
    """``with result_directory(out, force) as out: write...``: :func:`prepare_directory`
    on entry, :func:`~fpijax.io._claim.release` on exit (the listing marked complete only
    without an exception). What every writer of a result directory uses."""
    prepare_directory(out, force, keep, command=command, produces=produces)
    ok = False
    try:
        yield Path(out)
        ok = True
    finally:
        release(out, complete=ok)
