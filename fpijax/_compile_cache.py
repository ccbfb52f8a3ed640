"""The persistent compile cache, on by default for every computing call and command.

A closed loop's program takes seconds to compile and is the same for every run of the same
shapes, so fpijax points JAX's persistent compilation cache at a directory of the user's
and a later process loads the program instead of compiling it. Like float64, it is switched
on at the first computing call (``run``, ``sweep``, ``simulate``, ``rank``, the other
analyses, the plant doctor), never at import, and never where the caller set JAX's cache
directory already (``jax_compilation_cache_dir``): theirs is used as it is.

Where it lives, the first that applies::

    $FPIJAX_CACHE_DIR                      (made absolute against the working directory)
    $XDG_CACHE_HOME/fpijax/jax-cache       if XDG_CACHE_HOME is an absolute path
    <home>/.cache/fpijax/jax-cache         home: $HOME if absolute, else the user's home
                                           in the password database

A relative ``XDG_CACHE_HOME`` is ignored (the XDG rule), so the cache never lands in the
working directory, and an empty or relative ``HOME`` never puts it under ``/``: with no
absolute home at all the run goes on without a cache, with a warning.

Opting out: ``--no-cache`` on any command, ``FPIJAX_NO_CACHE=1`` in the environment, or
:func:`disable_compile_cache` before the first computing call.

Trust. Loading a cache entry runs its code, so the directory must be this user's alone, as
ssh requires of its keys: it is created 0700, and one that is not owned by the user, or is
writable by group or others (or sits below such a folder without the sticky bit), is refused
with a warning; the run then goes on with no cache. This module imports JAX only when
switching the cache on.
"""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

# JAX's default (1 s) would skip a sweep executable that compiles in under a second on a fast
# machine; tiny helper programs (slices, conversions) stay out of the cache below this.
MIN_COMPILE_SECONDS = 0.1
_JAX_SUFFIX = "-cache"  # JAX's name for an entry's file

_STATE = {"decided": False, "off": False}


def home() -> Path | None:
    """The user's home: ``$HOME`` where it is an absolute path, else the password
    database's; None where neither is absolute."""
    for candidate in (os.environ.get("HOME", ""), _password_home()):
        if candidate and os.path.isabs(candidate):
            return Path(candidate)
    return None


def _password_home() -> str:
    try:
        import pwd

        return pwd.getpwuid(os.getuid()).pw_dir
    except (ImportError, KeyError):
        return ""


def cache_dir() -> Path | None:
    """Where the compile cache lives (module docstring); None where no absolute home is
    known and no variable names a place."""
    if os.environ.get("FPIJAX_CACHE_DIR"):
        return Path(os.environ["FPIJAX_CACHE_DIR"]).expanduser().absolute()
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if os.path.isabs(xdg):
        return Path(xdg) / "fpijax" / "jax-cache"
    base = home()
    return None if base is None else base / ".cache" / "fpijax" / "jax-cache"


def disable_compile_cache() -> None:
    """Keep this process's compiles out of the persistent cache (``--no-cache``); call
    before the first computing call."""
    _STATE.update(decided=True, off=True)


def ensure_compile_cache() -> None:
    """Switch the cache on once per process, unless opted out or set by the caller (module
    docstring). Every computing call calls it before it compiles."""
    if _STATE["decided"]:
        return
    _STATE["decided"] = True
    if os.environ.get("FPIJAX_NO_CACHE", "") not in ("", "0"):
        _STATE["off"] = True
        return
    import jax

    if jax.config.jax_compilation_cache_dir:  # the caller's own cache: left as it is
        return
    enable_compile_cache()


def enable_compile_cache(path: str | Path | None = None) -> Path | None:
    """Point JAX's persistent compilation cache at a directory of this user's alone.

    Call before compiling. This sets process-wide JAX options (``jax_compilation_cache_dir``
    and the cache's minimum compile time and entry size). Empty entries (left by a process
    killed while JAX wrote one: JAX writes in place and never rewrites an entry) are removed.

    **Arguments:**

    - ``path``: the directory, created 0700 where missing (default :func:`cache_dir`).

    **Returns:**

    The directory, or None (with a warning) where it cannot be created or is not this
    user's alone (:func:`untrusted_dir`): the run then goes on without a cache.
    """
    import jax

    _STATE["decided"] = True
    where = Path(path) if path is not None else cache_dir()
    if where is None:
        warnings.warn("compile cache disabled: no absolute home directory ($HOME is empty or "
                      "relative); set FPIJAX_CACHE_DIR to use one", stacklevel=2)
        return None
    try:
        where.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        warnings.warn(f"compile cache disabled: cannot create {where}: {exc}", stacklevel=2)
        return None
    problem = untrusted_dir(where)
    if problem:
        warnings.warn(f"compile cache disabled: {problem}", stacklevel=2)
        return None
    remove_empty_entries(where)
    jax.config.update("jax_compilation_cache_dir", str(where))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    # 0 lets JAX pick a filesystem-dependent minimum entry size (none on a local disk); the
    # sweep executable is hundreds of kB, above any such minimum.
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return where


def remove_empty_entries(where: Path) -> int:
    """Remove JAX's 0-byte entries from a cache directory (a write cut short).

    **Returns:**

    How many were removed.
    """
    removed = 0
    try:
        with os.scandir(where) as entries:
            for entry in entries:
                if entry.name.endswith(_JAX_SUFFIX) and entry.is_file(follow_symlinks=False):
                    if entry.stat(follow_symlinks=False).st_size == 0:
                        os.unlink(entry.path)
                        removed += 1
    except OSError:  # a cache we cannot list: JAX reports what it cannot read
        pass
    return removed


def untrusted_dir(where: Path) -> str | None:
    """Why a directory may hold entries written by someone else.

    A directory is this user's alone where it is owned by the user and writable by no one
    else, as is every folder above it (owned by the user or root, writable by others only
    with the sticky bit). One readable by others is made 0700 on the way.

    **Arguments:**

    - ``where``: the directory.

    **Returns:**

    The reason, naming the folder and its owner or mode; None where it is the user's alone.
    """
    uid = os.getuid()
    try:
        st = os.stat(where)
        if not stat.S_ISDIR(st.st_mode):
            return f"{where} is not a directory"
        if st.st_uid != uid:
            return f"{where} is owned by uid {st.st_uid}, not by this user (uid {uid})"
        if st.st_mode & 0o022:
            return (
                f"{where} is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o}); "
                f"make it the user's alone (chmod 700 {where}) to use it"
            )
        for parent in Path(os.path.realpath(where)).parents:
            pst = os.stat(parent)
            if pst.st_uid not in (uid, 0):
                return f"{parent}, above {where}, is owned by uid {pst.st_uid}"
            if pst.st_mode & 0o022 and not pst.st_mode & stat.S_ISVTX:
                return (
                    f"{parent}, above {where}, is writable by group or others without the "
                    f"sticky bit (mode {stat.S_IMODE(pst.st_mode):04o})"
                )
    except OSError as exc:
        return f"cannot check {where}: {exc.strerror or exc}"
    if stat.S_IMODE(st.st_mode) & 0o077:
        try:
            os.chmod(where, 0o700)  # readable by others leaks nothing; kept owner-only anyway
        except OSError:
            pass
    return None
