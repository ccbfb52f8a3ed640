"""Atomic files: written whole under a temporary name, then renamed over their final name.

Why, for killed processes: a file is first written to a temporary name in the same folder
(:mod:`fpijax.io._temporaries`), flushed to disk, then renamed over its final name
(``os.replace`` is atomic on POSIX), so an interrupted run never leaves a half-written file
under a final name.

Why, for planted links and other people's files: inside a claimed result directory the file
is first entered in the directory's listing (:mod:`fpijax.io._listing`), a file there that
fpijax did not write is never replaced, and every folder on the way is opened without
following a link (:mod:`fpijax.io._safe_paths`). A write that fails (a full disk) names its
file.
"""

from __future__ import annotations

import io
import json
import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import ResultsError
from fpijax._filekind import file_kind
from fpijax._jsonio import json_default
from fpijax._yaml import dumps
from fpijax.io._held_claims import Claim, located
from fpijax.io._listing import BOOKKEEPING, append_records
from fpijax.io._os_errors import write_failure
from fpijax.io._safe_paths import foreign, lstat_at, open_folder, walk
from fpijax.io._temporaries import new_temporary


@contextmanager
def atomic_open(path: Path, mode: str = "wb", *, root: str | Path | None = None) -> Iterator[Any]:
    """Open a temporary sibling of ``path`` for writing; rename it over ``path`` on success.

    Inside a claimed result directory the path is first entered in its listing, and a file
    there that fpijax did not write is never replaced (ResultsError). Every folder below the
    claim's root (or ``root``, outside a claim) is opened without following links, and is
    created if missing; a link where a folder or the file is expected is a LinkError. An
    operating-system error while writing (a full disk) is a ResultsError naming ``path``.

    **Arguments:**

    - `path`: the final name of the file.
    - `mode`: the mode of the handle (``"wb"`` or ``"w"``).
    - `root`: outside a claim, the folder below which no link is followed.

    **Returns:**

    A context manager yielding the open handle.
    """
    path = Path(path)
    try:
        with located(path, root, make=True) as (fd, parts, c, top):
            pfd = _parent_for_writing(fd, parts, c, top, path)
    except OSError as exc:
        raise write_failure(path, exc) from None
    name, tmp = Path(os.path.abspath(path)).name, None
    try:
        tmp, tfd = new_temporary(pfd, name)
        with os.fdopen(tfd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, name, src_dir_fd=pfd, dst_dir_fd=pfd)
        tmp = None
    except OSError as exc:
        raise write_failure(path, exc) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp, dir_fd=pfd)
            except OSError:
                pass
        os.close(pfd)


def _parent_for_writing(fd: int, parts: list[str], c: Claim | None, top: Path, path: Path) -> int:
    """The descriptor of ``path``'s folder, made if missing, after the checks and the
    listing records of a claimed directory (the listing is written before anything else)."""
    rel = "/".join(parts)
    folders = parts[:-1]
    # How far the folders exist (links on the way refused), and what is at the name.
    depth, existing = 0, None
    cur = os.dup(fd)
    try:
        for part in folders:
            try:
                nfd = open_folder(cur, part, top / "/".join(folders[: depth + 1]))
            except FileNotFoundError:
                break
            os.close(cur)
            cur, depth = nfd, depth + 1
        if depth == len(folders):
            existing = lstat_at(cur, parts[-1])
    finally:
        os.close(cur)
    if existing is not None and not stat.S_ISREG(existing.st_mode):
        raise foreign(path, file_kind(existing.st_mode))
    if c is not None and rel not in BOOKKEEPING:
        if existing is not None and rel not in c.files:
            raise ResultsError(
                f"{path} exists and fpijax did not write it: not replacing it; move it away or "
                "choose another --out"
            )
        records = []
        for i in range(depth, len(folders)):
            d = "/".join(folders[: i + 1])
            if d not in c.dirs:
                c.dirs.add(d)
                records.append({"dir": d})
        if rel not in c.files:
            c.files.add(rel)
            records.append({"file": rel})
        if records:
            append_records(c, records)
    return walk(fd, folders, top, make=lambda i: None)


def write_bytes(path: Path, data: bytes, *, root: str | Path | None = None) -> None:
    """Write ``data`` to ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path, "wb", root=root) as f:
        f.write(data)


def write_text(path: Path, text: str, *, root: str | Path | None = None) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode(), root=root)


def write_json(path: Path, obj: Any, *, root: str | Path | None = None) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically (NumPy scalars and arrays as
    numbers and lists; NaN refused)."""
    text = json.dumps(obj, indent=2, allow_nan=False, default=json_default) + "\n"
    write_text(path, text, root=root)



def write_npz(path: Path, arrays: dict[str, np.ndarray], *, root: str | Path | None = None) -> None:
    """Write ``arrays`` as an uncompressed ``.npz`` to ``path`` atomically."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue(), root=root)


def write_yaml(path: Path, obj: Any) -> None:
    """Write ``obj`` as YAML to ``path`` atomically, in the loader's own dialect."""
    # In the loader's own dialect (YAML 1.2 core schema): PyYAML's 1.1 writer leaves '1e3'
    # or '0o17' unquoted, which the loader then reads back as numbers.
    write_text(path, dumps(obj))
