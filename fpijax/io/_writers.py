"""The one recipe every result's ``save`` follows: check ``out`` once, claim the directory
(refusals before anything is written), write each file atomically, the figures (a figure
that fails is only a warning), and last the file that says the result is whole.

:func:`writer` registers a result class's files with :func:`fpijax._result.write`, which
``Result.save`` calls; the run, the sweep and every analysis register theirs this way.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from fpijax._result import write
from fpijax.io._atomic import write_bytes, write_json, write_npz, write_text, write_yaml
from fpijax.io._directories import result_directory
from fpijax.io._figures import write_figures
from fpijax.io._targets import checked_path


def write_file(path: Path, value: Any) -> None:
    """Write ``value`` to ``path`` atomically, as its suffix says: bytes as they are, a
    ``.json`` object, a ``.npz`` mapping of arrays, a ``.yaml`` mapping, else text."""
    if isinstance(value, bytes):
        write_bytes(path, value)
    elif path.suffix == ".json":
        write_json(path, value)
    elif path.suffix == ".npz":
        write_npz(path, value)
    elif path.suffix == ".yaml":
        write_yaml(path, value)
    else:
        write_text(path, value)


def write_result(out: Path, files: Mapping[str, Any], *, force: bool = False,
                 command: str | None = None, keep: tuple[str, ...] = (),
                 figures: Callable[[], Mapping[str, Any]] | None = None) -> Path:
    """Write a result directory: ``files`` in order, the figures before the last file.

    **Arguments:**

    - `out`: the result directory (see :func:`~fpijax.io._directories.prepare_directory`).
    - `files`: file name → value (:func:`write_file`); the last one marks the result whole.
    - `force`: replace an earlier result there.
    - `command`: the writer, named in the lock and the listing.
    - `keep`: top-level names ``force`` leaves in place.
    - `figures`: returns {file stem: matplotlib Figure}, written as PNGs.

    **Returns:**

    ``out``.
    """
    names = list(files)
    produces = tuple(dict.fromkeys(n.split("/")[0] for n in names))
    with result_directory(out, force, command=command, keep=keep, produces=produces):
        for name in names[:-1]:
            write_file(out / name, files[name])
        if figures is not None:
            write_figures(out, figures)
        write_file(out / names[-1], files[names[-1]])
    return out


def writer(cls: type, command: str):
    """Decorator: ``@writer(GSAResult, "gsa") def files(result) -> (files, figures)``
    makes ``result.save(out, force)`` write them with :func:`write_result`."""

    def register(fn):
        @write.register(cls)
        def save(result, out, *, force: bool = False) -> Path:
            out = Path(checked_path(out, "out"))
            files, figures = fn(result)
            return write_result(out, files, force=force, command=command, figures=figures)

        return fn

    return register
