"""The compile cache's batch-layer pieces: the signing key of fpijax's own entries, what the
cache holds (:func:`cache_state`) and its hits (:func:`count_cache_hits`).

Where the cache lives, when it is switched on (every computing call, unless opted out) and
which directories are trusted is :mod:`fpijax._compile_cache`'s. JAX's entries cannot be
authenticated, so that directory check is all that guards them; fpijax's own entries
(:mod:`fpijax.batch._executable_store`) are also signed with :func:`signing_key`, a per-user
key kept outside the cache directory, and are checked before anything in them is read::

    $FPIJAX_CACHE_KEY                      if set (made absolute)
    $XDG_CONFIG_HOME/fpijax/cache.key      else, if XDG_CONFIG_HOME is an absolute path
    <home>/.config/fpijax/cache.key        else (home as for the cache: never ``/``)

Under ``jax.distributed`` only process 0 writes JAX's entries (JAX's rule); every process
reads.
"""

from __future__ import annotations

import os
import stat
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fpijax._compile_cache import (  # noqa: F401  (where the batch layer found them)
    MIN_COMPILE_SECONDS,
    cache_dir,
    enable_compile_cache,
    home,
    untrusted_dir,
)

_HIT_EVENT = "/jax/compilation_cache/cache_hits"


def key_path() -> Path:
    """Where the per-user signing key of fpijax's cache entries lives.

    **Returns:**

    ``$FPIJAX_CACHE_KEY``, else ``$XDG_CONFIG_HOME/fpijax/cache.key``, else
    ``~/.config/fpijax/cache.key`` (module docstring).
    """
    if os.environ.get("FPIJAX_CACHE_KEY"):
        return Path(os.environ["FPIJAX_CACHE_KEY"]).expanduser().absolute()
    xdg = os.environ.get("XDG_CONFIG_HOME", "")
    if os.path.isabs(xdg):  # a relative one is ignored (the XDG rule), as for the cache
        return Path(xdg) / "fpijax" / "cache.key"
    base = home()
    if base is None:
        raise ValueError("no absolute home directory ($HOME is empty or relative); set "
                         "FPIJAX_CACHE_KEY")
    return base / ".config" / "fpijax" / "cache.key"


_KEY_BYTES = 32
_keys: dict[str, bytes | None] = {}


def signing_key() -> bytes | None:
    """This user's key for signing cache entries, read once per process and path.

    **Returns:**

    The key's bytes (at :func:`key_path`, created 0600 on first use), or None, with a
    warning, where the key file is a link, not owned by the user, readable by group or
    others, or cannot be made: fpijax's entries are then neither read nor written.
    """
    try:
        path = key_path()
    except ValueError as exc:
        warnings.warn(f"executable cache disabled: {exc}", stacklevel=2)
        return None
    if str(path) in _keys:
        return _keys[str(path)]
    key = None
    try:
        key = _read_or_make_key(path)
    except (OSError, ValueError) as exc:
        warnings.warn(f"executable cache disabled: key file {path}: {exc}", stacklevel=2)
    _keys[str(path)] = key
    return key


def _read_or_make_key(path: Path) -> bytes:
    flags = os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, os.O_RDONLY | flags)
    except FileNotFoundError:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        # Written whole under a private name, then linked into place: a process racing this
        # one sees no key or the whole key, never an empty file.
        fresh = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}")
        fd = os.open(fresh, os.O_WRONLY | os.O_CREAT | os.O_EXCL | flags, 0o600)
        try:
            os.write(fd, os.urandom(_KEY_BYTES))
        finally:
            os.close(fd)
        try:
            os.link(fresh, path)
        except FileExistsError:  # another process made it first: read theirs
            pass
        finally:
            os.unlink(fresh)
        return _read_or_make_key(path)
    except OSError:
        if os.path.islink(path):
            raise ValueError("is a symbolic link; refusing it") from None
        raise
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ValueError("is not a regular file")
        if st.st_uid != os.getuid():
            raise ValueError(f"is owned by uid {st.st_uid}, not by this user")
        if st.st_mode & 0o077:
            raise ValueError(
                f"is readable or writable by group or others (mode "
                f"{stat.S_IMODE(st.st_mode):04o}); chmod 600 it, or remove it to make a new one"
            )
        key = os.read(fd, 4096)
    finally:
        os.close(fd)
    if len(key) < _KEY_BYTES:
        raise ValueError(f"holds {len(key)} bytes, fewer than {_KEY_BYTES}; remove it")
    return key


def cache_state() -> dict:
    """Whether compiles may use JAX's persistent cache, and where it is.

    **Returns:**

    ``{"enabled": bool, "dir": str | None}``.
    """
    import jax

    where = jax.config.jax_compilation_cache_dir
    enabled = bool(where) and bool(jax.config.jax_enable_compilation_cache)
    return {"enabled": enabled, "dir": str(where) if enabled else None}


@contextmanager
def count_cache_hits() -> Iterator[list]:
    """Count JAX's persistent-cache hits during the block.

    **Returns:**

    A context manager giving a list: ``with count_cache_hits() as hits:``, then
    ``len(hits)`` is the number of hits in the block.
    """
    import jax

    hits: list = []

    def listener(event, **kwargs):
        if event == _HIT_EVENT:
            hits.append(event)

    jax.monitoring.register_event_listener(listener)
    try:
        yield hits
    finally:
        jax.monitoring.unregister_event_listener(listener)
