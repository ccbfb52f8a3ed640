"""Descriptor-relative access below a result directory's root: no link is ever followed.

Why: someone can plant a symbolic link, a FIFO or a hard link inside a result directory. A
write, read or removal that followed it would reach a file fpijax never wrote. So the root
is opened once, every folder below it is opened relative to its parent's descriptor
(``dir_fd=``) with ``O_NOFOLLOW | O_DIRECTORY``, and only regular files are opened, never
blocking. Anything else where fpijax expects its own file or folder is a
:class:`~fpijax._errors.LinkError` (exit 2) naming it. Atomic writes use a temporary
``.<name>.<8 characters>.tmp`` created with ``O_EXCL``, so a killed write's leftover is
recognised as fpijax's.
"""

from __future__ import annotations

import errno
import os
import re
import secrets
import stat
from pathlib import Path

from fpijax._errors import LinkError, ResultsError
from fpijax._filekind import file_kind

CLOEXEC = getattr(os, "O_CLOEXEC", 0)
NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # a FIFO planted at a file's name must not block
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | CLOEXEC
TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")


def foreign(path: Path, what: str, expected: str = "file") -> LinkError:
    """The refusal of ``what`` (a link, a special file) found at ``path``."""
    return LinkError(
        f"{path} is {what}, where fpijax expects its own {expected}; fpijax never follows, "
        "writes through or removes it: remove it yourself, or choose another --out"
    )


def lstat_at(dirfd: int, name: str) -> os.stat_result | None:
    """The ``lstat`` of ``name`` in the folder ``dirfd``, or None if it is missing."""
    try:
        return os.stat(name, dir_fd=dirfd, follow_symlinks=False)
    except (FileNotFoundError, NotADirectoryError):
        return None


def open_root(root: Path) -> int:
    """A descriptor of the folder ``root`` itself (the user's path: links in it followed)."""
    return os.open(root, os.O_RDONLY | os.O_DIRECTORY | CLOEXEC)


def rel_parts(rel: str) -> list[str]:
    """The names of a relative POSIX path (``""`` and ``"."`` have none)."""
    return [p for p in str(rel).split("/") if p not in ("", ".")]


def walk(base: int, parts: list[str], where: Path, make=None) -> int:
    """A new descriptor (the caller closes it) of the folder ``base/parts...`` (``where``
    is base's path, for messages), no level reached through a link (LinkError). A missing
    level is created after ``make(i)`` if ``make`` is given, else FileNotFoundError."""
    fd = os.dup(base)
    try:
        for i, part in enumerate(parts):
            where = where / part
            st = lstat_at(fd, part)
            if st is None and make is not None:
                make(i)
                try:
                    os.mkdir(part, 0o777, dir_fd=fd)
                except FileExistsError:
                    pass
                st = lstat_at(fd, part)
            if st is None:
                raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(where))
            if stat.S_ISREG(st.st_mode):
                raise NotADirectoryError(errno.ENOTDIR, "Not a directory", str(where))
            if not stat.S_ISDIR(st.st_mode):
                raise foreign(where, file_kind(st.st_mode), "folder")
            try:
                nfd = os.open(part, _DIR_FLAGS, dir_fd=fd)
            except OSError as exc:  # swapped for a link since the look
                if exc.errno in (errno.ELOOP, errno.ENOTDIR):
                    raise foreign(where, "a symbolic link", "folder") from None
                raise
            os.close(fd)
            fd = nfd
        return fd
    except BaseException:
        os.close(fd)
        raise


def kind_at(dirfd: int, rel: str, root: Path) -> str | None:
    """``"file"``, ``"dir"``, ``"link"`` (a link or special file) or None (missing) for
    ``rel`` below ``dirfd``; a link on the way is a LinkError."""
    parts = rel_parts(rel)
    try:
        pfd = walk(dirfd, parts[:-1], root)
    except (FileNotFoundError, NotADirectoryError):
        return None
    try:
        st = lstat_at(pfd, parts[-1]) if parts else os.fstat(pfd)
    finally:
        os.close(pfd)
    if st is None:
        return None
    return "file" if stat.S_ISREG(st.st_mode) else "dir" if stat.S_ISDIR(st.st_mode) else "link"


def open_file(dirfd: int, name: str, where: Path, flags: int = os.O_RDONLY, own=False) -> int:
    """Open the regular file ``name`` in ``dirfd`` without following a link or blocking on
    a FIFO. ``own``: the lock or the listing, written in place: created if missing, and
    refused if it has another hard link (a write through it would reach another file)."""
    extra = os.O_CREAT if own else 0
    try:
        fd = os.open(name, flags | extra | os.O_NOFOLLOW | NONBLOCK | CLOEXEC, 0o666, dir_fd=dirfd)
    except OSError as exc:
        if exc.errno not in (errno.ELOOP, errno.EMLINK, errno.ENXIO, errno.EISDIR):
            raise
        st = lstat_at(dirfd, name)
        raise foreign(where, file_kind(st.st_mode) if st else "not a file") from None
    try:
        check_own(os.fstat(fd), where, own)
    except LinkError:
        os.close(fd)
        raise
    os.set_blocking(fd, True)
    return fd


def check_own(st: os.stat_result | None, where: Path, own: bool = True) -> None:
    """Refuse (LinkError) a file that is not regular or, ``own`` (the lock and the listing,
    written in place), that has another hard link."""
    if st is not None and (not stat.S_ISREG(st.st_mode) or (own and st.st_nlink != 1)):
        what = file_kind(st.st_mode) if not stat.S_ISREG(st.st_mode) else ""
        raise foreign(where, what or f"a file with {st.st_nlink - 1} other hard link(s)")


def new_temporary(pfd: int, name: str) -> tuple[str, int]:
    """A new temporary ``.<name>.<8 characters>.tmp`` in ``pfd`` (``O_EXCL``: never an
    existing file or a planted link); returns its name and a descriptor open for writing."""
    for _ in range(100):
        tmp = f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | CLOEXEC
            return tmp, os.open(tmp, flags, 0o666, dir_fd=pfd)
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", name)


def write_failure(path: Path, exc: OSError) -> ResultsError:
    """A failed write (a full disk, a read-only file system) as a ResultsError naming
    ``path`` and what to do."""
    why = {errno.ENOSPC: "no space left on device", errno.EDQUOT: "disk quota exceeded"}
    if exc.errno in why:
        return ResultsError(
            f"{path}: not written: {why[exc.errno]}; free some space, or choose another --out"
        )
    return ResultsError(f"{path}: not written: {os_reason(exc)}; choose another --out")


def os_reason(exc: OSError) -> str:
    """Why an operation failed, in a few words (``"read-only file system"``, the strerror)."""
    if exc.errno == errno.EROFS:
        return "read-only file system"
    return exc.strerror or type(exc).__name__
