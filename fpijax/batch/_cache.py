"""JAX's persistent compilation cache for the entry points (the ``sweep`` command).

A sweep's executable (the jitted ``vmap`` of the closed loop) takes seconds to compile and
is the same for every run with the same shapes, so the second run of a config loads it from
disk instead. The cache lives in the user cache directory::

    $FPIJAX_CACHE_DIR                      if set
    $XDG_CACHE_HOME/fpijax/jax-cache       else, if XDG_CACHE_HOME is set
    ~/.cache/fpijax/jax-cache              else

Like float64, it is switched on by the entry points, never at import of a library module.
Under ``jax.distributed`` only process 0 writes entries (JAX's rule); every process reads.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

# JAX's default (1 s) would skip a sweep executable that compiles in under a second on a fast
# machine; tiny helper programs (slices, conversions) stay out of the cache below this.
MIN_COMPILE_SECONDS = 0.1
_HIT_EVENT = "/jax/compilation_cache/cache_hits"


def cache_dir() -> Path:
    """Where the compile cache lives (see the module docstring)."""
    if os.environ.get("FPIJAX_CACHE_DIR"):
        return Path(os.environ["FPIJAX_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "fpijax" / "jax-cache"


def enable_compile_cache(path: str | Path | None = None) -> Path | None:
    """Point JAX's persistent compilation cache at ``path`` (default :func:`cache_dir`).

    Call before compiling. Returns the directory, or None (with a warning) when it cannot be
    created, in which case the run goes on without a cache.
    """
    import jax

    where = Path(path) if path is not None else cache_dir()
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        warnings.warn(f"compile cache disabled: cannot create {where}: {exc}", stacklevel=2)
        return None
    jax.config.update("jax_compilation_cache_dir", str(where))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    # 0 lets JAX pick a filesystem-dependent minimum entry size (none on a local disk); the
    # sweep executable is hundreds of kB, above any such minimum.
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return where


def cache_state() -> dict:
    """{"enabled": bool, "dir": str | None}: whether compiles may use the persistent cache."""
    import jax

    where = jax.config.jax_compilation_cache_dir
    enabled = bool(where) and bool(jax.config.jax_enable_compilation_cache)
    return {"enabled": enabled, "dir": str(where) if enabled else None}


@contextmanager
def count_cache_hits() -> Iterator[list]:
    """Count persistent-cache hits during the block: ``with count_cache_hits() as hits:``;
    ``len(hits)`` afterwards."""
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
