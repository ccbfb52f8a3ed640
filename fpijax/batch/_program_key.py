"""The key of a compiled sweep program in fpijax's executable cache: what determines it.

JAX's persistent cache keys on the lowered module, so it answers only after tracing and
lowering (docs/notes/perf.md gives their share of a cached compile). This key is made
of what determines the program instead, so a hit skips both:

- the bytes of every source file of the fpijax package (any edit misses);
- the versions of JAX, jaxlib, NumPy and Python, ``XLA_FLAGS``, the XLA options fpijax
  compiles with (:mod:`fpijax.batch._compile_options`), the JAX settings that change a traced
  program (float64, matmul precision, dtype promotion), the machine and its CPU flags, the
  kind of device;
- the static settings, the vmap axes and every argument's tree, shape and dtype.

It applies only where all of that covers the program: fpijax's own declarations only (a plant,
law, kinematic design or nominal passed as an object or found by entry point carries code of
its own, and so compiles as before), with a JAX cache directory switched on and a usable
signing key (:mod:`fpijax.batch._executable_store` keeps the entries).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from functools import lru_cache
from pathlib import Path

# Looked up when called, so that a test's replacement of a chooser is seen.
from fpijax.batch import _compile_options as xla_options

# The entry format: digested into every key, so entries of another format never match.
FORMAT = "fpijax-executable-3"

# JAX_* variables that say where things are, not what a program computes.
_PLACES = ("JAX_COMPILATION_CACHE_DIR", "JAX_PERSISTENT_CACHE_", "JAX_PLATFORMS", "JAX_COORD")


@lru_cache(maxsize=1)
def _sources_digest() -> str:
    package = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def build_settings() -> dict[str, str]:
    """What a compiled program depends on beyond the config and the package versions, read
    without JAX. The resume plan records it, and the processes of a sweep compare it before
    starting.

    **Returns:**

    A dict of strings: ``fpijax source`` (sha256 of every source file), ``XLA_FLAGS``,
    ``JAX_* environment`` (the ``JAX_*`` variables a user can change between runs, as JSON)
    ``compile options`` (the XLA options fpijax chooses for this CPU,
    :mod:`fpijax.batch._compile_options`) and ``FPIJAX_SLOW_MATH`` (the slow math path).
    """
    options = {
        k: v
        for k, v in sorted(os.environ.items())
        if k.startswith("JAX_") and not k.startswith(_PLACES)
    }
    return {
        "fpijax source": _sources_digest(),
        "XLA_FLAGS": os.environ.get("XLA_FLAGS", ""),
        "JAX_* environment": json.dumps(options, sort_keys=True),
        "compile options": xla_options.describe(xla_options.compile_options()),
        # fpijax._fastmath.SLOW_MATH_VARIABLE (not imported: it imports JAX): libm functions
        # and plain sums instead of the fast forms trace another program.
        "FPIJAX_SLOW_MATH": os.environ.get("FPIJAX_SLOW_MATH", ""),
    }


def cpu_digest() -> str:
    """The instruction sets a binary may use, as a digest.

    **Returns:**

    The hex sha256 of the machine type and its CPU flags.
    """
    return hashlib.sha256(f"{platform.machine()} {xla_options.cpu_flags()}".encode()).hexdigest()


def build_inputs() -> dict[str, str]:
    """What a cached executable must have been built for.

    **Returns:**

    :func:`build_settings`, with ``jax options`` (the JAX settings that change a traced
    program, read from JAX wherever they were set, as JSON) and ``cpu`` (:func:`cpu_digest`).
    """
    import jax

    options = {
        name: str(getattr(jax.config, name, None))
        for name in (
            "jax_enable_x64",
            "jax_default_matmul_precision",
            "jax_numpy_dtype_promotion",
            "jax_numpy_rank_promotion",
            "jax_default_prng_impl",
            "jax_threefry_partitionable",
        )
    }
    return {
        **build_settings(),
        "jax options": json.dumps(options, sort_keys=True),
        "cpu": cpu_digest(),
    }


class Key(str):
    """A cache key (hex), carrying ``inputs``: the digests its entry's header must repeat."""

    inputs: dict


def entry_key(args, static, axes) -> Key | None:
    """The cache key of the sweep program ``fn.lower(args, static, axes)``.

    **Arguments:**

    - ``args``: the program's parameter pytree, its leaves on one device.
    - ``static``: the static settings (a ``Static`` NamedTuple).
    - ``axes``: the vmap ``in_axes`` tree of ``args``.

    **Returns:**

    The :class:`Key`, or None where the cache does not apply (module docstring).
    """
    import jax
    import jaxlib
    import numpy

    from fpijax.batch._cache import cache_state, signing_key

    if not cache_state()["enabled"]:
        return None
    from fpijax.config._register import is_builtin

    decls = declarations(static)
    if not all(is_builtin(d) for d in decls.values()):  # only code the cache hashed
        return None
    if signing_key() is None:  # no usable key: JAX's cache (a checked folder) stores it
        return None
    leaves, tree = jax.tree.flatten(args)

    def digest(*items: str) -> str:
        return hashlib.sha256("\0".join(items).encode()).hexdigest()

    inputs = {
        **build_inputs(),
        "versions": digest(jax.__version__, jaxlib.__version__, numpy.__version__, sys.version),
        "static": digest(repr(static._replace(**{k: d.name for k, d in decls.items()})),
                         repr(axes), *declaration_contents(static)),
        # A single-device program: the binary loads on any device of this kind.
        "signature": digest(
            repr(sorted({(d.platform, d.device_kind) for x in leaves for d in x.devices()})),
            str(tree),
            *(f"{x.shape} {x.dtype}" for x in leaves),
        ),
    }
    key = Key(digest(FORMAT, *(f"{k}={v}" for k, v in sorted(inputs.items()))))
    key.inputs = inputs
    return key


def declaration_contents(static) -> tuple[str, ...]:
    """The content hash (fpijax/_content.py) of every declaration of a Static-like tuple.

    **Arguments:**

    - ``static``: a NamedTuple.

    **Returns:**

    ``"field=hash"`` strings, in field order.
    """
    from fpijax._content import content_hash

    return tuple(f"{k}={content_hash(d)}" for k, d in declarations(static).items())


def declarations(static) -> dict:
    """The declarations among a Static-like NamedTuple's fields.

    **Arguments:**

    - ``static``: a NamedTuple.

    **Returns:**

    field → value, for every field holding an object with a ``name`` (a Plant, Law,
    Kinematic, …), not a plain value.
    """
    plain = (str, bytes, int, float, bool, type(None))
    return {k: v for k, v in static._asdict().items()
            if not isinstance(v, plain) and isinstance(getattr(v, "name", None), str)}
