"""Resumable sweeps: every finished chunk is a file in the result directory.

::

    DIR/chunks/plan.json             what the chunks belong to (see below)
    DIR/chunks/<start>-<stop>.npz    the summaries of flattened points start … stop-1

The flattened points are the grid in C order followed by the exact-model floor point.
``plan.json`` holds ``config_hash`` (sha256 of the resolved config dict as JSON with sorted
keys), ``grid_size``, ``points`` (grid size + 1), ``batch_size`` (points per chunk),
``chunks`` and the fpijax/jax versions. Every file is written atomically
(:mod:`fpijax.io._results`), so a sweep killed at any moment leaves only whole chunk files.

``fpijax sweep ... --resume`` checks the plan against the config (a different config or
version is refused), keeps the finished chunks and computes the rest. The chunk layout is
the plan's, whatever ``--batch-size`` or device count the resumed run has. Once the merged
``summary.npz`` and ``manifest.json`` are written, ``chunks/`` is removed.

No JAX here: the directory is checked before anything is computed.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fpijax.io._results import ResultsError, prepare_directory, write_json, write_npz

CHUNKS_DIR = "chunks"
PLAN_FILE = "plan.json"
PLAN_FORMAT = 1
_CHUNK_FILE = re.compile(r"^(\d+)-(\d+)\.npz$")


def config_hash(config) -> str:
    """sha256 (hex) of the resolved config: its ``to_dict()`` as JSON with sorted keys."""
    raw = config.to_dict() if hasattr(config, "to_dict") else config
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=_plain)
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def versions() -> dict[str, str]:
    """The versions a chunk's numbers depend on (a resumed sweep must match them)."""
    from importlib.metadata import PackageNotFoundError, version

    from fpijax import __version__

    out = {"fpijax": __version__}
    for name in ("jax", "jaxlib"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return out


class ChunkStore:
    """The chunk files of one sweep in ``out/chunks/``; used by process 0 only.

    Make one with :meth:`open`; pass it to :func:`fpijax.batch._sweep` (``store=``), which calls
    :meth:`begin`, then :meth:`load` or :meth:`save` for each chunk.
    """

    def __init__(
        self,
        out: Path,
        digest: str,
        grid_size: int | None = None,
        plan: dict | None = None,
        complete: bool = False,
    ):
        self.out = Path(out)
        self.config_hash = digest
        self.grid_size = grid_size
        self.plan = plan
        self.complete = complete  # the directory already holds the finished sweep
        self._loaded: dict[tuple[int, int], dict[str, np.ndarray]] = {}

    @property
    def path(self) -> Path:
        return self.out / CHUNKS_DIR

    @property
    def resuming(self) -> bool:
        return self.plan is not None

    def found(self) -> int:
        """How many chunk files the directory holds now."""
        if not self.path.is_dir():
            return 0
        return sum(1 for p in self.path.iterdir() if _CHUNK_FILE.match(p.name))

    @classmethod
    def open(
        cls, out: str | Path, config, *, resume: bool = False, force: bool = False
    ) -> ChunkStore:
        """Check ``out`` for a sweep of ``config`` and get it ready; raise ResultsError if not.

        - neither flag: ``out`` must be missing or empty;
        - ``force``: what a previous sweep or run wrote there is removed, chunks included;
        - ``resume``: continue the interrupted sweep there (same config hash and versions),
          or report it finished (``complete``) when ``manifest.json`` is there; a missing or
          empty ``out`` starts a fresh sweep.
        """
        from fpijax.batch._grid import parse_grid

        out = Path(out)
        digest = config_hash(config)
        grid_size = parse_grid(config).size
        if resume and force:
            raise ResultsError(
                "--resume and --force exclude each other: --resume continues "
                f"the sweep in {out}, --force starts it over"
            )
        if out.exists() and not out.is_dir():
            raise ResultsError(f"{out} exists and is not a directory")
        if not resume:
            if out.exists() and any(out.iterdir()):
                if not force:
                    raise ResultsError(
                        f"{out} already holds results; pass --resume to continue an "
                        "interrupted sweep there, --force to overwrite, or choose --out"
                    )
                prepare_directory(out, force=True)
            return cls(out, digest, grid_size)
        store = cls(out, digest, grid_size)
        manifest = out / "manifest.json"
        if manifest.exists():
            done = json.loads(manifest.read_text())
            theirs = done.get("config_hash") or config_hash(done.get("config", {}))
            if theirs != digest:
                raise ResultsError(_mismatch(out, "finished sweep", theirs, digest))
            store.complete = True
            return store
        plan_path = store.path / PLAN_FILE
        if plan_path.exists():
            try:
                plan = json.loads(plan_path.read_text())
            except ValueError as exc:
                raise ResultsError(
                    f"{plan_path}: unreadable ({exc}); pass --force to start over"
                ) from None
            if plan.get("config_hash") != digest:
                raise ResultsError(
                    _mismatch(out, "interrupted sweep", plan.get("config_hash"), digest)
                )
            if plan.get("versions") != versions():
                raise ResultsError(
                    f"{out}: the interrupted sweep there ran with {_fmt(plan.get('versions'))}; "
                    f"this is {_fmt(versions())}. Its chunks could differ in the last digits "
                    "from new ones: pass --force to start over, or resume with those versions"
                )
            if plan.get("grid_size") != grid_size:
                raise ResultsError(
                    f"{plan_path}: grid_size {plan.get('grid_size')} does not "
                    f"match the config's {grid_size}; pass --force"
                )
            store.plan = plan
            return store
        others = [p for p in out.iterdir() if p.name != CHUNKS_DIR] if out.exists() else []
        if others:
            raise ResultsError(
                f"{out} holds results but no interrupted sweep ({CHUNKS_DIR}/{PLAN_FILE} is "
                "missing), so there is nothing to resume; pass --force to overwrite, or "
                "choose --out"
            )
        store.remove()  # a chunks/ folder without a plan holds nothing finished
        return store

    def begin(self, points: int, batch_size: int, names: Sequence[str]):
        """Start (or continue) the chunk files of ``points`` points.

        A new sweep writes ``plan.json`` with ``batch_size`` points per chunk; a resumed one
        keeps its plan's. Returns (points per chunk, sorted finished (start, stop) ranges).
        Finished files that cannot be read or lack a summary are removed and recomputed.
        """
        if self.plan is None:
            self.plan = {
                "format": PLAN_FORMAT,
                "config_hash": self.config_hash,
                "grid_size": self.grid_size,
                "points": int(points),
                "batch_size": int(batch_size),
                "chunks": math.ceil(points / batch_size),
                "versions": versions(),
            }
            write_json(self.path / PLAN_FILE, self.plan)
        elif self.plan["points"] != points:
            raise ResultsError(
                f"{self.path / PLAN_FILE}: {self.plan['points']} points, but "
                f"the sweep has {points}; pass --force to start over"
            )
        batch = int(self.plan["batch_size"])
        expected = {(lo, min(lo + batch, points)) for lo in range(0, points, batch)}
        self._loaded.clear()
        for p in sorted(self.path.iterdir()):
            if p.name.startswith(".") and p.name.endswith(".tmp"):
                p.unlink(missing_ok=True)  # left by a write that was killed
                continue
            m = _CHUNK_FILE.match(p.name)
            if not m or (int(m[1]), int(m[2])) not in expected:
                continue
            lo, hi = int(m[1]), int(m[2])
            arrays = _read_chunk(p, names, hi - lo)
            if arrays is None:
                warnings.warn(f"{p}: unreadable or incomplete; computing it again", stacklevel=2)
                p.unlink(missing_ok=True)
            else:
                self._loaded[(lo, hi)] = arrays
        return batch, sorted(self._loaded)

    def load(self, lo: int, hi: int) -> dict[str, np.ndarray]:
        """The summaries of a finished chunk (found by :meth:`begin`)."""
        return self._loaded.pop((lo, hi))

    def save(self, lo: int, hi: int, arrays: dict[str, np.ndarray]) -> None:
        """Write one finished chunk, atomically."""
        write_npz(self.path / f"{lo}-{hi}.npz", arrays)

    def remove(self) -> None:
        """Delete ``chunks/`` (after the merged result is written)."""
        shutil.rmtree(self.path, ignore_errors=True)


def _read_chunk(path: Path, names: Sequence[str], size: int) -> dict[str, np.ndarray] | None:
    try:
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception:
        return None
    if any(k not in arrays or arrays[k].shape != (size,) for k in names):
        return None
    return {k: arrays[k] for k in names}


def _mismatch(out: Path, what: str, theirs: Any, mine: str) -> str:
    return (
        f"{out}: the {what} there was run with a different config (hash "
        f"{str(theirs)[:12]}…; this config and --set overrides give {mine[:12]}…). --resume "
        "continues a sweep only with the same config: pass the same config and --set "
        "overrides, choose another --out, or pass --force to start over"
    )


def _fmt(v: Any) -> str:
    if not isinstance(v, dict):
        return "unknown versions"
    return ", ".join(f"{k} {x}" for k, x in sorted(v.items()))
