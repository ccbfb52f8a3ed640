"""Resumable sweeps: every finished chunk is a checksummed file in the result directory.

::

    DIR/chunks/plan.json             what the chunks belong to (see below)
    DIR/chunks/<lo>-<hi>.npz         the summaries of flattened points lo … hi-1
    DIR/chunks/<lo>-<hi>.json        that chunk's record: its checksum and its plan

The flattened points are the sweep engine's batch in order (the grid in C order, then the
floor points). ``plan.json`` holds ``config_hash`` (sha256 of the resolved config dict as
JSON with sorted keys), ``grid_size``, ``points``, ``batch_size`` (points per chunk),
``chunks``, the fpijax/jax versions with the fpijax source hash, ``XLA_FLAGS`` and the
``JAX_*`` settings (:func:`fpijax.batch._executables.build_settings`), and ``checksum``: the
sha256 of all of that, so an edited plan is told from a written one.

A chunk's record holds its range ``[lo, hi]``, the sha256 and size of the ``.npz`` bytes, the
config hash and a copy of the plan; the ``.npz`` itself also holds its range
(``chunk_range``). The record is written before the ``.npz`` and every file is written
atomically (:mod:`fpijax.io._results`), so a sweep killed at any moment leaves only whole
files, and a ``.npz`` is finished exactly when it is there.

``fpijax sweep ... --resume`` checks the plan against the config (a different config,
version, source or XLA/JAX setting is refused, naming what changed: ``--rebuild-plan``
cannot help there, since the chunks were computed by the other build), keeps the finished
chunks and computes the rest. The chunk layout is the plan's, whatever ``--batch-size`` or
device count the resumed run has. Once the merged ``summary.npz`` and ``manifest.json`` are
written, ``chunks/`` is removed.

What ``--resume`` does with a damaged directory (it never discards finished work silently):

- a chunk whose bytes do not match its record's checksum (edited, truncated, or another
  chunk copied over it), whose record or stored range names another chunk, whose record
  belongs to another plan, or that has no record, is computed again, with a
  :class:`ChunkWarning` naming the file and why;
- a missing, unreadable or edited ``plan.json`` beside finished chunks is refused
  (:class:`~fpijax.io._results.ResultsError`, exit 2), nothing removed. Every chunk record
  holds a copy of the plan, so ``rebuild_plan=True`` (``--rebuild-plan``) rebuilds it from
  them (after checking it against the config, like a plan on disk), with a warning;
- an unreadable ``manifest.json`` (the record of a finished sweep) is refused (exit 2).

No JAX here: the directory is checked before anything is computed.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import re
import shutil
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fpijax.io._results import ResultsError, prepare_directory, write_bytes, write_json

CHUNKS_DIR = "chunks"
PLAN_FILE = "plan.json"
PLAN_FORMAT = 2
RANGE_NAME = "chunk_range"  # the [lo, hi] stored inside each chunk's .npz
_CHUNK_FILE = re.compile(r"^(\d+)-(\d+)\.npz$")
_RECORD_FILE = re.compile(r"^(\d+)-(\d+)\.json$")
_PLAN_FIELDS = {
    "format": int,
    "config_hash": str,
    "grid_size": int,
    "points": int,
    "batch_size": int,
    "chunks": int,
    "versions": dict,
}
_KIND_TEXT = {int: "an integer", str: "a string", dict: "an object"}
# plan.json and chunk records are a few kB; a manifest holds the axes (a few MB at most).
_MAX_PLAN_BYTES = 1 << 20
_MAX_MANIFEST_BYTES = 256 << 20


class ChunkWarning(UserWarning):
    """A finished chunk failed its check and is computed again."""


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


def plan_checksum(plan: dict) -> str:
    """sha256 (hex) of a plan without its ``checksum`` field (JSON, sorted keys)."""
    body = {k: v for k, v in plan.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def versions() -> dict[str, str]:
    """The versions and build settings a chunk's numbers depend on (a resumed sweep must
    match them): fpijax, jax, jaxlib, and :func:`~fpijax.batch._executables.build_settings`."""
    from importlib.metadata import PackageNotFoundError, version

    from fpijax import __version__
    from fpijax.batch._executables import build_settings

    out = {"fpijax": __version__}
    for name in ("jax", "jaxlib"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return {**out, **build_settings()}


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
        return len(_chunk_files(self.path))

    @classmethod
    def open(
        cls,
        out: str | Path,
        config,
        *,
        resume: bool = False,
        force: bool = False,
        rebuild_plan: bool | None = None,
    ) -> ChunkStore:
        """Check ``out`` for a sweep of ``config`` and get it ready; raise ResultsError if not.

        - neither flag: ``out`` must be missing or empty;
        - ``force``: what a previous sweep or run wrote there is removed, chunks included;
        - ``resume``: continue the interrupted sweep there (same config hash and versions),
          or report it finished (``complete``) when ``manifest.json`` is there; a missing or
          empty ``out`` starts a fresh sweep. A missing or damaged ``chunks/plan.json``
          beside finished chunks is refused, unless ``rebuild_plan``: then it is rebuilt
          from the chunks' records. ``rebuild_plan=None`` means the caller offers no such
          option (the refusal then does not suggest it).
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
        if rebuild_plan and not resume:
            raise ResultsError("--rebuild-plan goes with --resume (it repairs a sweep to resume)")
        try:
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
            store._open_resume(rebuild_plan)
            return store
        except OSError as exc:
            raise ResultsError(
                f"{out}: cannot read the result directory: {_os_reason(exc)}"
            ) from None

    def _open_resume(self, rebuild_plan: bool | None) -> None:
        out, plan_path = self.out, self.path / PLAN_FILE
        if (out / "manifest.json").exists() or (out / "manifest.json").is_symlink():
            self._check_finished()
            self.complete = True
            return
        chunks = _chunk_files(self.path)
        records = _record_files(self.path)
        if plan_path.exists() or plan_path.is_symlink():
            try:
                plan = _read_plan(plan_path)
            except ResultsError as exc:
                if getattr(exc, "old", False):
                    raise ResultsError(
                        f"{plan_path}: {exc}: this fpijax cannot check its chunks; pass "
                        "--force to start the sweep over"
                    ) from None
                if not rebuild_plan:
                    raise ResultsError(
                        f"{plan_path}: {exc}. It records what the {len(chunks)} finished "
                        f"chunk(s) in {self.path} belong to; nothing was removed. "
                        + _plan_remedy(rebuild_plan)
                    ) from None
                plan = self._rebuild(records, f"{PLAN_FILE} was damaged ({exc})")
        elif chunks or records:
            if not rebuild_plan:
                raise ResultsError(
                    f"{self.path} holds {len(chunks)} finished chunk(s) but no {PLAN_FILE} "
                    "(it was deleted?), so --resume cannot check them against this config; "
                    "nothing was removed. " + _plan_remedy(rebuild_plan)
                )
            plan = self._rebuild(records, f"{PLAN_FILE} was missing")
        else:
            others = [p for p in out.iterdir() if p.name != CHUNKS_DIR] if out.exists() else []
            if others:
                raise ResultsError(
                    f"{out} holds results but no interrupted sweep ({CHUNKS_DIR}/{PLAN_FILE} is "
                    "missing), so there is nothing to resume; pass --force to overwrite, or "
                    "choose --out"
                )
            self.remove()  # a chunks/ folder without a plan or chunks holds nothing finished
            return
        self._check_plan(plan, plan_path)
        self.plan = plan

    def _check_finished(self) -> None:
        """``manifest.json`` is there: it must be a finished sweep of this config."""
        path = self.out / "manifest.json"
        try:
            done = _read_json(path, _MAX_MANIFEST_BYTES)
            if not isinstance(done, dict):
                raise ResultsError(f"holds a JSON {type(done).__name__}, not an object")
            theirs = done.get("config_hash")
            if theirs is None and isinstance(done.get("config"), dict):
                theirs = config_hash(done["config"])
            if not isinstance(theirs, str):
                raise ResultsError("records no config_hash")
        except ResultsError as exc:
            chunks = _chunk_files(self.path)
            hint = (
                f"{self.path} still holds {len(chunks)} chunk(s) of the sweep: remove "
                f"{path} and pass --resume again to finish it from them, or pass --force "
                "to start over"
                if chunks and (self.path / PLAN_FILE).exists()
                else "pass --force to run the sweep again, or choose another --out"
            )
            raise ResultsError(
                f"{path}: {exc}, so it is not the record of a finished sweep; {hint}"
            ) from None
        if theirs != self.config_hash:
            raise ResultsError(_mismatch(self.out, "finished sweep", theirs, self.config_hash))
        if not (self.out / "summary.npz").is_file():
            raise ResultsError(
                f"{self.out}: manifest.json says the sweep finished, but summary.npz is "
                "missing; pass --force to run the sweep again, or choose another --out"
            )

    def _check_plan(self, plan: dict, plan_path: Path) -> None:
        if plan["config_hash"] != self.config_hash:
            raise ResultsError(
                _mismatch(self.out, "interrupted sweep", plan["config_hash"], self.config_hash)
            )
        if plan["versions"] != versions():
            raise ResultsError(
                f"{self.out}: the interrupted sweep there ran with another build: "
                f"{_changes(plan['versions'], versions())}. Its chunks could differ in the last "
                "digits from new ones: pass --force to start over, or resume with that build"
            )
        if plan["grid_size"] != self.grid_size:
            raise ResultsError(
                f"{plan_path}: grid_size {plan['grid_size']} does not "
                f"match the config's {self.grid_size}; pass --force"
            )

    def _rebuild(self, records: list[Path], why: str) -> dict:
        """The plan the chunk records agree on, written to plan.json (with a warning)."""
        plans: dict[str, dict] = {}
        used = 0
        for path in records:
            try:
                record = _read_json(path, _MAX_PLAN_BYTES)
                plan = _valid_plan(record.get("plan") if isinstance(record, dict) else None)
            except ResultsError:
                continue
            plans.setdefault(plan["checksum"], plan)
            used += 1
        if not plans:
            raise ResultsError(
                f"{self.path}: {why}, and no chunk record holds a readable plan to rebuild "
                "it from; pass --force to start over"
            )
        if len(plans) > 1:
            raise ResultsError(
                f"{self.path}: {why}, and the chunk records hold {len(plans)} different "
                "plans (chunks of different sweeps); pass --force to start over"
            )
        (plan,) = plans.values()
        self._check_plan(plan, self.path / PLAN_FILE)
        write_json(self.path / PLAN_FILE, plan)
        warnings.warn(
            f"{self.path / PLAN_FILE}: {why}; rebuilt it from the records of {used} chunk(s)",
            ChunkWarning,
            stacklevel=4,
        )
        return plan

    def begin(self, points: int, batch_size: int, names: Sequence[str]):
        """Start (or continue) the chunk files of ``points`` points.

        A new sweep writes ``plan.json`` with ``batch_size`` points per chunk; a resumed one
        keeps its plan's. Returns (points per chunk, sorted finished (start, stop) ranges).
        A finished file that fails its check (see the module docstring) is removed and
        computed again, with a :class:`ChunkWarning`.
        """
        if self.plan is None:
            plan = {
                "format": PLAN_FORMAT,
                "config_hash": self.config_hash,
                "grid_size": self.grid_size,
                "points": int(points),
                "batch_size": int(batch_size),
                "chunks": math.ceil(points / batch_size),
                "versions": versions(),
            }
            plan["checksum"] = plan_checksum(plan)
            self.plan = plan
            write_json(self.path / PLAN_FILE, self.plan)
        elif self.plan["points"] != points:
            raise ResultsError(
                f"{self.path / PLAN_FILE}: {self.plan['points']} points, but "
                f"the sweep has {points}; pass --force to start over"
            )
        batch = int(self.plan["batch_size"])
        expected = {(lo, min(lo + batch, points)) for lo in range(0, points, batch)}
        self._loaded.clear()
        try:
            entries = sorted(self.path.iterdir())
        except FileNotFoundError:
            entries = []
        for p in entries:
            if p.name.startswith(".") and p.name.endswith(".tmp"):
                p.unlink(missing_ok=True)  # left by a write that was killed
                continue
            m = _CHUNK_FILE.match(p.name) or _RECORD_FILE.match(p.name)
            if not m:
                continue
            lo, hi = int(m[1]), int(m[2])
            if (lo, hi) not in expected:
                if p.suffix == ".npz":
                    warnings.warn(
                        f"{p}: not a chunk of this sweep's plan ({batch} points per chunk); "
                        "ignored",
                        ChunkWarning,
                        stacklevel=2,
                    )
                continue
            if p.suffix == ".json":
                if not p.with_suffix(".npz").exists():
                    p.unlink(missing_ok=True)  # the .npz write after it was killed
                continue
            arrays, problem = self._verify(p, lo, hi, names)
            if problem is None:
                self._loaded[(lo, hi)] = arrays
                continue
            warnings.warn(
                f"{p}: {problem}; computing chunk {lo}-{hi} again", ChunkWarning, stacklevel=2
            )
            p.unlink(missing_ok=True)
            p.with_suffix(".json").unlink(missing_ok=True)
        return batch, sorted(self._loaded)

    def _verify(self, path: Path, lo: int, hi: int, names: Sequence[str]):
        """(arrays, None) for a chunk that passes every check, else (None, why not)."""
        record_path = path.with_suffix(".json")
        if not record_path.is_file():
            return None, f"no checksum record ({record_path.name})"
        try:
            record = _read_json(record_path, _MAX_PLAN_BYTES)
        except ResultsError as exc:
            return None, f"its checksum record {record_path.name} is unreadable ({exc})"
        if not isinstance(record, dict):
            return None, f"its checksum record {record_path.name} is not a JSON object"
        if record.get("range") != [lo, hi]:
            return None, (
                f"its checksum record is that of chunk {_range_text(record.get('range'))} "
                "(copied over this one?)"
            )
        if (
            record.get("config_hash") != self.config_hash
            or not isinstance(record.get("plan"), dict)
            or record["plan"].get("checksum") != self.plan.get("checksum")
        ):
            return None, "its checksum record belongs to another sweep or plan"
        try:
            data = path.read_bytes()
        except OSError as exc:
            return None, f"unreadable ({_os_reason(exc)})"
        if len(data) != record.get("bytes") or hashlib.sha256(data).hexdigest() != record.get(
            "sha256"
        ):
            return None, (
                f"its bytes ({len(data)}) do not match the sha256 checksum in its record "
                "(edited, truncated, or another chunk copied over it)"
            )
        try:
            with np.load(io.BytesIO(data)) as npz:
                arrays = {k: npz[k] for k in npz.files}
        except Exception as exc:  # numpy raises many kinds for a damaged archive
            return None, f"unreadable ({type(exc).__name__})"
        stored = arrays.get(RANGE_NAME)
        if stored is None or stored.tolist() != [lo, hi]:
            return None, (
                f"it holds the summaries of chunk "
                f"{_range_text(None if stored is None else stored.tolist())}, not {lo}-{hi}"
            )
        if any(k not in arrays or arrays[k].shape != (hi - lo,) for k in names):
            return None, "incomplete (a summary is missing or has the wrong length)"
        return {k: arrays[k] for k in names}, None

    def load(self, lo: int, hi: int) -> dict[str, np.ndarray]:
        """The summaries of a finished chunk (found by :meth:`begin`)."""
        return self._loaded.pop((lo, hi))

    def save(self, lo: int, hi: int, arrays: dict[str, np.ndarray]) -> None:
        """Write one finished chunk: its record, then its ``.npz``, each atomically."""
        buffer = io.BytesIO()
        np.savez(buffer, **arrays, **{RANGE_NAME: np.asarray([lo, hi], dtype=np.int64)})
        data = buffer.getvalue()
        record = {
            "format": PLAN_FORMAT,
            "range": [lo, hi],
            "sha256": hashlib.sha256(data).hexdigest(),
            "bytes": len(data),
            "config_hash": self.config_hash,
            "plan": self.plan,
        }
        write_json(self.path / f"{lo}-{hi}.json", record)
        write_bytes(self.path / f"{lo}-{hi}.npz", data)

    def remove(self) -> None:
        """Delete ``chunks/`` (after the merged result is written)."""
        shutil.rmtree(self.path, ignore_errors=True)


def _chunk_files(folder: Path) -> list[Path]:
    try:
        return [p for p in folder.iterdir() if _CHUNK_FILE.match(p.name)]
    except (FileNotFoundError, NotADirectoryError):
        return []


def _record_files(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if _RECORD_FILE.match(p.name))
    except (FileNotFoundError, NotADirectoryError):
        return []


def _read_json(path: Path, limit: int) -> Any:
    """The JSON in ``path``; ResultsError (a short reason) if it cannot be read as JSON."""
    try:
        if not path.is_file():
            raise ResultsError("not a regular file")
        if path.stat().st_size > limit:
            raise ResultsError(f"{path.stat().st_size} bytes, more than such a file holds")
        text = path.read_bytes().decode("utf-8")
        return json.loads(text)
    except OSError as exc:
        raise ResultsError(f"unreadable ({_os_reason(exc)})") from None
    except UnicodeDecodeError:
        raise ResultsError("not UTF-8 text") from None
    except RecursionError:
        raise ResultsError("nested too deeply") from None
    except ValueError as exc:  # json.JSONDecodeError
        raise ResultsError(f"not valid JSON (truncated or edited? {str(exc)[:120]})") from None


def _read_plan(path: Path) -> dict:
    return _valid_plan(_read_json(path, _MAX_PLAN_BYTES))


def _valid_plan(plan: Any) -> dict:
    """``plan`` if it is a well-formed plan whose checksum matches; else ResultsError."""
    if not isinstance(plan, dict):
        raise ResultsError(f"holds a JSON {type(plan).__name__}, not a plan")
    fmt = plan.get("format")
    if fmt != PLAN_FORMAT:
        if isinstance(fmt, int) and not isinstance(fmt, bool) and fmt < PLAN_FORMAT:
            old = ResultsError(
                f"written by an older fpijax (plan format {fmt}, without chunk checksums)"
            )
            old.old = True
            raise old
        raise ResultsError(f"format {str(fmt)[:40]!r} is not plan format {PLAN_FORMAT}")
    for name, kind in _PLAN_FIELDS.items():
        value = plan.get(name)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ResultsError(f"field {name!r} is missing or not {_KIND_TEXT[kind]}")
    if plan["points"] < 1 or plan["batch_size"] < 1 or plan["grid_size"] < 1:
        raise ResultsError("points, batch_size and grid_size must be at least 1")
    if plan["chunks"] != math.ceil(plan["points"] / plan["batch_size"]):
        raise ResultsError("its chunk count does not match its points and batch size")
    if plan.get("checksum") != plan_checksum(plan):
        raise ResultsError("its contents do not match its checksum (edited?)")
    return plan


def _plan_remedy(rebuild_plan: bool | None) -> str:
    if rebuild_plan is None:
        return f"Restore {PLAN_FILE}, or pass --force to discard the chunks and start over"
    return (
        "Pass --resume --rebuild-plan to rebuild the plan from the chunks' checksummed "
        "records, or --force to discard the chunks and start over"
    )


def _range_text(value: Any) -> str:
    if isinstance(value, list) and len(value) == 2:
        return f"{str(value[0])[:20]}-{str(value[1])[:20]}"
    return "(none)"


def _os_reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _mismatch(out: Path, what: str, theirs: Any, mine: str) -> str:
    return (
        f"{out}: the {what} there was run with a different config (hash "
        f"{str(theirs)[:12]}…; this config and --set overrides give {mine[:12]}…). --resume "
        "continues a sweep only with the same config: pass the same config and --set "
        "overrides, choose another --out, or pass --force to start over"
    )


def _changes(theirs: Any, mine: dict[str, str]) -> str:
    """What differs between the plan's recorded versions and settings and this run's."""
    if not isinstance(theirs, dict):
        return "unknown versions"

    def show(value: Any) -> str:
        text = "(not recorded)" if value is None else str(value)
        return repr(text[:12] + "…" if len(text) == 64 else text[:80])

    names = [*mine, *sorted(set(theirs) - set(mine), key=str)]
    return "; ".join(
        f"{str(k)[:40]} was {show(theirs.get(k))}, now {show(mine.get(k))}"
        for k in names
        if theirs.get(k) != mine.get(k)
    )
