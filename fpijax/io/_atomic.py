"""Atomic files: written whole under a temporary name, then renamed over their final name.

Why, for killed processes: a file is written to a temporary in its own folder, flushed to
disk, then renamed over its final name (``os.replace`` is atomic on POSIX), so an
interrupted run never leaves a half-written file under a final name. Inside a claimed
result directory the file is first entered in the listing (:mod:`fpijax.io._listing`), a
file there that fpijax did not write is never replaced, every folder on the way is opened
from the claim's descriptor without following a link, and a failed write names its file.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import ResultsError
from fpijax._jsonio import json_default
from fpijax._yaml import dumps
from fpijax.io._held_claims import located
from fpijax.io._listing import BOOKKEEPING, append_records
from fpijax.io._safe_paths import foreign, kind_at, new_temporary, walk, write_failure


@contextmanager
def atomic_open(path: Path, mode: str = "wb", *, root: str | Path | None = None) -> Iterator[Any]:
    """A handle (``mode`` ``"wb"`` or ``"w"``) on a temporary sibling of ``path``, renamed
    over it on success. Outside a claim, no link is followed below ``root``. ResultsError
    for a file there that fpijax did not write, or a failed write; LinkError for a link."""
    path, tmp = Path(path), None
    try:
        with located(path, root, make=True) as (fd, parts, c, top):
            kind = kind_at(fd, "/".join(parts), top)  # a link on the way: LinkError
            if kind in ("link", "dir"):
                raise foreign(path, "a folder" if kind == "dir"
                              else "a symbolic link or special file")
            if c is not None:
                _enter(c, parts, path, kind)
            pfd = walk(fd, parts[:-1], top, make=lambda i: None)
    except OSError as exc:
        raise write_failure(path, exc) from None
    try:
        tmp, tfd = new_temporary(pfd, parts[-1])
        with os.fdopen(tfd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        if c is not None:
            c.check()  # the lock is still this process's: nobody else writes here
        os.replace(tmp, parts[-1], src_dir_fd=pfd, dst_dir_fd=pfd)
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


def _enter(c, parts: list[str], path: Path, kind: str | None) -> None:
    """Refuse a file fpijax did not write at ``path``; then list it and the folders on its
    way that are missing (before anything is made)."""
    rel = "/".join(parts)
    if rel in BOOKKEEPING:
        return
    if kind is not None and rel not in c.files:
        raise ResultsError(
            f"{path} exists and fpijax did not write it: not replacing it; move it away or "
            "choose another --out"
        )
    records = []
    for i in range(1, len(parts)):
        d = "/".join(parts[:i])
        if d not in c.dirs and kind_at(c.dirfd, d, c.root) is None:
            c.dirs.add(d)
            records.append({"dir": d})
    if rel not in c.files:
        c.files.add(rel)
        records.append({"file": rel})
    if records:
        append_records(c, records)


def write_bytes(path: Path, data: bytes, *, root: str | Path | None = None) -> None:
    """Write ``data`` to ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path, "wb", root=root) as f:
        f.write(data)


def write_text(path: Path, text: str, *, root: str | Path | None = None) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode(), root=root)


def write_json(path: Path, obj: Any, *, root: str | Path | None = None) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically (NumPy values as numbers and
    lists; NaN refused)."""
    text = json.dumps(obj, indent=2, allow_nan=False, default=json_default) + "\n"
    write_text(path, text, root=root)


def write_npz(path: Path, arrays: dict[str, np.ndarray], *, root: str | Path | None = None) -> None:
    """Write ``arrays`` as an uncompressed ``.npz`` to ``path`` atomically."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue(), root=root)


def write_yaml(path: Path, obj: Any) -> None:
    """Write ``obj`` as YAML to ``path`` atomically, in the loader's own dialect (PyYAML's
    1.1 writer leaves '1e3' unquoted, which the 1.2 loader reads back as a number)."""
    write_text(path, dumps(obj))
