"""Resumable sweeps: every finished chunk is a checksummed file in the result directory.

::

    DIR/chunks/plan.json             what the chunks belong to (see below)
    DIR/chunks/<lo>-<hi>.npz         the summaries of flattened points lo … hi-1
    DIR/chunks/<lo>-<hi>.json        that chunk's record: its checksum and its plan

The flattened points are the sweep engine's batch in order (the grid in C order, then the
floor points). ``plan.json`` holds ``config_hash`` (sha256 of the resolved config dict as
JSON with sorted keys), ``grid_size``, ``points``, ``batch_size`` (points per chunk),
``chunks``, the fpijax/jax versions with the fpijax source hash, ``XLA_FLAGS`` and the
``JAX_*`` settings (:func:`fpijax.batch._program_key.build_settings`), and ``checksum``: the
sha256 of all of that, so an edited plan is told from a written one.

A chunk's record holds its range ``[lo, hi]``, the sha256 and size of the ``.npz`` bytes, the
config hash and a copy of the plan; the ``.npz`` itself also holds its range
(``chunk_range``). The record is written before the ``.npz`` and every file is written
atomically (:mod:`fpijax.io._atomic`), so a sweep killed at any moment leaves only whole
files, and a ``.npz`` is finished exactly when it is there.

``fpijax sweep ... --resume`` checks the plan against the config (a different config,
version, source or XLA/JAX setting is refused, naming what changed: ``--rebuild-plan``
cannot help there, since the chunks were computed by the other build), keeps the finished
chunks and computes the rest. The chunk layout is the plan's, whatever ``--batch-size`` or
device count the resumed run has. Once the merged ``summary.npz`` and ``manifest.json`` are
written, the chunk files are removed, and ``chunks/`` with them if that empties it: only the
files fpijax wrote (the directory's listing names them, :mod:`fpijax.io._listing`; a file of
the user's there stays), never a tree. Every file of ``chunks/`` is read, written and removed
without following a link; a link (or special file) where a chunk file, ``plan.json`` or
``chunks/`` belongs is refused (:class:`~fpijax._errors.LinkError`, exit 2) before anything
is removed.

What ``--resume`` does with a damaged directory (it never discards finished work silently):

- a chunk whose bytes do not match its record's checksum (edited, truncated, or another
  chunk copied over it), whose record or stored range names another chunk, whose record
  belongs to another plan, or that has no record, is computed again, with a
  :class:`ChunkWarning` naming the file and why;
- a missing, unreadable or edited ``plan.json`` beside finished chunks is refused
  (:class:`~fpijax._errors.ResultsError`, exit 2), nothing removed. Every chunk record
  holds a copy of the plan, so ``rebuild_plan=True`` (``--resume --rebuild-plan``) rebuilds
  it from them (after checking it against the config, like a plan on disk), with a
  warning; the refusal names that option;
- an unreadable ``manifest.json`` (the record of a finished sweep) is refused (exit 2).

No JAX here: the directory is checked before anything is computed.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import re
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import ChunkWarning, LinkError, ResultsError
from fpijax._version import __version__
from fpijax.batch._grid import parse_grid
from fpijax.config._hash import config_hash
from fpijax.config._register import declaration_changes, declarations_record
from fpijax.io._atomic import write_bytes, write_json
from fpijax.io._directories import prepare_directory
from fpijax.io._listing import BOOKKEEPING
from fpijax.io._reading import entry_kind, list_folder, read_file
from fpijax.io._removal import owned, remove_files, remove_written

CHUNKS_DIR = "chunks"
PLAN_FILE = "plan.json"
PLAN_FORMAT = 2
RANGE_NAME = "chunk_range"  # the [lo, hi] stored inside each chunk's .npz
_CHUNK_FILE = re.compile(r"^(\d+)-(\d+)\.npz$")
_RECORD_FILE = re.compile(r"^(\d+)-(\d+)\.json$")
# The temporaries of fpijax.io._atomic.atomic_open: ".<name>.<8 characters>.tmp".
_TMP_FILE = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")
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


def plan_checksum(plan: dict) -> str:
    """sha256 (hex) of a plan without its ``checksum`` field (JSON, sorted keys)."""
    body = {k: v for k, v in plan.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def versions() -> dict[str, str]:
    """The versions and build settings a chunk's numbers depend on (a resumed sweep must
    match them): fpijax, jax, jaxlib, and :func:`~fpijax.batch._program_key.build_settings`."""
    from importlib.metadata import PackageNotFoundError, version

    from fpijax.batch._program_key import build_settings

    out = {"fpijax": __version__}
    for name in ("jax", "jaxlib"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "unknown"
    return {**out, **build_settings()}


class ChunkStore:
    """The chunk files of one sweep in ``out/chunks/``; used by process 0 only.

    Make one with :meth:`open`; pass it to :func:`fpijax.sweep` (``store=``), which calls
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
        # key → {name, content, origin}: what the chunks' code is (fpijax/config/_register.py)
        self.declarations: dict | None = None
        self._loaded: dict[tuple[int, int], dict[str, np.ndarray]] = {}

    @property
    def path(self) -> Path:
        return self.out / CHUNKS_DIR

    @property
    def resuming(self) -> bool:
        return self.plan is not None

    def found(self) -> int:
        """How many chunk files the directory holds now."""
        return len(_chunk_names(self.out))

    def _rel(self, name: str) -> str:
        return f"{CHUNKS_DIR}/{name}"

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
          from the chunks' records. ``rebuild_plan=False`` (``--resume`` without
          ``--rebuild-plan``) and None (a library caller) both name that remedy in the
          refusal.
        """
        out = Path(out)
        digest = config_hash(config)
        grid_size = parse_grid(config).size
        declarations = declarations_record(config)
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
                store = cls(out, digest, grid_size)
                store.declarations = declarations
                return store
            store = cls(out, digest, grid_size)
            store.declarations = declarations
            store._open_resume(rebuild_plan)
            return store
        except OSError as exc:
            raise ResultsError(
                f"{out}: cannot read the result directory: {_os_reason(exc)}"
            ) from None

    def _open_resume(self, rebuild_plan: bool | None) -> None:
        out, plan_path = self.out, self.path / PLAN_FILE
        if _kind(out, "manifest.json") is not None:
            self._check_finished()
            self.complete = True
            return
        chunks = _chunk_names(out)
        records = _record_names(out)
        if _kind(out, self._rel(PLAN_FILE)) is not None:
            try:
                plan = _valid_plan(_read_json(out, self._rel(PLAN_FILE), _MAX_PLAN_BYTES))
            except LinkError:
                raise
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
            others = [n for n in list_folder(out, "") if n not in (CHUNKS_DIR, *BOOKKEEPING)]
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
            done = _read_json(self.out, "manifest.json", _MAX_MANIFEST_BYTES)
            if not isinstance(done, dict):
                raise ResultsError(f"holds a JSON {type(done).__name__}, not an object")
            theirs = done.get("config_hash")
            if theirs is None and isinstance(done.get("config"), dict):
                theirs = config_hash(done["config"])
            if not isinstance(theirs, str):
                raise ResultsError("records no config_hash")
        except LinkError:
            raise
        except ResultsError as exc:
            chunks = _chunk_names(self.out)
            hint = (
                f"{self.path} still holds {len(chunks)} chunk(s) of the sweep: remove "
                f"{path} and pass --resume again to finish it from them, or pass --force "
                "to start over"
                if chunks and _kind(self.out, self._rel(PLAN_FILE)) is not None
                else "pass --force to run the sweep again, or choose another --out"
            )
            raise ResultsError(
                f"{path}: {exc}, so it is not the record of a finished sweep; {hint}"
            ) from None
        if theirs != self.config_hash:
            raise ResultsError(_mismatch(self.out, "finished sweep", theirs, self.config_hash))
        self._check_declarations(done.get("declarations"), "finished sweep")
        if _kind(self.out, "summary.npz") is None:
            raise ResultsError(
                f"{self.out}: manifest.json says the sweep finished, but summary.npz is "
                "missing; pass --force to run the sweep again, or choose another --out"
            )

    def _check_declarations(self, recorded, what: str) -> None:
        """Refuse where a declaration's content differs from the one the run there used
        (the config names it alike, so its hash cannot tell)."""
        if self.declarations is None or recorded is None:
            return  # a library caller without a config, or a record from before the field
        if not isinstance(recorded, dict):
            raise ResultsError(f"{self.out}: the {what}'s declarations record is not an object")
        changes = declaration_changes(recorded, self.declarations)
        if changes:
            raise ResultsError(
                f"{self.out}: the {what} there ran other code: " + "; ".join(changes)
                + ". Its chunks would mix two bodies of the declaration: pass --force to "
                "start over, or restore the code it ran"
            )

    def _check_plan(self, plan: dict, plan_path: Path) -> None:
        if plan["config_hash"] != self.config_hash:
            raise ResultsError(
                _mismatch(self.out, "interrupted sweep", plan["config_hash"], self.config_hash)
            )
        self._check_declarations(plan.get("declarations"), "interrupted sweep")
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

    def _rebuild(self, records: list[str], why: str) -> dict:
        """The plan the chunk records agree on, written to plan.json (with a warning)."""
        plans: dict[str, dict] = {}
        used = 0
        for name in records:
            try:
                record = _read_json(self.out, self._rel(name), _MAX_PLAN_BYTES)
                plan = _valid_plan(record.get("plan") if isinstance(record, dict) else None)
            except LinkError:
                raise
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
        write_json(self.path / PLAN_FILE, plan, root=self.out)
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
        computed again, with a :class:`ChunkWarning`; so are a killed write's temporaries
        and a record whose ``.npz`` was never written, silently. Every file is checked
        before the first is removed (a link is refused, :class:`LinkError`), and only files
        fpijax wrote are removed (:func:`fpijax.io._removal.remove_files`).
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
            if self.declarations is not None:
                plan["declarations"] = self.declarations
            plan["checksum"] = plan_checksum(plan)
            self.plan = plan
            write_json(self.path / PLAN_FILE, self.plan, root=self.out)
        elif self.plan["points"] != points:
            raise ResultsError(
                f"{self.path / PLAN_FILE}: {self.plan['points']} points, but "
                f"the sweep has {points}; pass --force to start over"
            )
        batch = int(self.plan["batch_size"])
        expected = {(lo, min(lo + batch, points)) for lo in range(0, points, batch)}
        self._loaded.clear()
        entries = list_folder(self.out, CHUNKS_DIR)
        present = set(entries)
        doomed: list[str] = []
        for name in entries:
            p = self.path / name
            if _TMP_FILE.match(name):
                doomed.append(name)  # left by a write that was killed
                continue
            m = _CHUNK_FILE.match(name) or _RECORD_FILE.match(name)
            if not m:
                continue
            lo, hi = int(m[1]), int(m[2])
            if (lo, hi) not in expected:
                if name.endswith(".npz"):
                    warnings.warn(
                        f"{p}: not a chunk of this sweep's plan ({batch} points per chunk); "
                        "ignored",
                        ChunkWarning,
                        stacklevel=2,
                    )
                continue
            if name.endswith(".json"):
                if f"{lo}-{hi}.npz" not in present:
                    _kind(self.out, self._rel(name))  # a link is refused, not removed
                    doomed.append(name)  # the .npz write after it was killed
                continue
            arrays, problem = self._verify(name, lo, hi, names)
            if problem is None:
                self._loaded[(lo, hi)] = arrays
                continue
            warnings.warn(
                f"{p}: {problem}; computing chunk {lo}-{hi} again", ChunkWarning, stacklevel=2
            )
            doomed += [name, f"{lo}-{hi}.json"]
        doomed = [n for n in doomed if n in present]
        foreign = [
            n for n in doomed if not _TMP_FILE.match(n) and not owned(self.out, self._rel(n))
        ]
        if foreign:
            raise ResultsError(
                f"{self.path / foreign[0]} exists and fpijax did not write it (its listing "
                "does not name it): not replacing it; move it away, or choose another --out"
            )
        remove_files(self.out, [self._rel(n) for n in doomed], _is_chunk_name)
        return batch, sorted(self._loaded)

    def _verify(self, name: str, lo: int, hi: int, names: Sequence[str]):
        """(arrays, None) for a chunk that passes every check, else (None, why not). A link
        or special file where the chunk or its record belongs is refused (LinkError)."""
        record_name = f"{lo}-{hi}.json"
        if _kind(self.out, self._rel(record_name)) is None:
            return None, f"no checksum record ({record_name})"
        try:
            record = _read_json(self.out, self._rel(record_name), _MAX_PLAN_BYTES)
        except LinkError:
            raise
        except ResultsError as exc:
            return None, f"its checksum record {record_name} is unreadable ({exc})"
        if not isinstance(record, dict):
            return None, f"its checksum record {record_name} is not a JSON object"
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
            data = read_file(self.out, self._rel(name))
        except (FileNotFoundError, NotADirectoryError):
            return None, "gone"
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
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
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
        write_json(self.path / f"{lo}-{hi}.json", record, root=self.out)
        write_bytes(self.path / f"{lo}-{hi}.npz", data, root=self.out)

    def remove(self) -> None:
        """Remove the chunk files (after the merged result is written): only those fpijax
        wrote, and ``chunks/`` itself if that empties it (a file of the user's there stays,
        with a warning)."""
        remove_written(self.out, CHUNKS_DIR, _is_chunk_name)


def _is_chunk_name(name: str) -> bool:
    """A name fpijax gives a file of chunks/ (outside a claimed directory, the only ones
    it removes there)."""
    return name == PLAN_FILE or bool(_CHUNK_FILE.match(name) or _RECORD_FILE.match(name))


def _kind(out: Path, rel: str) -> str | None:
    """ "file", "dir" or None for ``out/rel``; LinkError for a link or special file."""
    kind = entry_kind(out, rel)
    if kind == "link":
        raise LinkError(
            f"{Path(out) / rel} is a symbolic link or special file, where fpijax keeps its "
            "own file; fpijax never follows, writes through or removes it: remove it "
            "yourself, or choose another --out"
        )
    return kind


def _chunk_names(out: Path) -> list[str]:
    return [n for n in list_folder(out, CHUNKS_DIR) if _CHUNK_FILE.match(n)]


def _record_names(out: Path) -> list[str]:
    return [n for n in list_folder(out, CHUNKS_DIR) if _RECORD_FILE.match(n)]


def _read_json(out: Path, rel: str, limit: int) -> Any:
    """The JSON in ``out/rel``; ResultsError (a short reason) if it cannot be read as JSON,
    LinkError (not a short reason: a refusal) if it is a link or special file."""
    try:
        if _kind(out, rel) != "file":
            raise ResultsError("not a regular file")
        text = read_file(out, rel, limit).decode("utf-8")
        return json.loads(text)
    except LinkError:
        raise
    except ResultsError as exc:
        raise ResultsError(str(exc).removeprefix(f"{Path(out) / rel}: ")) from None
    except OSError as exc:
        raise ResultsError(f"unreadable ({_os_reason(exc)})") from None
    except UnicodeDecodeError:
        raise ResultsError("not UTF-8 text") from None
    except RecursionError:
        raise ResultsError("nested too deeply") from None
    except ValueError as exc:  # json.JSONDecodeError
        raise ResultsError(f"not valid JSON (truncated or edited? {str(exc)[:120]})") from None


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
        return (
            f"Restore {PLAN_FILE}, rebuild it from the chunks' checksummed records "
            "(--resume --rebuild-plan; rebuild_plan=True in Python), or pass --force to "
            "discard the chunks and start over"
        )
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
