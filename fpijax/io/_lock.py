"""The lock of a result directory, ``DIR/.fpijax.lock``, and the record of who holds it.

Why, for concurrent writers: two processes writing one directory would interleave their
files and remove each other's. The lock file holds its holder's record: host, pid, boot id
(``/proc/sys/kernel/random/boot_id``), the process's start time, command and a random token.

- Where the file system has ``flock`` (taken through filelock's ``lock_descriptor``, which
  also knows the file systems that report contention as EACCES), a held flock refuses a
  second writer at once. A flock is no proof across nodes (Lustre ``localflock``, NFS
  ``local_lock`` keep it per node), so a free flock is not enough to take a lock over.
- Without ``flock`` (NFS without a lock manager), the file's exclusive creation
  (``O_EXCL``) is the lock.
- Either way a lock whose record names a holder is taken over automatically only when that
  holder is proven gone: same host, same boot, and its pid no longer running (or running a
  process started later). A live holder, or one on another host or boot, is taken over only
  with ``--break-lock`` (:func:`allow_break_lock`), which the refusal names, showing it.
- A release, and every write, checks that the record is still this process's token: a
  directory taken over in between is an error, not a silently mixed result.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import time
import warnings
from pathlib import Path

from filelock import lock_descriptor

from fpijax._errors import DirectoryWarning, ResultsError
from fpijax.io._safe_paths import CLOEXEC, foreign, lstat_at, open_file, os_reason, write_failure

LOCK = ".fpijax.lock"
_BREAK = [False]  # --break-lock (the CLI sets it with allow_break_lock)


def allow_break_lock(allowed: bool = True) -> None:
    """Let this process take over a lock whose holder is not proven gone (``--break-lock``)."""
    _BREAK[0] = bool(allowed)


def boot_id() -> str | None:
    """This boot of this host (Linux), or None where the system does not say."""
    try:
        with open("/proc/sys/kernel/random/boot_id") as f:
            return f.read().strip() or None
    except OSError:
        return None


def _started(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks since boot), or None."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def holder_record(command: str, token: str | None = None) -> dict:
    """This process as a lock holder."""
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "boot": boot_id(),
        "start": _started(os.getpid()),
        "command": command,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        **({"token": token} if token else {}),
    }


def _running(h: dict) -> bool | None:
    """Whether the holder's process runs (None: not on this host and boot, cannot tell)."""
    pid = h.get("pid")
    if h.get("host") != socket.gethostname() or not isinstance(pid, int) or pid <= 0:
        return None
    if h.get("boot") is None or h.get("boot") != boot_id():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # it exists (another user's)
    start = _started(pid)
    return not (start and h.get("start") and start != h.get("start"))  # a recycled pid


def describe_holder(h: dict | None) -> str:
    """A holder record in words, with whether its process still runs."""
    if not h:
        return "another fpijax process (it is starting; its details are not written yet)"
    alive = {True: ", running", False: ", not running"}.get(_running(h), "")
    return (
        f"pid {str(h.get('pid'))[:20]} on {str(h.get('host'))[:100]} (fpijax "
        f"{str(h.get('command'))[:40]}, since {str(h.get('started'))[:40]}{alive})"
    )


def read_holder(fd: int) -> dict | None:
    """The holder record in the lock file ``fd`` (None if empty or not a record)."""
    try:
        holder = json.loads(os.pread(fd, 4096, 0).decode() or "null")
    except (OSError, ValueError):
        return None
    return holder if isinstance(holder, dict) else None


def _written(fd: int) -> dict | None:
    """The record of a holder that has just taken the lock: it writes it right after (up to
    a second is given), so that a refusal can name it."""
    for _ in range(20):
        holder = read_holder(fd)
        if holder is not None or os.pread(fd, 1, 0):
            return holder
        time.sleep(0.05)
    return None


def _flock(fd: int) -> bool | None:
    """flock ``fd`` without waiting: True taken, False held by another, None unsupported."""
    try:
        return lock_descriptor(fd, blocking=False)
    except OSError:
        return None


def take_lock(dirfd: int, root: Path, command: str) -> tuple[int, str]:
    """Lock ``root/.fpijax.lock`` (``dirfd`` is root's) for ``command`` and write this
    process's record; returns (the lock file's descriptor, this holder's token).
    ResultsError at once, nothing created, if a holder is not proven gone."""
    where, token = root / LOCK, secrets.token_hex(8)
    for _ in range(10):
        created, taken = True, None
        try:
            fd = os.open(LOCK, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | CLOEXEC,
                         0o666, dir_fd=dirfd)
        except FileExistsError:
            created = False
            try:
                fd = open_file(dirfd, LOCK, where, os.O_RDWR, own=True)
            except FileNotFoundError:
                continue  # its holder released it between our two opens
        except OSError as exc:
            raise ResultsError(
                f"{root}: cannot be written ({os_reason(exc)}); choose another --out") from None
        try:
            taken = _flock(fd)
            now = lstat_at(dirfd, LOCK)
            if now is None or now.st_ino != os.fstat(fd).st_ino:
                os.close(fd)  # released and removed between our open and our lock: again
                continue
            if taken is False:  # a live holder on this node
                raise ResultsError(
                    f"{root} is being written by {describe_holder(_written(fd))}; wait "
                    "until it finishes, or choose another --out"
                )
            if not created:
                _may_take(fd, where, root, taken)
            data = json.dumps(holder_record(command, token)).encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
            os.fsync(fd)
        except BaseException as exc:
            os.close(fd)
            if created and taken is not False:  # a refusal leaves nothing behind
                try:
                    os.unlink(LOCK, dir_fd=dirfd)
                except OSError:
                    pass
            if isinstance(exc, OSError):
                raise write_failure(where, exc) from None
            raise
        return fd, token
    raise ResultsError(f"{root}: could not take its lock {LOCK} (it kept changing)")


def _may_take(fd: int, where: Path, root: Path, taken: bool | None) -> None:
    """Refuse to take over an existing lock file unless its holder is proven gone (or
    ``--break-lock``); warn when one is taken over."""
    holder = read_holder(fd)
    if holder is None and os.pread(fd, 1, 0):
        raise foreign(where, "a file that is not fpijax's lock (it holds something else)")
    if holder is None and taken:
        return  # its creator was killed before writing it (our flock rules this node)
    running = None if holder is None else _running(holder)
    if running is False:
        warnings.warn(
            f"{root} was left locked by {describe_holder(holder)}, which stopped without "
            "finishing (no such process since this boot); taking it over",
            DirectoryWarning,
            stacklevel=5,
        )
    elif _BREAK[0]:
        warnings.warn(
            f"{root}: --break-lock: taking over the lock of {describe_holder(holder)}",
            DirectoryWarning,
            stacklevel=5,
        )
    else:
        why = "it still runs" if running else "fpijax cannot tell from here whether it still runs"
        raise ResultsError(
            f"{root} is locked by {describe_holder(holder)}, and {why} (it may be on "
            "another node sharing this file system); wait until it finishes, choose another "
            "--out, or pass --break-lock if you know it has stopped"
        )


def still_ours(fd: int, token: str, root: Path) -> None:
    """Refuse (ResultsError) if the lock record in ``fd`` is no longer this holder's."""
    holder = read_holder(fd)
    if not holder or holder.get("token") != token:
        raise ResultsError(
            f"{root}: its lock was taken over by {describe_holder(holder)} while this "
            "process wrote there; its files may be mixed with theirs: run again into a new --out"
        )


def is_locked_at(dirfd: int) -> bool:
    """Whether another process holds the lock of the folder ``dirfd`` now."""
    try:
        fd = open_file(dirfd, LOCK, Path(LOCK), os.O_RDONLY)
    except (OSError, ResultsError):
        return False
    try:
        holder, taken = read_holder(fd), _flock(fd)
        if taken is False:
            return True
        return holder is not None and _running(holder) is not False
    finally:
        os.close(fd)


def lock_holder(out: str | Path) -> str | None:
    """Who holds ``out``'s lock now (a description), or None if nobody holds it."""
    from fpijax.io._safe_paths import open_root

    root = Path(os.path.abspath(out))
    try:
        dirfd = open_root(root)
    except OSError:
        return None
    try:
        if not is_locked_at(dirfd):
            return None
        fd = open_file(dirfd, LOCK, root / LOCK)
        try:
            holder = read_holder(fd) or {}
            if holder.get("pid") == os.getpid() and holder.get("host") == socket.gethostname():
                return f"this process (pid {os.getpid()})"
            return describe_holder(holder or None)
        finally:
            os.close(fd)
    except (OSError, ResultsError):
        return describe_holder(None)
    finally:
        os.close(dirfd)
