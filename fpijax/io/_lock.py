"""The lock of a result directory, ``DIR/.fpijax.lock``, and the record of who holds it.

Why, for concurrent writers: two processes writing one directory would interleave their
files and each remove the other's. A writer holds an ``fcntl.flock`` on the lock file, with
its pid, host, command and start time written in it; a second writer is refused at once
(:class:`~fpijax._errors.ResultsError`, exit 2), naming the holder.

Why a flock, for killed processes: the kernel drops a flock when its process dies, however
it dies (``kill -9`` included), so the lock of a killed process is taken over, with a
:class:`~fpijax._errors.DirectoryWarning` that names it; a lock file alone would stay
forever. The file is written in place, so it is refused if it is a link or has other hard
links (:func:`~fpijax.io._safe_paths.open_own_file`).
"""

from __future__ import annotations

import json
import os
import socket
import stat
import time
import warnings
from pathlib import Path

from fpijax._errors import DirectoryWarning, ResultsError
from fpijax.io._held_claims import held
from fpijax.io._os_errors import os_reason, write_failure
from fpijax.io._safe_paths import CLOEXEC, NONBLOCK, foreign, lstat_at, open_own_file, open_root

LOCK = ".fpijax.lock"


def holder_record(command: str) -> dict:
    """This process as a lock holder: pid, host, ``command`` and start time."""
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "command": command,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def describe_holder(h: dict | None) -> str:
    """A holder record in words, with whether its process still runs (on this host)."""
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


def read_holder(fd: int) -> dict | None:
    """The holder record in the lock file ``fd`` (None if empty or not a record)."""
    try:
        raw = os.pread(fd, 4096, 0)
        holder = json.loads(raw.decode()) if raw.strip() else None
    except (OSError, ValueError):
        return None
    return holder if isinstance(holder, dict) else None


def take_lock(dirfd: int, root: Path, command: str) -> int:
    """flock ``root/.fpijax.lock`` and write this process's holder record in it.

    **Arguments:**

    - `dirfd`: a descriptor of `root`.
    - `root`: the result directory, for messages.
    - `command`: the writer's command, for the holder record.

    **Returns:**

    The descriptor of the locked file (closing it releases the lock). ResultsError at once
    if another process holds it; a DirectoryWarning when a dead holder's lock is taken over.
    """
    where = root / LOCK
    for _ in range(10):
        try:
            fd = open_own_file(dirfd, LOCK, os.O_RDWR, where)
        except OSError as exc:
            raise ResultsError(
                f"{root}: cannot be written ({os_reason(exc)}); choose another --out"
            ) from None
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = read_holder(fd)
            os.close(fd)
            raise ResultsError(
                f"{root} is being written by {describe_holder(holder)}; wait until it "
                "finishes, or choose another --out"
            ) from None
        except OSError as exc:
            os.close(fd)
            raise ResultsError(
                f"{root}: cannot lock {LOCK} ({exc.strerror}); this file system does not "
                "support flock: choose an --out on a local disk"
            ) from None
        now = lstat_at(dirfd, LOCK)
        if now is None or now.st_ino != os.fstat(fd).st_ino:
            os.close(fd)  # its holder removed it between our open and our lock: again
            continue
        try:
            raw = os.pread(fd, 4096, 0)
            stale = read_holder(fd)
            if raw.strip() and stale is None:
                raise foreign(where, "a file that is not fpijax's lock (it holds something else)")
            if stale is not None:
                warnings.warn(
                    f"{root} was left locked by {describe_holder(stale)}, which stopped "
                    "without finishing; taking it over",
                    DirectoryWarning,
                    stacklevel=4,
                )
            data = json.dumps(holder_record(command)).encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
            os.fsync(fd)
        except OSError as exc:
            os.close(fd)
            raise write_failure(where, exc) from None
        except BaseException:
            os.close(fd)
            raise
        return fd
    raise ResultsError(f"{root}: could not take its lock {LOCK} (it kept changing)")


def is_locked_at(dirfd: int) -> bool:
    """Whether another process holds the lock of the folder ``dirfd`` now."""
    import fcntl

    st = lstat_at(dirfd, LOCK)
    if st is None or not stat.S_ISREG(st.st_mode):
        return False
    try:
        fd = os.open(LOCK, os.O_RDWR | os.O_NOFOLLOW | NONBLOCK | CLOEXEC, dir_fd=dirfd)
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
    """Who holds ``out``'s lock now.

    **Arguments:**

    - `out`: a result directory.

    **Returns:**

    A description of the holder, or None if nobody holds it.
    """
    root = Path(os.path.abspath(out))
    if held(root) is not None:
        return f"this process (pid {os.getpid()})"
    try:
        dirfd = open_root(root)
    except OSError:
        return None
    try:
        if not is_locked_at(dirfd):
            return None
        try:
            fd = os.open(LOCK, os.O_RDONLY | os.O_NOFOLLOW | NONBLOCK | CLOEXEC, dir_fd=dirfd)
        except OSError:
            return describe_holder(None)
        try:
            return describe_holder(read_holder(fd))
        finally:
            os.close(fd)
    finally:
        os.close(dirfd)
