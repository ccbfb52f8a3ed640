"""Files and result directories: atomic writes, a lock, and a listing of what fpijax wrote.

**Atomic files.** A file is first written to a temporary name in the same directory
(``.<name>.<random>.tmp``), flushed to disk, then renamed over its final name (``os.replace``
is atomic on POSIX), so an interrupted run never leaves a half-written file under a final
name.

**Result directories** (:func:`prepare_directory`, :func:`claim`, :func:`release`):

- *A lock.* A writer holds ``DIR/.fpijax.lock``: an ``fcntl.flock`` on it, with the holder's
  pid, host, command and start time written in it. A second writer gets ResultsError (the
  CLI exits 2) at once, naming the holder. The kernel drops a flock when its process dies,
  however it dies, so the lock of a killed process is taken over, with a
  :class:`DirectoryWarning` that names it. The file is removed when the writer finishes.
- *A listing of what fpijax wrote*, ``DIR/fpijax-files.jsonl``: one JSON record per line,
  appended and flushed to disk *before* each file or folder is created, so it lists even
  the files of a run killed half-way. When the writer finishes, it is rewritten atomically
  to what is there, ending with ``{"complete": true}``.
- *Refusals before computing.* A directory that holds anything is refused unless ``force``
  (or a sweep's ``--resume``). ``force`` removes exactly the files and folders that the
  listing names, never another one; a directory with entries but no listing (the user's
  own folder, or results of an fpijax without listings) is refused even with ``force``.
  Files of the user's beside fpijax's stay, and a writer never replaces a file it did not
  list.
- An ``--out`` that is a file, lies under a file, or cannot be written, is refused.

No JAX and no matplotlib here.
"""

from __future__ import annotations

import atexit
import io
import json
import os
import re
import socket
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml


class ResultsError(RuntimeError):
    """A result directory that cannot be written or read as asked."""


class FiguresWarning(UserWarning):
    """Figures could not be drawn or written; the results themselves are complete."""


class DirectoryWarning(UserWarning):
    """A note on a result directory: a lock taken over, files of the user's left in place."""


# ---------------------------------------------------------------------------------------
# Atomic files
# ---------------------------------------------------------------------------------------


@contextmanager
def atomic_open(path: Path, mode: str = "wb") -> Iterator[Any]:
    """Open a temporary sibling of ``path`` for writing; rename it over ``path`` on success.

    Inside a claimed result directory the path is first entered in its listing, and a file
    there that fpijax did not write is never replaced (ResultsError).
    """
    path = Path(path)
    _record(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: Path, data: bytes) -> None:
    with atomic_open(path, "wb") as f:
        f.write(data)


def write_text(path: Path, text: str) -> None:
    write_bytes(path, text.encode())


def write_json(path: Path, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue())


def write_yaml(path: Path, obj: Any) -> None:
    write_text(path, yaml.safe_dump(obj, sort_keys=False))


def write_figure(path: Path, fig) -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, format=path.suffix.lstrip("."), dpi=120)
    write_bytes(path, buffer.getvalue())


def write_figures(out: Path, make: Callable[[], Mapping[str, Any]]) -> list[str]:
    """Draw figures with ``make()`` (name → Figure) and write each as ``out/<name>.png``.

    Figures never take results down with them: a figure that cannot be drawn or written is
    a :class:`FiguresWarning`, and the others are still written. Returns the names written.
    """
    try:
        from fpijax import plots

        figures = make()
    except Exception as exc:  # noqa: BLE001 - any plotting failure is only a warning
        warnings.warn(
            f"figures not drawn ({type(exc).__name__}: {short_message(exc)}); the results in {out} "
            "are complete",
            FiguresWarning,
            stacklevel=2,
        )
        return []
    written = []
    for name, fig in figures.items():
        try:
            write_figure(Path(out) / f"{name}.png", fig)
            written.append(name)
        except Exception as exc:  # noqa: BLE001
            warnings.warn(
                f"figure {name}.png not written ({type(exc).__name__}: {short_message(exc)}); "
                f"the results in {out} are complete",
                FiguresWarning,
                stacklevel=2,
            )
        finally:
            try:
                plots.close(fig)
            except Exception:  # noqa: BLE001
                pass
    return written


def short_message(exc: BaseException, limit: int = 300) -> str:
    text = str(exc).replace("\n", " ")
    return text if len(text) <= limit else text[:limit] + "…"


# ---------------------------------------------------------------------------------------
# Result directories: a lock, a listing of what fpijax wrote, refusals before computing
# ---------------------------------------------------------------------------------------

LISTING = "fpijax-files.jsonl"
LOCK = ".fpijax.lock"
BOOKKEEPING = frozenset({LISTING, LOCK})
LISTING_FORMAT = 1
# atomic_open's temporaries: mkstemp(prefix=".<name>.", suffix=".tmp") adds 8 characters.
_TMP = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")

# The files each writer produces (checked for clashes with a user's files before computing).
RUN_FILES = ("summary.json", "traces.npz", "config.yaml")
SWEEP_FILES = ("summary.npz", "summary.csv", "manifest.json")
# What a sweep's --resume may adopt in a directory written without a listing.
_SWEEP_ENTRIES = ("chunks", *SWEEP_FILES)


@dataclass
class _Listing:
    files: set[str] = field(default_factory=set)
    dirs: set[str] = field(default_factory=set)
    command: str | None = None
    holder: dict | None = None
    complete: bool = False


@dataclass
class _Claim:
    root: Path  # absolute
    real: str  # os.path.realpath(root), the registry key
    fd: int
    command: str
    depth: int = 1
    files: set[str] = field(default_factory=set)  # listed, relative POSIX paths
    dirs: set[str] = field(default_factory=set)
    created: list[Path] = field(default_factory=list)  # folders this claim made, outermost first
    header: bool = False  # this session's header line is in the listing
    prepared: bool = False  # prepare_directory has checked (and cleared) it for this claim


_CLAIMS: dict[str, _Claim] = {}


def _holder_record(command: str) -> dict:
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "command": command,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def _describe_holder(h: dict | None) -> str:
    if not h:
        return "another fpijax process (it is starting; its details are not written yet)"
    alive = ""
    if h.get("host") == socket.gethostname() and isinstance(h.get("pid"), int):
        try:
            os.kill(h["pid"], 0)
            alive = ", running"
        except ProcessLookupError:
            alive = ", not running"
        except OSError:
            pass
    return (
        f"pid {h.get('pid')} on {h.get('host')} (fpijax {h.get('command')}, since "
        f"{h.get('started')}{alive})"
    )


def _read_holder(fd: int) -> dict | None:
    try:
        raw = os.pread(fd, 4096, 0)
        holder = json.loads(raw.decode()) if raw.strip() else None
    except (OSError, ValueError):
        return None
    return holder if isinstance(holder, dict) else None


def _lock(root: Path, command: str) -> int:
    """flock ``root/.fpijax.lock`` (ResultsError at once if another process holds it)."""
    path = root / LOCK
    for _ in range(10):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise ResultsError(
                f"{root}: cannot be written ({exc.strerror}); choose another --out"
            ) from None
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise ResultsError(
                f"{root} is being written by {_describe_holder(holder)}; wait until it "
                "finishes, or choose another --out"
            ) from None
        except OSError as exc:
            os.close(fd)
            raise ResultsError(
                f"{root}: cannot lock {LOCK} ({exc.strerror}); this file system does not "
                "support flock: choose an --out on a local disk"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # its holder removed it between our open and our lock: again
            os.close(fd)
            continue
        stale = _read_holder(fd)
        if stale is not None:
            warnings.warn(
                f"{root} was left locked by {_describe_holder(stale)}, which stopped without "
                "finishing; taking it over",
                DirectoryWarning,
                stacklevel=4,
            )
        data = json.dumps(_holder_record(command)).encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, data, 0)
        os.fsync(fd)
        return fd
    raise ResultsError(f"{root}: could not take its lock {LOCK} (it kept changing)")


def _check_target(out: Path) -> list[Path]:
    """Refuse an ``out`` that is a file, lies under a file or cannot be written; return the
    folders that must be made for it (outermost first)."""
    if out.exists() and not out.is_dir():
        raise ResultsError(f"{out} is a file, not a directory; choose another --out")
    missing = []
    anc = out
    while not anc.exists():
        if anc.is_symlink():
            raise ResultsError(f"{anc} is a broken symbolic link; choose another --out")
        missing.append(anc)
        if anc.parent == anc:
            break
        anc = anc.parent
    if anc.exists() and not anc.is_dir():
        raise ResultsError(f"cannot create {out}: {anc} is a file; choose another --out")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ResultsError(
            f"cannot write to {anc if missing else out} (permission denied); choose another --out"
        )
    return list(reversed(missing))


def check_target(out: str | Path) -> None:
    """Refuse (ResultsError) an ``out`` that is a file, lies under a file or cannot be
    written; changes nothing. :func:`claim` checks the same, and then creates it."""
    _check_target(Path(os.path.abspath(out)))


def _find_claim(path: Path) -> tuple[_Claim, str] | None:
    """The innermost claim holding ``path``, and the path relative to its root."""
    real = os.path.realpath(path)
    best = None
    for key, c in _CLAIMS.items():
        if real.startswith(key + os.sep) and (best is None or len(key) > len(best.real)):
            best = c
    if best is None:
        return None
    return best, Path(os.path.relpath(real, best.real)).as_posix()


def _append(claim: _Claim, records: list[dict]) -> None:
    if not claim.header:
        header = {"fpijax": LISTING_FORMAT, **_holder_record(claim.command)}
        records = [header, *records]
        claim.header = True
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
    fd = os.open(claim.root / LISTING, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
    try:
        os.write(fd, text.encode())
        os.fsync(fd)
    finally:
        os.close(fd)


def _record_dirs(claim: _Claim, rel_dir: str) -> list[dict]:
    """Listing records for the folders of ``rel_dir`` that do not exist yet."""
    records = []
    parts = [] if rel_dir in ("", ".") else rel_dir.split("/")
    for i in range(1, len(parts) + 1):
        d = "/".join(parts[:i])
        if d not in claim.dirs and not (claim.root / d).is_dir():
            claim.dirs.add(d)
            records.append({"dir": d})
    return records


def _record(path: Path) -> None:
    """Enter ``path`` in the listing of the claim that holds it, before it is written."""
    found = _find_claim(path)
    if found is None:
        return
    claim, rel = found
    if rel in BOOKKEEPING:
        return
    if rel not in claim.files and os.path.lexists(path):
        raise ResultsError(
            f"{path} exists and fpijax did not write it: not replacing it; move it away or "
            "choose another --out"
        )
    records = _record_dirs(claim, os.path.dirname(rel))
    if rel not in claim.files:
        claim.files.add(rel)
        records.append({"file": rel})
    if records:
        _append(claim, records)


def _safe_rel(rel: Any) -> bool:
    if not isinstance(rel, str) or not rel or "\x00" in rel or rel.startswith("/"):
        return False
    parts = rel.split("/")
    return all(p not in ("", ".", "..") for p in parts)


def read_listing(root: Path) -> _Listing | None:
    """The listing of ``root`` (None without one); ResultsError if it cannot be trusted."""
    path = Path(root) / LISTING
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ResultsError(f"{path}: unreadable ({exc.strerror})") from None
    listing = _Listing()
    lines = raw.split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line.decode())
            if not isinstance(rec, dict):
                raise ValueError("not a record")
        except (ValueError, UnicodeDecodeError):
            if i == len(lines) - 1:
                continue  # a last line cut short by a kill: nothing was written after it
            raise ResultsError(
                f"{path}: line {i + 1} is not a listing record, so fpijax cannot tell its "
                "files from yours; remove the files yourself, or choose another --out"
            ) from None
        for kind in ("file", "dir"):
            if kind in rec:
                if not _safe_rel(rec[kind]):
                    raise ResultsError(
                        f"{path}: line {i + 1} names {str(rec[kind])[:200]!r}, not a path "
                        "inside the directory; remove the files yourself, or choose another --out"
                    )
                (listing.files if kind == "file" else listing.dirs).add(rec[kind])
        if "fpijax" in rec:
            listing.command = rec.get("command")
            listing.holder = rec
            listing.complete = False
        if rec.get("complete") is True:
            listing.complete = True
    return listing


def _entries(root: Path) -> list[str]:
    """Names in ``root`` other than the lock and the listing."""
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if p.name not in BOOKKEEPING)


def is_empty(out: str | Path) -> bool:
    """Whether ``out`` is missing or holds nothing but fpijax's lock and listing."""
    return not _entries(Path(out))


def _inside(root: Path, path: Path) -> bool:
    """Whether ``path``'s folder is ``root`` or inside it, links resolved."""
    parent, top = os.path.realpath(path.parent), os.path.realpath(root)
    return parent == top or parent.startswith(top + os.sep)


def _remove_listed(root: Path, listing: _Listing, keep: tuple[str, ...] = ()) -> None:
    """Remove the files and (emptied) folders of ``listing``, except under ``keep``."""
    kept = lambda rel: rel.split("/")[0] in keep  # noqa: E731
    for rel in sorted(listing.files, reverse=True):
        if kept(rel):
            continue
        p = root / rel
        if not _inside(root, p):
            continue  # a folder of the listing replaced by a link out of the directory
        if p.is_symlink() or p.is_file():
            p.unlink(missing_ok=True)
        d = p.parent  # the temporaries of a write that was killed
        if d.is_dir() and not d.is_symlink():
            for q in d.iterdir():
                m = _TMP.match(q.name)
                if m and m["name"] == p.name and q.is_file():
                    q.unlink(missing_ok=True)
    for rel in sorted(listing.dirs, key=lambda r: r.count("/"), reverse=True):
        if kept(rel):
            continue
        p = root / rel
        if p.is_symlink() or not p.is_dir() or not _inside(root, p):
            continue
        nested = read_listing(p) if (p / LISTING).exists() else None
        if nested is not None:  # a result directory fpijax wrote inside this one
            _remove_listed(p, nested)
            (p / LISTING).unlink(missing_ok=True)
        if (p / LOCK).exists() and not _locked(p):
            (p / LOCK).unlink(missing_ok=True)
        try:
            p.rmdir()
        except OSError:
            pass  # it holds files fpijax did not write: they stay


def _locked(root: Path) -> bool:
    import fcntl

    try:
        fd = os.open(root / LOCK, os.O_RDWR | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


def lock_holder(out: str | Path) -> str | None:
    """Who holds ``out``'s lock now (a description), or None if nobody does."""
    root = Path(out)
    if not (root / LOCK).exists():
        return None
    key = os.path.realpath(root)
    if key in _CLAIMS:
        return f"this process (pid {os.getpid()})"
    if not _locked(root):
        return None
    try:
        fd = os.open(root / LOCK, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return _describe_holder(None)
    try:
        return _describe_holder(_read_holder(fd))
    finally:
        os.close(fd)


# The command named in lock files and listings when a writer does not name one (the CLI
# sets it to its subcommand with set_default_command).
_DEFAULT_COMMAND = ["fpijax"]


def set_default_command(command: str) -> None:
    """Name the writer in lock files and listings (the CLI sets its subcommand)."""
    _DEFAULT_COMMAND[0] = str(command)


def claim(out: str | Path, command: str | None = None) -> Path:
    """Take ``out`` for writing: create it (and its parents), take its lock, and enter what
    this process writes there in its listing. Re-entrant within a process; each call needs
    a :func:`release`. Raises ResultsError (before anything is written) if ``out`` is a
    file, lies under one, cannot be written, or another process holds it."""
    command = command or _DEFAULT_COMMAND[0]
    root = Path(os.path.abspath(out))
    key = os.path.realpath(root)
    if key in _CLAIMS:
        _CLAIMS[key].depth += 1
        return root
    missing = _check_target(root)
    parent = _find_claim(root)
    if parent is not None and missing:  # a result folder inside a claimed one (points/…)
        pclaim, rel = parent
        records = _record_dirs(pclaim, rel)
        if records:
            _append(pclaim, records)
    created = []
    try:
        for d in missing:
            d.mkdir()
            created.append(d)
    except OSError as exc:
        for d in reversed(created):
            _rmdir(d)
        raise ResultsError(f"cannot create {root} ({exc.strerror}); choose another --out") from None
    try:
        fd = _lock(root, command)
    except BaseException:
        for d in reversed(created):
            _rmdir(d)
        raise
    c = _Claim(root, os.path.realpath(root), fd, command, created=created)
    _CLAIMS[c.real] = c
    return root


def _rmdir(d: Path) -> None:
    try:
        d.rmdir()
    except OSError:
        pass


def release(out: str | Path, complete: bool = True) -> None:
    """Give back a :func:`claim`. The last release of a claim rewrites the listing to what is
    there (ending it with ``{"complete": true}`` if ``complete``), removes the lock, and
    removes the folders the claim created if they were left empty."""
    key = os.path.realpath(os.path.abspath(out))
    c = _CLAIMS.get(key)
    if c is None:
        return
    c.depth -= 1
    if c.depth > 0:
        return
    del _CLAIMS[key]
    try:
        if c.header:  # this claim wrote to the listing (else it is a previous writer's)
            _finish_listing(c, complete)
    finally:
        try:
            (c.root / LOCK).unlink(missing_ok=True)
        finally:
            os.close(c.fd)
        for d in reversed(c.created):
            _rmdir(d)


def release_all(complete: bool = True) -> None:
    """Release every claim this process holds (the CLI calls it before it exits)."""
    for key in list(_CLAIMS):
        c = _CLAIMS.get(key)
        if c is not None:
            c.depth = 1
            release(c.root, complete)


def _finish_listing(c: _Claim, complete: bool) -> None:
    files = sorted(f for f in c.files if os.path.lexists(c.root / f))
    dirs = sorted(d for d in c.dirs if (c.root / d).is_dir())
    if not files and not dirs:
        (c.root / LISTING).unlink(missing_ok=True)
        return
    if not complete:
        return  # keep every line: an unfinished writer's listing names all it may have made
    header = {"fpijax": LISTING_FORMAT, **_holder_record(c.command)}
    records = [header, *({"dir": d} for d in dirs), *({"file": f} for f in files)]
    records.append({"complete": True})
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
    tmp = c.root / f".{LISTING}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, c.root / LISTING)


atexit.register(release_all, False)


def _what(root: Path, entries: list[str], listing: _Listing | None) -> str:
    """What a directory holds, in words, for a refusal."""
    names = set(entries)
    if "manifest.json" in names:
        return "a finished sweep (manifest.json)"
    if (root / "chunks" / "plan.json").exists():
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
    return _names(entries)


def _names(entries: list[str], limit: int = 5) -> str:
    shown = ", ".join(entries[:limit]) + (
        f" and {len(entries) - limit} more" if len(entries) > limit else ""
    )
    return f"{len(entries)} entr{'y' if len(entries) == 1 else 'ies'} ({shown})"


def prepare_directory(
    out: str | Path,
    force: bool,
    keep: tuple[str, ...] = (),
    *,
    command: str | None = None,
    resume: bool = False,
    produces: tuple[str, ...] = (),
) -> None:
    """Claim ``out`` (:func:`claim`) and make it ready for a writer, before computing.

    - An empty (or missing) directory is taken as it is.
    - A directory that holds anything is refused unless ``force`` or ``resume``; the message
      says what it holds and what works (``--resume`` only for a sweep's interrupted run).
    - ``force`` removes the files and folders that the directory's listing names (except
      under ``keep``), and nothing else. Without a listing it is refused: fpijax cannot tell
      its own files from the user's. Files of the user's beside a listing stay, with a
      warning; if one of them has the name of a file the writer ``produces``, it is refused.
    - ``resume`` keeps everything, and the listing goes on from where it was.

    The claim stays held: the writer calls :func:`release` when done (or the process's
    exit releases it). On a refusal the claim is released here.
    """
    root = claim(out, command)
    c = _CLAIMS[os.path.realpath(root)]
    command = command or c.command
    try:
        _prepare(root, c, force, keep, command, resume, produces)
        c.prepared = True
    except BaseException:
        release(root, complete=False)
        raise


def _prepare(root, c, force, keep, command, resume, produces) -> None:
    entries = _entries(root)
    listing = read_listing(root) if (root / LISTING).exists() else None
    theirs = _Listing() if listing is None else listing
    ours = {f.split("/")[0] for f in (c.files | theirs.files)} | {
        d.split("/")[0] for d in (c.dirs | theirs.dirs)
    }
    if not entries:
        if listing is not None and not c.header:
            (root / LISTING).unlink(missing_ok=True)  # lists nothing that is still there
        return
    if resume:
        c.files |= theirs.files
        c.dirs |= theirs.dirs
        return
    if not force:
        raise ResultsError(_refusal(root, command, entries, listing))
    unlisted = [e for e in entries if e not in ours and not _ours_tmp(e, ours)]
    if listing is None and not c.header and unlisted == entries and not c.prepared:
        raise ResultsError(
            f"{root} holds {_names(entries)} that fpijax did not write (there is no "
            f"{LISTING} naming fpijax's files); fpijax never deletes files it did not "
            "write, not even with --force: choose another --out, or empty the directory "
            "yourself"
        )
    _remove_listed(root, _Listing(files=c.files | theirs.files, dirs=c.dirs | theirs.dirs), keep)
    kept_files = {f for f in c.files | theirs.files if f.split("/")[0] in keep}
    kept_dirs = {d for d in c.dirs | theirs.dirs if d.split("/")[0] in keep}
    if not c.header:
        (root / LISTING).unlink(missing_ok=True)
    c.files, c.dirs = set(), set()
    if kept_files or kept_dirs:
        c.files, c.dirs = kept_files, kept_dirs
        _append(
            c,
            [*({"dir": d} for d in sorted(kept_dirs)), *({"file": f} for f in sorted(kept_files))],
        )
    left = _entries(root)
    clash = [n for n in produces if n in left and n not in c.files]
    if clash:
        raise ResultsError(
            f"{root} holds {', '.join(clash)}, which fpijax did not write (it is not in "
            f"{LISTING}); fpijax does not replace it: move it away, or choose another --out"
        )
    users = [e for e in left if e not in {f.split("/")[0] for f in c.files | c.dirs}]
    if users and not c.prepared:
        warnings.warn(
            f"{root}: --force left {_names(users)} in place: "
            f"{'it is, or holds,' if len(users) == 1 else 'they are, or hold,'} files "
            "fpijax did not write",
            DirectoryWarning,
            stacklevel=3,
        )


def _ours_tmp(name: str, ours: set[str]) -> bool:
    m = _TMP.match(name)
    return bool(m) and m["name"] in ours


def _refusal(root: Path, command: str, entries: list[str], listing: _Listing | None) -> str:
    what = _what(root, entries, listing)
    interrupted = (root / "chunks" / "plan.json").exists() and "manifest.json" not in entries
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
    """For ``--resume`` of a sweep written without a listing: enter its chunk files and its
    sweep outputs in the listing of this process's claim (the resume has checked them)."""
    root = Path(os.path.abspath(out))
    c = _CLAIMS.get(os.path.realpath(root))
    if c is None:
        return
    records = []
    for name in _SWEEP_ENTRIES:
        p = root / name
        if p.is_dir() and not p.is_symlink():
            if name not in c.dirs:
                c.dirs.add(name)
                records.append({"dir": name})
            for q in sorted(p.iterdir()):
                rel = f"{name}/{q.name}"
                if q.is_file() and rel not in c.files:
                    c.files.add(rel)
                    records.append({"file": rel})
        elif p.is_file() and name not in c.files:
            c.files.add(name)
            records.append({"file": name})
    if records:
        _append(c, records)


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
    on entry, :func:`release` on exit (the listing marked complete only without an
    exception). What every writer of a result directory should use."""
    prepare_directory(out, force, keep, command=command, produces=produces)
    ok = False
    try:
        yield Path(out)
        ok = True
    finally:
        release(out, complete=ok)
