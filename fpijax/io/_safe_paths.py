"""Descriptor-relative access: below a result directory's root, no link is followed.

Why: a user, or another process, can plant a symbolic link inside a result directory (issue
19). A write, read or removal that followed it would reach a file outside the directory,
one fpijax never wrote. So the root is opened once, and every folder below it is opened
relative to a directory descriptor (``dir_fd=``) with ``O_NOFOLLOW | O_DIRECTORY``, at every
level (``O_NOFOLLOW`` alone protects only the last component). A symbolic link, a FIFO, a
device or a socket where fpijax expects its own file or folder is refused with
:class:`~fpijax._errors.LinkError` (exit 2), naming it.

The lock and the listing are written in place, not renamed over: they are opened only if
they are regular files with no other hard link, so a hard link planted there cannot turn an
append into a write to another file.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Callable, Iterable
from pathlib import Path

from fpijax._errors import LinkError, ResultsError
from fpijax._filekind import file_kind

CLOEXEC = getattr(os, "O_CLOEXEC", 0)
NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # a FIFO planted at a file's name must not block the open
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | CLOEXEC


def foreign(path: Path, what: str, expected: str = "file") -> LinkError:
    """The refusal of ``what`` (a link, a special file) found at ``path``.

    **Arguments:**

    - `path`: where it was found.
    - `what`: what it is, in words (``file_kind``'s text).
    - `expected`: what fpijax expected there (``"file"`` or ``"folder"``).

    **Returns:**

    The :class:`~fpijax._errors.LinkError` to raise.
    """
    return LinkError(
        f"{path} is {what}, where fpijax expects its own {expected}; fpijax never follows, "
        "writes through or removes it: remove it yourself, or choose another --out"
    )


def lstat_at(dirfd: int, name: str) -> os.stat_result | None:
    """The ``lstat`` of ``name`` in the folder ``dirfd`` (a link is not followed), or None
    if it is missing."""
    try:
        return os.stat(name, dir_fd=dirfd, follow_symlinks=False)
    except FileNotFoundError:
        return None


def open_root(root: Path) -> int:
    """A descriptor of the folder ``root`` itself (the user's path, links in it followed)."""
    return os.open(root, os.O_RDONLY | os.O_DIRECTORY | CLOEXEC)


def open_folder(dirfd: int, name: str, where: Path) -> int:
    """Open the folder ``name`` in ``dirfd``, never through a link (LinkError for a link or
    special file, NotADirectoryError for a file, FileNotFoundError if missing)."""
    try:
        return os.open(name, _DIR_FLAGS, dir_fd=dirfd)
    except OSError as exc:
        if exc.errno not in (errno.ELOOP, errno.ENOTDIR, errno.EMLINK):
            raise
        st = lstat_at(dirfd, name)
        if st is None:
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(where)) from None
        if stat.S_ISREG(st.st_mode):
            raise NotADirectoryError(errno.ENOTDIR, "Not a directory", str(where)) from None
        raise foreign(where, file_kind(st.st_mode), "folder") from None


def walk(base: int, parts: Iterable[str], where: Path, make: Callable | None = None) -> int:
    """A new descriptor of the folder ``base/parts...``, each level opened without following
    a link.

    **Arguments:**

    - `base`: the descriptor to start from (not closed).
    - `parts`: the folder names below it, outermost first.
    - `where`: the path of `base`, for messages.
    - `make`: called as ``make(i)`` before a missing level ``i`` is created; None: a missing
        level is FileNotFoundError.

    **Returns:**

    A new descriptor of the innermost folder (the caller closes it).
    """
    fd = os.dup(base)
    try:
        for i, part in enumerate(parts):
            here = where / part
            try:
                nfd = open_folder(fd, part, here)
            except FileNotFoundError:
                if make is None:
                    raise
                make(i)
                try:
                    os.mkdir(part, 0o777, dir_fd=fd)
                except FileExistsError:
                    pass
                nfd = open_folder(fd, part, here)
            os.close(fd)
            fd, where = nfd, here
        return fd
    except BaseException:
        os.close(fd)
        raise


def rel_parts(rel: str) -> list[str]:
    """The names of a relative POSIX path (``""`` and ``"."`` have none)."""
    return [p for p in rel.split("/") if p] if rel not in ("", ".") else []


def exists_at(dirfd: int, rel: str, root: Path) -> bool:
    """Whether ``rel`` exists below ``dirfd`` (no link followed: a link is not there)."""
    parts = rel_parts(rel)
    try:
        pfd = walk(dirfd, parts[:-1], root)
    except (OSError, ResultsError):
        return False
    try:
        st = lstat_at(pfd, parts[-1])
        return st is not None and not stat.S_ISLNK(st.st_mode)
    finally:
        os.close(pfd)


def is_folder_at(dirfd: int, rel: str, root: Path) -> bool:
    """Whether ``rel`` below ``dirfd`` is a folder reached without following a link."""
    try:
        os.close(walk(dirfd, rel_parts(rel), root))
        return True
    except (OSError, ResultsError):
        return False


def check_own_file(dirfd: int, name: str, where: Path) -> None:
    """Refuse (LinkError) what is at ``name`` unless it is missing or a regular file with no
    other hard link: the lock and the listing are written in place."""
    st = lstat_at(dirfd, name)
    if st is None:
        return
    if not stat.S_ISREG(st.st_mode):
        raise foreign(where, file_kind(st.st_mode))
    if st.st_nlink != 1:
        raise foreign(where, f"a file with {st.st_nlink - 1} other hard link(s)")


def open_own_file(dirfd: int, name: str, flags: int, where: Path) -> int:
    """Open the lock or the listing (``flags`` | O_CREAT) without following a link, checked
    by :func:`check_own_file` before and after opening."""
    check_own_file(dirfd, name, where)
    try:
        fd = os.open(
            name, flags | os.O_CREAT | os.O_NOFOLLOW | NONBLOCK | CLOEXEC, 0o666, dir_fd=dirfd
        )
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.EMLINK, errno.ENXIO):
            st = lstat_at(dirfd, name)
            raise foreign(where, file_kind(st.st_mode) if st else "not a file") from None
        raise
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
        os.close(fd)
        raise foreign(
            where,
            file_kind(st.st_mode)
            if not stat.S_ISREG(st.st_mode)
            else f"a file with {st.st_nlink - 1} other hard link(s)",
        )
    if NONBLOCK:
        os.set_blocking(fd, True)
    return fd
