"""Making a result directory ready for a writer, before computing: refusals, ``--force``
and ``--resume``.

- A directory that holds anything is refused unless ``force`` (or a sweep's ``--resume``),
  saying what it holds and what works. Why: an hour of results must not be replaced by a
  typo in ``--out``.
- ``force`` removes exactly the files and folders that the listing names, never another
  one (:mod:`fpijax.io._removal`); a directory with entries but no listing (the user's own
  folder, or results of an fpijax without listings) is refused even with ``force``. Files
  of the user's beside fpijax's stay, and a writer never replaces a file it did not list.
- Everything that could refuse (a planted link, a nested listing that cannot be trusted, a
  user's file with a name the writer produces) is decided before the first removal, so a
  refusal leaves the directory as it was.
"""

from __future__ import annotations

import os
import re
import stat
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from fpijax._errors import DirectoryWarning, ResultsError, describe
from fpijax._filekind import file_kind
from fpijax.io._claim import claim, release
from fpijax.io._held_claims import held
from fpijax.io._listing import LISTING, Listing, append_records, entries_at, read_listing_at
from fpijax.io._reading import entries_text, entry_kind, list_folder
from fpijax.io._removal import plan_removal, remove_steps
from fpijax.io._safe_paths import check_own_file, exists_at, foreign, lstat_at, open_root
from fpijax.io._temporaries import TEMPORARY

# The files each writer produces (checked for clashes with a user's files before computing).
RUN_FILES = ("summary.json", "traces.npz", "config.yaml")
SWEEP_FILES = ("summary.npz", "summary.csv", "manifest.json")
# What a sweep's --resume may adopt in a directory written without a listing, and the
# names of the files of chunks/ (fpijax.io._resume) it adopts.
_SWEEP_ENTRIES = ("chunks", *SWEEP_FILES)
_CHUNK_NAMES = re.compile(r"^(?:plan\.json|\d+-\d+\.(?:npz|json))$")


def _entries(root: Path) -> list[str]:
    """Names in ``root`` other than the lock and the listing."""
    c = held(root)
    if c is not None:
        return entries_at(c.dirfd)
    if not root.is_dir():
        return []
    fd = open_root(root)
    try:
        return entries_at(fd)
    finally:
        os.close(fd)


def is_empty(out: str | Path) -> bool:
    """Whether ``out`` is missing or holds nothing but fpijax's lock and listing."""
    return not _entries(Path(os.path.abspath(out)))


def _what(root: Path, dirfd: int, entries: list[str], listing: Listing | None) -> str:
    """What a directory holds, in words, for a refusal."""
    names = set(entries)
    if "manifest.json" in names:
        return "a finished sweep (manifest.json)"
    if exists_at(dirfd, "chunks/plan.json", root):
        return "an interrupted sweep (chunks/plan.json)"
    for name, what in (
        ("summary.json", "a run (summary.json)"),
        ("sensitivity.json", "a sensitivity result"),
        ("identify.json", "an identify result"),
        ("gsa.json", "a gsa result"),
        ("rank.json", "a rank result"),
    ):
        if name in names:
            return what
    if listing is not None and listing.command:
        state = "" if listing.complete else "unfinished "
        return f"the files of an {state}fpijax {listing.command}"
    return entries_text(entries)


def prepare_directory(
    out: str | Path,
    force: bool,
    keep: tuple[str, ...] = (),
    *,
    command: str | None = None,
    resume: bool = False,
    produces: tuple[str, ...] = (),
) -> None:
    """Claim ``out`` (:func:`~fpijax.io._claim.claim`) and make it ready for a writer,
    before computing.

    - An empty (or missing) directory is taken as it is.
    - A directory that holds anything is refused unless ``force`` or ``resume``; the message
      says what it holds and what works (``--resume`` only for a sweep's interrupted run).
    - ``force`` removes the files and folders that the directory's listing names (except
      under ``keep``), and nothing else. Without a listing it is refused: fpijax cannot tell
      its own files from the user's. Files of the user's beside a listing stay, with a
      warning; if one of them has the name of a file the writer ``produces``, it is refused.
    - ``resume`` keeps everything, and the listing goes on from where it was; a file of the
      user's with a name the writer ``produces`` is refused (when there is a listing).
    - A link or special file at a name the listing names or the writer produces is refused
      (:class:`~fpijax._errors.LinkError`). Every refusal comes before the first removal.

    The claim stays held: the writer calls :func:`~fpijax.io._claim.release` when done (or
    the process's exit releases it). On a refusal the claim is released here.

    **Arguments:**

    - `out`: the result directory.
    - `force`: remove what fpijax wrote there before.
    - `keep`: top-level names whose listed files stay under ``force``.
    - `command`: the writer, named in the lock, the listing and the refusals.
    - `resume`: keep what is there, for a sweep's ``--resume``.
    - `produces`: the top-level names the writer will write.

    **Returns:**

    None. ResultsError (exit 2) on a refusal.
    """
    if not isinstance(force, (bool, np.bool_)):
        raise ResultsError(f"force: got {describe(force)}; allowed: True or False")
    root = claim(out, command)
    c = held(root)
    command = command or c.command
    try:
        _prepare(root, c, bool(force), keep, command, resume, produces)
        c.prepared = True
    except BaseException:
        release(root, complete=False)
        raise


def _prepare(root, c, force, keep, command, resume, produces) -> None:
    entries = entries_at(c.dirfd)
    check_own_file(c.dirfd, LISTING, root / LISTING)  # appended to in place: refused now, not later
    listing = read_listing_at(c.dirfd, root)
    theirs = Listing() if listing is None else listing
    listed_files, listed_dirs = c.files | theirs.files, c.dirs | theirs.dirs
    ours = {f.split("/")[0] for f in listed_files} | {d.split("/")[0] for d in listed_dirs}
    for name in entries:  # fpijax's names must hold fpijax's files, not links out
        if name in ours or name in produces:
            st = lstat_at(c.dirfd, name)
            if st is not None and not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
                raise foreign(root / name, file_kind(st.st_mode))
    if not entries:
        if listing is not None and not c.header:
            os.unlink(LISTING, dir_fd=c.dirfd)  # lists nothing that is still there
        return
    if resume:
        # A produced file fpijax did not list would be refused when written, after
        # computing: refuse it now. (A folder of the user's at a produced name, chunks/
        # say, only gains fpijax's files, which are removed again; the user's stay.)
        clash = [
            n
            for n in produces
            if n in entries and n not in ours and _entry_is(c.dirfd, n, stat.S_ISREG)
        ]
        if clash and listing is not None:
            raise ResultsError(_clash(root, clash))
        c.files |= theirs.files
        c.dirs |= theirs.dirs
        return
    if not force:
        raise ResultsError(_refusal(root, c.dirfd, command, entries, listing))
    unlisted = [e for e in entries if e not in ours and not _ours_tmp(e, ours)]
    if listing is None and not c.header and unlisted == entries and not c.prepared:
        raise ResultsError(
            f"{root} holds {entries_text(entries)} that fpijax did not write (there is no "
            f"{LISTING} naming fpijax's files); fpijax never deletes files it did not "
            "write, not even with --force: choose another --out, or empty the directory "
            "yourself"
        )
    kept_files = {f for f in listed_files if f.split("/")[0] in keep}
    kept_dirs = {d for d in listed_dirs if d.split("/")[0] in keep}
    kept_top = {f.split("/")[0] for f in kept_files} | {d.split("/")[0] for d in kept_dirs}
    # Decided before anything is removed: a produced name held by a file fpijax did not list.
    clash = [n for n in produces if n in entries and n not in ours]
    if clash:
        raise ResultsError(_clash(root, clash))
    steps = plan_removal(c.dirfd, root, listed_files, listed_dirs, keep)
    remove_steps(c.dirfd, root, steps)
    if not c.header:
        st = lstat_at(c.dirfd, LISTING)
        if st is not None and stat.S_ISREG(st.st_mode):
            os.unlink(LISTING, dir_fd=c.dirfd)
    c.files, c.dirs = set(), set()
    if kept_files or kept_dirs:
        c.files, c.dirs = kept_files, kept_dirs
        append_records(
            c,
            [*({"dir": d} for d in sorted(kept_dirs)), *({"file": f} for f in sorted(kept_files))],
        )
    left = entries_at(c.dirfd)
    users = [e for e in left if e not in kept_top]
    if users and not c.prepared:
        warnings.warn(
            f"{root}: --force left {entries_text(users)} in place: "
            f"{'it is, or holds,' if len(users) == 1 else 'they are, or hold,'} files "
            "fpijax did not write",
            DirectoryWarning,
            stacklevel=3,
        )


def _entry_is(dirfd: int, name: str, test: Callable[[int], bool]) -> bool:
    st = lstat_at(dirfd, name)
    return st is not None and test(st.st_mode)


def _clash(root: Path, clash: list[str]) -> str:
    return (
        f"{root} holds {', '.join(clash)}, which fpijax did not write (it is not in "
        f"{LISTING}); fpijax does not replace it: move it away, or choose another --out"
    )


def _ours_tmp(name: str, ours: set[str]) -> bool:
    m = TEMPORARY.match(name)
    return bool(m) and m["name"] in ours


def _refusal(
    root: Path, dirfd: int, command: str, entries: list[str], listing: Listing | None
) -> str:
    what = _what(root, dirfd, entries, listing)
    interrupted = exists_at(dirfd, "chunks/plan.json", root) and "manifest.json" not in entries
    resume = "pass --resume to continue it (with the same config and --set overrides)"
    if listing is None:
        unlisted = (
            f"no {LISTING} lists it as fpijax's (results of an older fpijax have none), so "
            "fpijax will not delete it, not even with --force"
        )
        if command == "sweep" and interrupted:
            return f"{root} already holds {what}; {resume}, or choose another --out ({unlisted})"
        return (
            f"{root} already holds {what}, and {unlisted}; choose another --out, or empty "
            "the directory yourself"
        )
    if command == "sweep" and interrupted:
        hint = f"{resume}, --force to start over, or choose another --out"
    else:
        hint = (
            f"pass --force to replace it (fpijax removes only the files its {LISTING} "
            "names), or choose another --out"
        )
    return f"{root} already holds {what}; {hint}"


def adopt_sweep(out: str | Path) -> None:
    """For ``--resume`` of a sweep written without a listing: enter its chunk files (the
    names fpijax gives them, nothing else of chunks/) and its sweep outputs in the listing
    of this process's claim (the resume has checked them).

    **Arguments:**

    - `out`: the sweep's result directory, claimed by this process.

    **Returns:**

    None (nothing is done without a claim).
    """
    root = Path(os.path.abspath(out))
    c = held(root)
    if c is None:
        return
    records = []
    for name in _SWEEP_ENTRIES:
        st = lstat_at(c.dirfd, name)
        if st is None:
            continue
        if stat.S_ISDIR(st.st_mode):
            if name not in c.dirs:
                c.dirs.add(name)
                records.append({"dir": name})
            for q in list_folder(root, name):
                rel = f"{name}/{q}"
                if _CHUNK_NAMES.match(q) and entry_kind(root, rel) == "file" and rel not in c.files:
                    c.files.add(rel)
                    records.append({"file": rel})
        elif stat.S_ISREG(st.st_mode) and name not in c.files:
            c.files.add(name)
            records.append({"file": name})
        elif not stat.S_ISREG(st.st_mode):
            raise foreign(root / name, file_kind(st.st_mode))
    if records:
        append_records(c, records)


@contextmanager
def result_directory(
    out: str | Path,
    force: bool = False,
    *,
    command: str | None = None,
    keep: tuple[str, ...] = (),
    produces: tuple[str, ...] = (),
) -> Iterator[Path]:
    """``with result_directory(out, force) as out: write...``: :func:`prepare_directory`
    on entry, :func:`~fpijax.io._claim.release` on exit (the listing marked complete only
    without an exception). What every writer of a result directory should use.

    **Arguments:**

    - `out`, `force`, `command`, `keep`, `produces`: as for :func:`prepare_directory`.

    **Returns:**

    A context manager yielding ``Path(out)``.
    """
    prepare_directory(out, force, keep, command=command, produces=produces)
    ok = False
    try:
        yield Path(out)
        ok = True
    finally:
        release(out, complete=ok)
