"""Files and result directories: atomic writes, a lock, and a listing of what fpijax wrote.

**Atomic files.** A file is first written to a temporary name in the same directory
(``.<name>.<8 random characters>.tmp``), flushed to disk, then renamed over its final name
(``os.replace`` is atomic on POSIX), so an interrupted run never leaves a half-written file
under a final name.

**No link is followed inside a result directory** (issue 19). Its root is opened once, when
it is claimed (following the ``--out`` path the user gave); every file below it is then
written, locked, read and removed relative to a directory descriptor (``dir_fd=``), each
folder opened with ``O_NOFOLLOW | O_DIRECTORY`` and each file with ``O_NOFOLLOW``, at every
level (``O_NOFOLLOW`` alone protects only the last component). A symbolic link, a FIFO, a
device or a socket where fpijax expects its own file or folder is refused with
:class:`LinkError` (exit 2), naming it; so is a lock or listing with other hard links (both
are written in place). fpijax never writes through, truncates, appends to or removes one,
and removes nothing it did not list (no tree removals).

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
- *Refusals before computing, and before removing.* A directory that holds anything is
  refused unless ``force`` (or a sweep's ``--resume``). ``force`` removes exactly the files
  and folders that the listing names, never another one; a directory with entries but no
  listing (the user's own folder, or results of an fpijax without listings) is refused even
  with ``force``. Everything that could refuse (a link, a nested listing that cannot be
  trusted, a user's file with a name the writer produces) is decided before the first
  removal. Files of the user's beside fpijax's stay, and a writer never replaces a file it
  did not list.
- An ``--out`` that is a file, lies under a file, or cannot be written (permission denied,
  a read-only file system), is refused. A write that fails (a full disk) names its file.

No JAX and no matplotlib here.
"""

from __future__ import annotations

import atexit
import errno
import io
import json
import os
import random
import re
import socket
import stat
import string
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import DirectoryWarning, FiguresWarning, LinkError, ResultsError, clip, describe
from fpijax._filekind import file_kind
from fpijax._yaml import dumps

# ---------------------------------------------------------------------------------------
# Descriptor-relative access: below a result directory's root, no link is followed
# ---------------------------------------------------------------------------------------

_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | _CLOEXEC
_TMP_CHARS = string.ascii_lowercase + string.digits + "_"
_RANDOM = random.SystemRandom()


def _foreign(path: Path, what: str, expected: str = "file") -> LinkError:
    return LinkError(
        f"{path} is {what}, where fpijax expects its own {expected}; fpijax never follows, "
        "writes through or removes it: remove it yourself, or choose another --out"
    )


def _lstat(dirfd: int, name: str) -> os.stat_result | None:
    try:
        return os.stat(name, dir_fd=dirfd, follow_symlinks=False)
    except FileNotFoundError:
        return None


def _open_root(root: Path) -> int:
    """A descriptor of the folder ``root`` itself (the user's path, links in it followed)."""
    return os.open(root, os.O_RDONLY | os.O_DIRECTORY | _CLOEXEC)


def _open_folder(dirfd: int, name: str, where: Path) -> int:
    """Open the folder ``name`` in ``dirfd``, never through a link (LinkError for a link or
    special file, NotADirectoryError for a file, FileNotFoundError if missing)."""
    try:
        return os.open(name, _DIR_FLAGS, dir_fd=dirfd)
    except OSError as exc:
        if exc.errno not in (errno.ELOOP, errno.ENOTDIR, errno.EMLINK):
            raise
        st = _lstat(dirfd, name)
        if st is None:
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(where)) from None
        if stat.S_ISREG(st.st_mode):
            raise NotADirectoryError(errno.ENOTDIR, "Not a directory", str(where)) from None
        raise _foreign(where, file_kind(st.st_mode), "folder") from None


def _walk(base: int, parts: Iterable[str], where: Path, make: Callable | None = None) -> int:
    """A new descriptor of the folder ``base/parts...``, each level opened without following
    a link. ``make(i)`` is called before a missing level ``i`` is created (None: a missing
    level is FileNotFoundError)."""
    fd = os.dup(base)
    try:
        for i, part in enumerate(parts):
            here = where / part
            try:
                nfd = _open_folder(fd, part, here)
            except FileNotFoundError:
                if make is None:
                    raise
                make(i)
                try:
                    os.mkdir(part, 0o777, dir_fd=fd)
                except FileExistsError:
                    pass
                nfd = _open_folder(fd, part, here)
            os.close(fd)
            fd, where = nfd, here
        return fd
    except BaseException:
        os.close(fd)
        raise


def _parts(rel: str) -> list[str]:
    return [p for p in rel.split("/") if p] if rel not in ("", ".") else []


@contextmanager
def _located(
    path: Path, root: str | Path | None = None, make: bool = False
) -> Iterator[tuple[int, list[str], Any, Path]]:
    """(descriptor, parts below it, claim or None, its path) for ``path``: below the claim
    that holds it (found lexically: no link is resolved to find it), else below ``root`` if
    it lies under ``root``, else below its own folder. ``make`` creates that folder (the
    user's path, outside any claim) if it is missing."""
    path = Path(os.path.abspath(path))
    found = _find_claim(path)
    if found is not None:
        c, rel = found
        fd, parts, top = os.dup(c.dirfd), _parts(rel), c.root
    else:
        c = None
        top = Path(os.path.abspath(root)) if root is not None else None
        if top is None or not path.is_relative_to(top):
            top = path.parent
        parts = list(path.relative_to(top).parts)
        if make:
            top.mkdir(parents=True, exist_ok=True)
        fd = _open_root(top)
    try:
        yield fd, parts, c, top
    finally:
        os.close(fd)


def entry_kind(root: str | Path, rel: str) -> str | None:
    """``"file"``, ``"dir"``, ``"link"`` (a link or special file) or None (missing) for
    ``root/rel``; no link followed below ``root`` (LinkError for one on the way)."""
    try:
        with _located(Path(root) / rel, root) as (fd, parts, _, top):
            pfd = _walk(fd, parts[:-1], top)
            try:
                st = _lstat(pfd, parts[-1])
            finally:
                os.close(pfd)
    except (FileNotFoundError, NotADirectoryError):
        return None
    if st is None:
        return None
    if stat.S_ISREG(st.st_mode):
        return "file"
    return "dir" if stat.S_ISDIR(st.st_mode) else "link"


def list_folder(root: str | Path, rel: str) -> list[str]:
    """The sorted names in folder ``root/rel`` ([] if it is missing); LinkError if it, or a
    folder on the way, is a link."""
    try:
        with _located(Path(root) / rel, root) as (fd, parts, _, top):
            dfd = _walk(fd, parts, top)
            try:
                return sorted(os.listdir(dfd))
            finally:
                os.close(dfd)
    except (FileNotFoundError, NotADirectoryError):
        return []


def read_file(root: str | Path, rel: str, limit: int | None = None) -> bytes:
    """The bytes of ``root/rel``, read without following a link at any level below
    ``root``. FileNotFoundError if it is missing; LinkError if it is not a regular file
    (nothing else is opened); ResultsError if larger than ``limit`` bytes."""
    where = Path(root) / rel
    with _located(where, root) as (fd, parts, _, top):
        pfd = _walk(fd, parts[:-1], top)
        try:
            st = _lstat(pfd, parts[-1])
            if st is None:
                raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(where))
            if not stat.S_ISREG(st.st_mode):
                raise _foreign(where, file_kind(st.st_mode))
            ffd = os.open(parts[-1], os.O_RDONLY | os.O_NOFOLLOW | _NONBLOCK | _CLOEXEC, dir_fd=pfd)
        finally:
            os.close(pfd)
    try:
        st = os.fstat(ffd)
        if not stat.S_ISREG(st.st_mode):  # swapped between the look and the open
            raise _foreign(where, file_kind(st.st_mode))
        if limit is not None and st.st_size > limit:
            raise ResultsError(f"{where}: {st.st_size} bytes, more than such a file holds")
        chunks = []
        while True:
            chunk = os.read(ffd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
            if limit is not None and sum(map(len, chunks)) > limit:
                raise ResultsError(f"{where}: more than {limit} bytes, more than such a file holds")
        return b"".join(chunks)
    finally:
        os.close(ffd)


# ---------------------------------------------------------------------------------------
# Atomic files
# ---------------------------------------------------------------------------------------


def _write_failure(path: Path, exc: OSError) -> ResultsError:
    """A failed write as a ResultsError that names the file and says what to do."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        why = "no space left on device" if exc.errno == errno.ENOSPC else "disk quota exceeded"
        return ResultsError(f"{path}: not written: {why}; free some space, or choose another --out")
    if exc.errno == errno.EROFS:
        return ResultsError(f"{path}: not written: read-only file system; choose another --out")
    return ResultsError(f"{path}: not written ({exc.strerror or exc}); choose another --out")


@contextmanager
def atomic_open(path: Path, mode: str = "wb", *, root: str | Path | None = None) -> Iterator[Any]:
    """Open a temporary sibling of ``path`` for writing; rename it over ``path`` on success.

    Inside a claimed result directory the path is first entered in its listing, and a file
    there that fpijax did not write is never replaced (ResultsError). Every folder below the
    claim's root (or ``root``, outside a claim) is opened without following links, and is
    created if missing; a link where a folder or the file is expected is a LinkError. An
    operating-system error while writing (a full disk) is a ResultsError naming ``path``.
    """
    path = Path(path)
    try:
        with _located(path, root, make=True) as (fd, parts, c, top):
            pfd = _parent_for_writing(fd, parts, c, top, path)
    except OSError as exc:
        raise _write_failure(path, exc) from None
    name, tmp = Path(os.path.abspath(path)).name, None
    try:
        tmp, tfd = _temporary(pfd, name)
        with os.fdopen(tfd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, name, src_dir_fd=pfd, dst_dir_fd=pfd)
        tmp = None
    except OSError as exc:
        raise _write_failure(path, exc) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp, dir_fd=pfd)
            except OSError:
                pass
        os.close(pfd)


def _temporary(pfd: int, name: str) -> tuple[str, int]:
    """A new temporary ``.<name>.<8 characters>.tmp`` in ``pfd`` (never an existing one)."""
    for _ in range(100):
        tmp = f".{name}.{''.join(_RANDOM.choices(_TMP_CHARS, k=8))}.tmp"
        try:
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | _CLOEXEC
            return tmp, os.open(tmp, flags, 0o666, dir_fd=pfd)
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", name)


def _parent_for_writing(fd: int, parts: list[str], c, top: Path, path: Path) -> int:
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
                nfd = _open_folder(cur, part, top / "/".join(folders[: depth + 1]))
            except FileNotFoundError:
                break
            os.close(cur)
            cur, depth = nfd, depth + 1
        if depth == len(folders):
            existing = _lstat(cur, parts[-1])
    finally:
        os.close(cur)
    if existing is not None and not stat.S_ISREG(existing.st_mode):
        raise _foreign(path, file_kind(existing.st_mode))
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
            _append(c, records)
    return _walk(fd, folders, top, make=lambda i: None)


def write_bytes(path: Path, data: bytes, *, root: str | Path | None = None) -> None:
    with atomic_open(path, "wb", root=root) as f:
        f.write(data)


def write_text(path: Path, text: str, *, root: str | Path | None = None) -> None:
    write_bytes(path, text.encode(), root=root)


def write_json(path: Path, obj: Any, *, root: str | Path | None = None) -> None:
    text = json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n"
    write_text(path, text, root=root)


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def write_npz(path: Path, arrays: dict[str, np.ndarray], *, root: str | Path | None = None) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue(), root=root)


def write_yaml(path: Path, obj: Any) -> None:
    # In the loader's own dialect (YAML 1.2 core schema): PyYAML's 1.1 writer leaves '1e3'
    # or '0o17' unquoted, which the loader then reads back as numbers.
    write_text(path, dumps(obj))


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
    return clip(str(exc).replace("\n", " "), limit)


# ---------------------------------------------------------------------------------------
# Result directories: a lock, a listing of what fpijax wrote, refusals before computing
# ---------------------------------------------------------------------------------------

LISTING = "fpijax-files.jsonl"
LOCK = ".fpijax.lock"
BOOKKEEPING = frozenset({LISTING, LOCK})
LISTING_FORMAT = 1
# atomic_open's temporaries: ".<name>." + 8 characters of _TMP_CHARS + ".tmp".
_TMP = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")
# A listing is one short line per file: far below this (it is read whole).
_MAX_LISTING_BYTES = 64 << 20

# The files each writer produces (checked for clashes with a user's files before computing).
RUN_FILES = ("summary.json", "traces.npz", "config.yaml")
SWEEP_FILES = ("summary.npz", "summary.csv", "manifest.json")
# What a sweep's --resume may adopt in a directory written without a listing, and the
# names of the files of chunks/ (fpijax.batch._resume) it adopts.
_SWEEP_ENTRIES = ("chunks", *SWEEP_FILES)
_CHUNK_NAMES = re.compile(r"^(?:plan\.json|\d+-\d+\.(?:npz|json))$")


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
    fd: int  # the lock file's
    dirfd: int  # root's: every file below it is reached from here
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
        f"pid {str(h.get('pid'))[:20]} on {str(h.get('host'))[:100]} (fpijax "
        f"{str(h.get('command'))[:40]}, since {str(h.get('started'))[:40]}{alive})"
    )


def _read_holder(fd: int) -> dict | None:
    try:
        raw = os.pread(fd, 4096, 0)
        holder = json.loads(raw.decode()) if raw.strip() else None
    except (OSError, ValueError):
        return None
    return holder if isinstance(holder, dict) else None


def _own_file(dirfd: int, name: str, where: Path) -> None:
    """Refuse (LinkError) what is at ``name`` unless it is missing or a regular file with no
    other hard link: the lock and the listing are written in place."""
    st = _lstat(dirfd, name)
    if st is None:
        return
    if not stat.S_ISREG(st.st_mode):
        raise _foreign(where, file_kind(st.st_mode))
    if st.st_nlink != 1:
        raise _foreign(where, f"a file with {st.st_nlink - 1} other hard link(s)")


def _open_own(dirfd: int, name: str, flags: int, where: Path) -> int:
    """Open the lock or the listing (``flags`` | O_CREAT) without following a link, checked
    by :func:`_own_file` before and after opening."""
    _own_file(dirfd, name, where)
    try:
        fd = os.open(
            name, flags | os.O_CREAT | os.O_NOFOLLOW | _NONBLOCK | _CLOEXEC, 0o666, dir_fd=dirfd
        )
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.EMLINK, errno.ENXIO):
            st = _lstat(dirfd, name)
            raise _foreign(where, file_kind(st.st_mode) if st else "not a file") from None
        raise
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
        os.close(fd)
        raise _foreign(
            where,
            file_kind(st.st_mode)
            if not stat.S_ISREG(st.st_mode)
            else f"a file with {st.st_nlink - 1} other hard link(s)",
        )
    if _NONBLOCK:
        os.set_blocking(fd, True)
    return fd


def _lock(dirfd: int, root: Path, command: str) -> int:
    """flock ``root/.fpijax.lock`` (ResultsError at once if another process holds it)."""
    where = root / LOCK
    for _ in range(10):
        try:
            fd = _open_own(dirfd, LOCK, os.O_RDWR, where)
        except OSError as exc:
            raise ResultsError(
                f"{root}: cannot be written ({_reason(exc)}); choose another --out"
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
        now = _lstat(dirfd, LOCK)
        if now is None or now.st_ino != os.fstat(fd).st_ino:
            os.close(fd)  # its holder removed it between our open and our lock: again
            continue
        try:
            raw = os.pread(fd, 4096, 0)
            stale = _read_holder(fd)
            if raw.strip() and stale is None:
                raise _foreign(where, "a file that is not fpijax's lock (it holds something else)")
            if stale is not None:
                warnings.warn(
                    f"{root} was left locked by {_describe_holder(stale)}, which stopped "
                    "without finishing; taking it over",
                    DirectoryWarning,
                    stacklevel=4,
                )
            data = json.dumps(_holder_record(command)).encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
            os.fsync(fd)
        except OSError as exc:
            os.close(fd)
            raise _write_failure(where, exc) from None
        except BaseException:
            os.close(fd)
            raise
        return fd
    raise ResultsError(f"{root}: could not take its lock {LOCK} (it kept changing)")


def _reason(exc: OSError) -> str:
    if exc.errno == errno.EROFS:
        return "read-only file system"
    return exc.strerror or type(exc).__name__


def _read_only(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & getattr(os, "ST_RDONLY", 1))
    except OSError:
        return False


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
        why = "read-only file system" if _read_only(anc) else "permission denied"
        raise ResultsError(
            f"cannot write to {anc if missing else out} ({why}); choose another --out"
        )
    return list(reversed(missing))


def check_target(out: str | Path) -> None:
    """Refuse (ResultsError) an ``out`` that is a file, lies under a file or cannot be
    written; changes nothing. :func:`claim` checks the same, and then creates it."""
    _check_target(Path(os.path.abspath(checked_path(out, "out"))))


def checked_path(value: Any, what: str) -> str | Path:
    """``value`` if it is a path (str or os.PathLike of str), else ResultsError naming
    ``what``."""
    if isinstance(value, (str, os.PathLike)) and isinstance(os.fspath(value), str):
        if not os.fspath(value) or "\x00" in os.fspath(value):
            raise ResultsError(f"{what}: got {os.fspath(value)[:200]!r}; allowed: a directory path")
        return value
    raise ResultsError(
        f"{what}: got {type(value).__name__} {describe(value)}; allowed: a directory path "
        "(str or pathlib.Path)"
    )




def _find_claim(path: Path) -> tuple[_Claim, str] | None:
    """The innermost claim holding ``path`` and the path relative to its root, found
    lexically (no link resolved: a link below a root must not lead out of it)."""
    p = os.path.abspath(path)
    best, best_len, best_rel = None, -1, ""
    for c in _CLAIMS.values():
        for top in {str(c.root), c.real}:
            if p.startswith(top + os.sep) and len(top) > best_len:
                best, best_len, best_rel = c, len(top), p[len(top) + 1 :]
    if best is None:
        return None
    return best, Path(best_rel).as_posix()


def _append(claim: _Claim, records: list[dict]) -> None:
    if not claim.header:
        header = {"fpijax": LISTING_FORMAT, **_holder_record(claim.command)}
        records = [header, *records]
        claim.header = True
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
    where = claim.root / LISTING
    try:
        fd = _open_own(claim.dirfd, LISTING, os.O_WRONLY | os.O_APPEND, where)
        try:
            os.write(fd, text.encode())
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise _write_failure(where, exc) from None


def _safe_rel(rel: Any) -> bool:
    if not isinstance(rel, str) or not rel or "\x00" in rel or rel.startswith("/"):
        return False
    parts = rel.split("/")
    return all(p not in ("", ".", "..") for p in parts)


def read_listing(root: Path) -> _Listing | None:
    """The listing of ``root`` (None without one); ResultsError if it cannot be trusted
    (LinkError if it is a link)."""
    root = Path(root)
    try:
        with _located(root / LISTING, root) as (fd, parts, _, top):
            pfd = _walk(fd, parts[:-1], top)
            try:
                return _read_listing_at(pfd, root)
            finally:
                os.close(pfd)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise ResultsError(f"{root / LISTING}: unreadable ({exc.strerror})") from None


def _read_listing_at(dirfd: int, root: Path) -> _Listing | None:
    path = root / LISTING
    st = _lstat(dirfd, LISTING)
    if st is None:
        return None
    if not stat.S_ISREG(st.st_mode):
        raise _foreign(path, file_kind(st.st_mode))
    if st.st_size > _MAX_LISTING_BYTES:
        raise ResultsError(f"{path}: {st.st_size} bytes, more than a listing holds")
    try:
        fd = os.open(LISTING, os.O_RDONLY | os.O_NOFOLLOW | _NONBLOCK | _CLOEXEC, dir_fd=dirfd)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.EMLINK):
            raise _foreign(path, "a symbolic link") from None
        raise ResultsError(f"{path}: unreadable ({exc.strerror})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise _foreign(path, file_kind(os.fstat(fd).st_mode))
        with os.fdopen(os.dup(fd), "rb") as f:
            raw = f.read(_MAX_LISTING_BYTES + 1)
    finally:
        os.close(fd)
    listing = _Listing()
    lines = raw.split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line.decode())
            if not isinstance(rec, dict):
                raise ValueError("not a record")
        except (ValueError, UnicodeDecodeError, RecursionError):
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
            listing.command = str(rec.get("command"))[:40] if rec.get("command") else None
            listing.holder = rec
            listing.complete = False
        if rec.get("complete") is True:
            listing.complete = True
    return listing


def _entries_at(dirfd: int) -> list[str]:
    """Names in the folder ``dirfd`` other than the lock and the listing."""
    return sorted(n for n in os.listdir(dirfd) if n not in BOOKKEEPING)


def _entries(root: Path) -> list[str]:
    """Names in ``root`` other than the lock and the listing."""
    c = _CLAIMS.get(os.path.realpath(root))
    if c is not None:
        return _entries_at(c.dirfd)
    if not root.is_dir():
        return []
    fd = _open_root(root)
    try:
        return _entries_at(fd)
    finally:
        os.close(fd)


def is_empty(out: str | Path) -> bool:
    """Whether ``out`` is missing or holds nothing but fpijax's lock and listing."""
    return not _entries(Path(os.path.abspath(out)))


def _has(dirfd: int, rel: str, root: Path) -> bool:
    """Whether ``rel`` exists below ``dirfd`` (no link followed: a link is not there)."""
    parts = _parts(rel)
    try:
        pfd = _walk(dirfd, parts[:-1], root)
    except (OSError, ResultsError):
        return False
    try:
        st = _lstat(pfd, parts[-1])
        return st is not None and not stat.S_ISLNK(st.st_mode)
    finally:
        os.close(pfd)


# --- removing what a listing names, decided before the first removal ------------------------


def _plan_removal(
    dirfd: int,
    root: Path,
    files: set[str],
    dirs: set[str],
    keep: tuple[str, ...] = (),
    prefix: str = "",
) -> list[tuple[str, str]]:
    """What removing the listed ``files`` and (emptied) ``dirs`` below ``dirfd`` takes:
    ("file", rel) and ("dir", rel) steps in order, rels relative to ``dirfd``. Raises
    (before anything is removed) LinkError where a listed file or folder, or one on the way,
    is a link or special file, and ResultsError for a nested result directory whose listing
    cannot be trusted or that another process is writing."""
    kept = lambda rel: rel.split("/")[0] in keep  # noqa: E731
    steps: list[tuple[str, str]] = []
    by_folder: dict[str, set[str]] = {}
    for rel in files:
        if not kept(rel):
            folder, _, name = rel.rpartition("/")
            by_folder.setdefault(folder, set()).add(name)
    for folder in sorted(by_folder, reverse=True):
        names = by_folder[folder]
        at = lambda n: prefix + (f"{folder}/{n}" if folder else n)  # noqa: B023, E731
        try:
            pfd = _walk(dirfd, _parts(folder), root)
        except (FileNotFoundError, NotADirectoryError):
            continue  # the folder is gone, or is a file now: nothing of fpijax's is there
        try:
            for name in sorted(names, reverse=True):
                st = _lstat(pfd, name)
                if st is not None:
                    if stat.S_ISREG(st.st_mode):
                        steps.append(("file", at(name)))
                    elif not stat.S_ISDIR(st.st_mode):
                        raise _foreign(root / at(name)[len(prefix) :], file_kind(st.st_mode))
            for other in os.listdir(pfd):  # the temporaries of a write that was killed
                m = _TMP.match(other)
                if m and m["name"] in names:
                    st = _lstat(pfd, other)
                    if st is not None and stat.S_ISREG(st.st_mode):
                        steps.append(("file", at(other)))
        finally:
            os.close(pfd)
    for rel in sorted(dirs, key=lambda r: r.count("/"), reverse=True):
        if kept(rel):
            continue
        try:
            dfd = _walk(dirfd, _parts(rel), root)
        except (FileNotFoundError, NotADirectoryError):
            continue
        try:
            here = root / rel
            nested = _read_listing_at(dfd, here)
            if nested is not None:  # a result directory fpijax wrote inside this one
                if _locked_at(dfd):
                    raise ResultsError(
                        f"{here} is being written by another fpijax process; wait until it "
                        "finishes, or choose another --out"
                    )
                steps += _plan_removal(dfd, here, nested.files, nested.dirs, (), f"{prefix}{rel}/")
                steps.append(("file", f"{prefix}{rel}/{LISTING}"))
            lock = _lstat(dfd, LOCK)
            if lock is not None and stat.S_ISREG(lock.st_mode) and not _locked_at(dfd):
                steps.append(("file", f"{prefix}{rel}/{LOCK}"))
        finally:
            os.close(dfd)
        steps.append(("dir", prefix + rel))
    return steps


def _remove(dirfd: int, root: Path, steps: list[tuple[str, str]]) -> set[str]:
    """Carry out :func:`_plan_removal`'s steps; returns the rels removed. Anything that
    changed since (a link planted, a folder replaced) is left as it is."""
    done = set()
    for kind, rel in steps:
        parts = _parts(rel)
        try:
            pfd = _walk(dirfd, parts[:-1], root)
        except (OSError, ResultsError):
            continue
        try:
            if kind == "file":
                st = _lstat(pfd, parts[-1])
                if st is not None and stat.S_ISREG(st.st_mode):
                    os.unlink(parts[-1], dir_fd=pfd)
                    done.add(rel)
            else:
                os.rmdir(parts[-1], dir_fd=pfd)
                done.add(rel)
        except OSError:
            pass  # a folder that holds files fpijax did not write: they stay
        finally:
            os.close(pfd)
    return done


def _locked_at(dirfd: int) -> bool:
    import fcntl

    st = _lstat(dirfd, LOCK)
    if st is None or not stat.S_ISREG(st.st_mode):
        return False
    try:
        fd = os.open(LOCK, os.O_RDWR | os.O_NOFOLLOW | _NONBLOCK | _CLOEXEC, dir_fd=dirfd)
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
    root = Path(os.path.abspath(out))
    key = os.path.realpath(root)
    if key in _CLAIMS:
        return f"this process (pid {os.getpid()})"
    try:
        dirfd = _open_root(root)
    except OSError:
        return None
    try:
        if not _locked_at(dirfd):
            return None
        try:
            fd = os.open(LOCK, os.O_RDONLY | os.O_NOFOLLOW | _NONBLOCK | _CLOEXEC, dir_fd=dirfd)
        except OSError:
            return _describe_holder(None)
        try:
            return _describe_holder(_read_holder(fd))
        finally:
            os.close(fd)
    finally:
        os.close(dirfd)


def remove_written(root: str | Path, rel: str, ours: Callable[[str], bool]) -> list[str]:
    """Remove folder ``root/rel``'s files that fpijax wrote, their temporaries, then the
    folder if that empties it; return the names left in it.

    Inside a claimed directory "fpijax wrote" means the listing names it; outside one (a
    library caller without a claim), a name ``ours`` accepts. Nothing else is removed, and
    no link is followed (LinkError, before any removal, for one where a file is expected).
    """
    root = Path(os.path.abspath(root))
    if entry_kind(root, rel) != "dir":
        return []  # missing, or a file or link there: nothing of fpijax's to remove, untouched
    with _located(root / rel, root) as (fd, parts, c, top):
        try:
            dfd = _walk(fd, parts, top)
        except (FileNotFoundError, NotADirectoryError):
            return []
        try:
            names = os.listdir(dfd)
        finally:
            os.close(dfd)
        here = "/".join(parts)
        if c is not None:
            files = {f for f in c.files if f.startswith(here + "/")}
            files = {f for f in files if "/" not in f[len(here) + 1 :]}
            dirs = {here} if here in c.dirs else set()
        else:
            files = {f"{here}/{n}" for n in names if ours(n)}
            dirs = {here}
        steps = _plan_removal(fd, top, files, dirs)
        done = _remove(fd, top, steps)
        if c is not None:
            c.files -= done
            c.dirs -= done
        left = list_folder(root, rel) if here not in done else []
    if left:
        warnings.warn(
            f"{root / rel}: left in place, with {_names(left)} that fpijax did not write",
            DirectoryWarning,
            stacklevel=2,
        )
    return left


def owned(root: str | Path, rel: str) -> bool:
    """Whether fpijax wrote ``root/rel``, by the listing of the claim that holds it (a
    temporary counts as its file's); True outside a claim (the caller decides by name)."""
    found = _find_claim(Path(os.path.abspath(root)) / rel)
    if found is None:
        return True
    c, r = found
    folder, _, name = r.rpartition("/")
    m = _TMP.match(name)
    if m:
        r = f"{folder}/{m['name']}" if folder else m["name"]
    return r in c.files


def remove_files(root: str | Path, rels: Iterable[str], ours: Callable[[str], bool]) -> None:
    """Remove the files ``rels`` below ``root`` that fpijax wrote (listed in a claimed
    directory; else accepted by ``ours(name)``), and no other; no link followed. Decided
    whole before the first removal (LinkError for a link or special file)."""
    root = Path(os.path.abspath(root))
    rels = sorted(set(rels))
    if not rels:
        return
    with _located(root / rels[0], root) as (fd, parts, c, top):
        base = "/".join(parts[: len(parts) - len(_parts(rels[0]))])
        chosen = set()
        for rel in rels:
            full = f"{base}/{rel}" if base else rel
            name = _parts(rel)[-1]
            m = _TMP.match(name)
            if c is not None:
                listed = full in c.files
                if m:
                    listed = "/".join([*_parts(full)[:-1], m["name"]]) in c.files
                if not listed:
                    continue
            elif not ours(m["name"] if m else name):
                continue
            chosen.add(full)
        steps = []
        for full in sorted(chosen):
            fparts = _parts(full)
            try:
                pfd = _walk(fd, fparts[:-1], top)
            except (FileNotFoundError, NotADirectoryError):
                continue
            try:
                st = _lstat(pfd, fparts[-1])
            finally:
                os.close(pfd)
            if st is None or stat.S_ISDIR(st.st_mode):
                continue
            if not stat.S_ISREG(st.st_mode):
                raise _foreign(top / full, file_kind(st.st_mode))
            steps.append(("file", full))
        _remove(fd, top, steps)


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
    root = Path(os.path.abspath(checked_path(out, "out")))
    key = os.path.realpath(root)
    if key in _CLAIMS:
        _CLAIMS[key].depth += 1
        return root
    parent = _find_claim(root)
    created: list[Path] = []
    if parent is not None:  # a result folder inside a claimed one (points/…): no link followed
        pclaim, rel = parent
        parts = _parts(rel)

        def record(i):
            d = "/".join(parts[: i + 1])
            if d not in pclaim.dirs:
                pclaim.dirs.add(d)
                _append(pclaim, [{"dir": d}])

        try:
            dirfd = _walk(pclaim.dirfd, parts, pclaim.root, make=record)
        except OSError as exc:
            raise ResultsError(
                f"cannot create {root} ({_reason(exc)}); choose another --out"
            ) from None
    else:
        missing = _check_target(root)
        try:
            for d in missing:
                d.mkdir()
                created.append(d)
            dirfd = _open_root(root)
        except OSError as exc:
            for d in reversed(created):
                _rmdir(d)
            raise ResultsError(
                f"cannot create {root} ({_reason(exc)}); choose another --out"
            ) from None
    try:
        fd = _lock(dirfd, root, command)
    except BaseException:
        os.close(dirfd)
        for d in reversed(created):
            _rmdir(d)
        raise
    c = _Claim(root, key, fd, dirfd, command, created=created)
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
            st = _lstat(c.dirfd, LOCK)
            if st is not None and st.st_ino == os.fstat(c.fd).st_ino:
                os.unlink(LOCK, dir_fd=c.dirfd)  # ours, and not a link planted since
        except OSError:
            pass
        finally:
            os.close(c.fd)
            os.close(c.dirfd)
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
    files = sorted(f for f in c.files if _has(c.dirfd, f, c.root))
    dirs = sorted(d for d in c.dirs if _is_dir_at(c.dirfd, d, c.root))
    if not files and not dirs:
        st = _lstat(c.dirfd, LISTING)
        if st is not None and stat.S_ISREG(st.st_mode):
            os.unlink(LISTING, dir_fd=c.dirfd)
        return
    if not complete:
        return  # keep every line: an unfinished writer's listing names all it may have made
    header = {"fpijax": LISTING_FORMAT, **_holder_record(c.command)}
    records = [header, *({"dir": d} for d in dirs), *({"file": f} for f in files)]
    records.append({"complete": True})
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
    tmp, fd = _temporary(c.dirfd, LISTING)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, LISTING, src_dir_fd=c.dirfd, dst_dir_fd=c.dirfd)  # a link there: replaced
    except OSError as exc:
        try:
            os.unlink(tmp, dir_fd=c.dirfd)
        except OSError:
            pass
        raise _write_failure(c.root / LISTING, exc) from None


def _is_dir_at(dirfd: int, rel: str, root: Path) -> bool:
    try:
        os.close(_walk(dirfd, _parts(rel), root))
        return True
    except (OSError, ResultsError):
        return False


atexit.register(release_all, False)


def _what(root: Path, dirfd: int, entries: list[str], listing: _Listing | None) -> str:
    """What a directory holds, in words, for a refusal."""
    names = set(entries)
    if "manifest.json" in names:
        return "a finished sweep (manifest.json)"
    if _has(dirfd, "chunks/plan.json", root):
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
    shown = ", ".join(e[:100] for e in entries[:limit]) + (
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
    - ``resume`` keeps everything, and the listing goes on from where it was; a file of the
      user's with a name the writer ``produces`` is refused (when there is a listing).
    - A link or special file at a name the listing names or the writer produces is refused
      (:class:`LinkError`). Every refusal comes before the first removal.

    The claim stays held: the writer calls :func:`release` when done (or the process's
    exit releases it). On a refusal the claim is released here.
    """
    if not isinstance(force, (bool, np.bool_)):
        raise ResultsError(f"force: got {describe(force)}; allowed: True or False")
    root = claim(out, command)
    c = _CLAIMS[os.path.realpath(root)]
    command = command or c.command
    try:
        _prepare(root, c, bool(force), keep, command, resume, produces)
        c.prepared = True
    except BaseException:
        release(root, complete=False)
        raise


def _prepare(root, c, force, keep, command, resume, produces) -> None:
    entries = _entries_at(c.dirfd)
    _own_file(c.dirfd, LISTING, root / LISTING)  # appended to in place: refused now, not later
    listing = _read_listing_at(c.dirfd, root)
    theirs = _Listing() if listing is None else listing
    listed_files, listed_dirs = c.files | theirs.files, c.dirs | theirs.dirs
    ours = {f.split("/")[0] for f in listed_files} | {d.split("/")[0] for d in listed_dirs}
    for name in entries:  # fpijax's names must hold fpijax's files, not links out
        if name in ours or name in produces:
            st = _lstat(c.dirfd, name)
            if st is not None and not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
                raise _foreign(root / name, file_kind(st.st_mode))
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
            f"{root} holds {_names(entries)} that fpijax did not write (there is no "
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
    steps = _plan_removal(c.dirfd, root, listed_files, listed_dirs, keep)
    _remove(c.dirfd, root, steps)
    if not c.header:
        st = _lstat(c.dirfd, LISTING)
        if st is not None and stat.S_ISREG(st.st_mode):
            os.unlink(LISTING, dir_fd=c.dirfd)
    c.files, c.dirs = set(), set()
    if kept_files or kept_dirs:
        c.files, c.dirs = kept_files, kept_dirs
        _append(
            c,
            [*({"dir": d} for d in sorted(kept_dirs)), *({"file": f} for f in sorted(kept_files))],
        )
    left = _entries_at(c.dirfd)
    users = [e for e in left if e not in kept_top]
    if users and not c.prepared:
        warnings.warn(
            f"{root}: --force left {_names(users)} in place: "
            f"{'it is, or holds,' if len(users) == 1 else 'they are, or hold,'} files "
            "fpijax did not write",
            DirectoryWarning,
            stacklevel=3,
        )


def _entry_is(dirfd: int, name: str, test: Callable[[int], bool]) -> bool:
    st = _lstat(dirfd, name)
    return st is not None and test(st.st_mode)


def _clash(root: Path, clash: list[str]) -> str:
    return (
        f"{root} holds {', '.join(clash)}, which fpijax did not write (it is not in "
        f"{LISTING}); fpijax does not replace it: move it away, or choose another --out"
    )


def _ours_tmp(name: str, ours: set[str]) -> bool:
    m = _TMP.match(name)
    return bool(m) and m["name"] in ours


def _refusal(
    root: Path, dirfd: int, command: str, entries: list[str], listing: _Listing | None
) -> str:
    what = _what(root, dirfd, entries, listing)
    interrupted = _has(dirfd, "chunks/plan.json", root) and "manifest.json" not in entries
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
    of this process's claim (the resume has checked them)."""
    root = Path(os.path.abspath(out))
    c = _CLAIMS.get(os.path.realpath(root))
    if c is None:
        return
    records = []
    for name in _SWEEP_ENTRIES:
        st = _lstat(c.dirfd, name)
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
            raise _foreign(root / name, file_kind(st.st_mode))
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
