"""The protocol every result of fpijax follows: a run, a sweep and each analysis.

    result.table()         the findings as text (what the CLI prints)
    result.to_dict()       plain Python data (JSON-able: numbers, strings, lists, dicts)
    result.plot(**opts)    its figure (matplotlib), drawn by :mod:`fpijax.plots`
    result.save(out)       its files in a result directory, written by :mod:`fpijax.io`
    figures(result)        the figures ``save`` writes, drawn by :mod:`fpijax.plots`
    read(cls, path)        a result directory read back (``SweepResult.load``), by :mod:`fpijax.io`

The layers that make results (batch, analysis) sit below plots and io and never import them,
so ``plot`` and ``save`` dispatch on the result's class through :func:`draw` and
:func:`write`, which those layers extend (``@draw.register(SweepResult)``) when they are
imported. The package's ``__init__`` imports both, so every ``import fpijax...`` has them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path


@functools.singledispatch
def draw(result, **options):
    """The figure of ``result`` (extended by fpijax.plots for each result class)."""
    raise TypeError(f"no figure is registered for a {type(result).__name__}")


@functools.singledispatch
def write(result, out: Path, *, force: bool = False) -> Path:
    """Write ``result``'s files under ``out``; returns ``out`` (extended by fpijax.io)."""
    raise TypeError(f"no writer is registered for a {type(result).__name__}")


@functools.singledispatch
def figures(result) -> dict:
    """The figures ``save`` writes for ``result``, {file stem: Figure} (extended by
    fpijax.plots): io writes them without importing plots."""
    raise TypeError(f"no figures are registered for a {type(result).__name__}")


_readers: dict[type, Callable[[Path], object]] = {}


def reader(cls: type):
    """Decorator: register ``fn(path)`` as what reads a directory of ``cls`` (fpijax.io)."""

    def register(fn):
        _readers[cls] = fn
        return fn

    return register


def read(cls: type, path: str | Path):
    """A result of class ``cls`` read from its directory ``path``.

    **Arguments:**

    - `cls`: the result class (a subclass's reader is looked up along its MRO).
    - `path`: the result directory.

    **Returns:**

    What the reader registered for ``cls`` returns.
    """
    for base in cls.__mro__:
        if base in _readers:
            return _readers[base](path)
    raise TypeError(f"no reader is registered for a {cls.__name__}")


class Result:
    """Base of every result: ``table`` and ``to_dict`` are the subclass's own; ``plot`` and
    ``save`` go through :func:`draw` and :func:`write`."""

    def table(self) -> str:
        """The findings as text."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        """Plain Python data: what ``save`` writes as JSON."""
        raise NotImplementedError

    def plot(self, **options):
        """Draw the result (matplotlib); returns what :mod:`fpijax.plots` returns for it.

        **Arguments:**

        - `**options`: passed to the figure function of this result's class (``ax=``, ...).
        """
        return draw(self, **options)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write the result's files to the directory ``out``: the one save of every result
        (the writer registered for its class checks ``out`` and lists the files).

        **Arguments:**

        - `out`: the result directory (created; refused if it holds files fpijax did not
            write, or another result unless `force`).
        - `force`: replace the files of an earlier result there (only those fpijax wrote).

        **Returns:**

        ``out`` as a Path.
        """
        # ``out`` goes to the writer as given: it refuses a non-path, naming ``out``.
        return write(self, out, force=force)
