"""A cache of compiled sweep executables, beside JAX's persistent compilation cache.

JAX's cache answers only after the program has been traced and lowered, because its key is
the lowered module: for the m2 preset that is 0.3 s of the 0.5 s a cached compile took
(benchmarks/README.md, start-up). This cache keys the serialised executable on what
determines the program instead, and so skips tracing and lowering on a hit:

- the bytes of every source file of the fpijax package (any edit misses);
- the versions of JAX, jaxlib, NumPy and Python, ``XLA_FLAGS``, the XLA options fpijax
  compiles with (:mod:`fpijax.batch._compile_options`), the JAX settings that change a traced
  program (float64, matmul precision, dtype promotion), the machine and its CPU
  flags, the kind of device;
- the static settings, the vmap axes and every argument's tree, shape and dtype.

The program is a single-device one, one device's share of a chunk, and its binary runs on
any device of the kind (:func:`load_on`): :func:`on_devices` puts the one binary on every
device of a sweep, so that every device runs the same code, whatever the device count or
the process.

It is used only where all of that covers the program: fpijax's own declarations only (plant,
law, kinematic design: one passed as an object or found by entry point carries code of its
own, so those compile as before) and a
JAX cache directory switched on (the entries live beside JAX's, named
``fpijax-exe-<key>``); under ``jax.distributed`` every process reads and writes it (writes
are atomic). Any failure to read, write or load an entry falls back to compiling, with
nothing lost.

Loading an entry runs it (its payload is a pickle), so only this user's own entries are
loaded. An entry is ``<hmac>\n<header>\n<payload>``: the hex HMAC-SHA256, under the user's
key (:func:`fpijax.batch._cache.signing_key`, kept outside the cache), of everything after
it. The HMAC is checked before anything else in the file is parsed; then the header must
name this very key and the same inputs (:func:`build_inputs`, the static settings and the
argument signature), so an entry renamed from another config's is a miss too. A failed check
is a miss with a warning.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import os
import platform
import sys
import tempfile
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

FORMAT = "fpijax-executable-3"
_MAX_ENTRY_BYTES = 1 << 30


@lru_cache(maxsize=1)
def _sources_digest() -> str:
    package = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


# JAX_* variables that say where things are, not what a program computes.
_PLACES = ("JAX_COMPILATION_CACHE_DIR", "JAX_PERSISTENT_CACHE_", "JAX_PLATFORMS", "JAX_COORD")


def build_settings() -> dict[str, str]:
    """What a compiled program depends on beyond the config and the package versions, read
    without JAX: the fpijax source (sha256 of every file), ``XLA_FLAGS`` and the ``JAX_*``
    settings in the environment (the compile options a user can change between runs), and
    the XLA options fpijax chooses for this CPU (:mod:`fpijax.batch._compile_options`). The
    resume plan records it, and the processes of a sweep compare it before starting."""
    from fpijax.batch._compile_options import compile_options, describe

    options = {
        k: v
        for k, v in sorted(os.environ.items())
        if k.startswith("JAX_") and not k.startswith(_PLACES)
    }
    return {
        "fpijax source": _sources_digest(),
        "XLA_FLAGS": os.environ.get("XLA_FLAGS", ""),
        "JAX_* environment": json.dumps(options, sort_keys=True),
        "compile options": describe(compile_options()),
    }


def cpu_digest() -> str:
    """sha256 of the machine type and its CPU flags (the instruction sets a binary may use)."""
    from fpijax.batch._compile_options import cpu_flags

    return hashlib.sha256(f"{platform.machine()} {cpu_flags()}".encode()).hexdigest()


def build_inputs() -> dict[str, str]:
    """:func:`build_settings`, the JAX settings that change a traced program (read from JAX,
    wherever they were set) and the CPU: what a cached executable must have been built for."""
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
    """The cache key of ``fn.lower(args, static, axes)`` (``args`` on one device), or None
    where the cache does not apply (see the module docstring)."""
    import jax
    import jaxlib
    import numpy

    from fpijax.batch._cache import cache_state

    if not cache_state()["enabled"]:
        return None
    from fpijax.config._register import is_builtin

    decls = declarations(static)
    if not all(is_builtin(d) for d in decls.values()):  # only code the cache hashed
        return None
    from fpijax.batch._cache import signing_key

    if signing_key() is None:  # no usable key: JAX's cache (a checked folder) stores it
        return None
    leaves, tree = jax.tree.flatten(args)

    def digest(*items: str) -> str:
        return hashlib.sha256("\0".join(items).encode()).hexdigest()

    inputs = {
        **build_inputs(),
        "versions": digest(jax.__version__, jaxlib.__version__, numpy.__version__, sys.version),
        "static": digest(repr(static._replace(**{k: d.name for k, d in decls.items()})),
                         repr(axes)),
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


@contextmanager
def instead_of_jax_cache(key: str | None):
    """Compiles in this block are not written to JAX's cache where ``key`` is not None:
    this cache stores them. A binary JAX's cache loads re-serialises into a copy that fails
    to run (NOT_FOUND: Function wrapped_iota not found), so an entry of JAX's beside a lost
    or damaged one of ours would keep ours from being written again."""
    import jax

    if key is None:
        yield
        return
    before = jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_persistent_cache_min_compile_time_secs", math.inf)
    try:
        yield
    finally:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", before)


def _path(key: str) -> Path:
    import jax

    return Path(jax.config.jax_compilation_cache_dir) / f"fpijax-exe-{key}"


def _warn(message: str) -> None:
    import warnings

    warnings.warn(message, stacklevel=3)


def _read_entry(path: Path) -> bytes | None:
    """The bytes of ``path`` (not followed if a link), or None where it does not exist."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        return None
    with os.fdopen(fd, "rb") as f:
        return f.read(_MAX_ENTRY_BYTES + 1)


def _authentic(key: Key, blob: bytes, secret: bytes, path: Path) -> tuple[dict, bytes] | None:
    """The header and payload of ``blob`` where its HMAC is right and its header names ``key``
    and its inputs; None (with a warning) otherwise. Nothing is parsed before the HMAC."""
    mac, sep, body = blob.partition(b"\n")
    want = hmac.new(secret, body, hashlib.sha256).hexdigest().encode()
    if not sep or len(blob) > _MAX_ENTRY_BYTES or not hmac.compare_digest(mac, want):
        _warn(f"ignoring cache entry {path}: not signed with this user's key; compiling instead")
        return None
    header, sep, payload = body.partition(b"\n")
    meta = json.loads(header)
    if meta.get("format") != FORMAT:
        return None
    if meta.get("key") != str(key) or meta.get("inputs") != key.inputs:
        _warn(f"ignoring cache entry {path}: it was written for other inputs; compiling instead")
        return None
    return meta, payload


def load(key: Key | None, args):
    """(binary, program): the cached binary for ``key`` (see :func:`serialized`) and it
    loaded on the device of ``args``, called as ``program(args)``; None on a miss."""
    if key is None:
        return None
    import jax

    from fpijax.batch._cache import signing_key

    secret = signing_key()
    if secret is None:
        return None
    path = _path(key)
    try:
        blob = _read_entry(path)
        if blob is None:
            return None
        checked = _authentic(key, blob, secret, path)
        if checked is None:
            return None
        meta, payload = checked
        in_tree = jax.tree.structure(((args,), {}))
        out_tree = jax.tree.structure({name: 0 for name in meta["outputs"]})
        binary = payload, in_tree, out_tree
        (device,) = {d for x in jax.tree.leaves(args) for d in x.devices()}
        return binary, load_on(binary, device)
    except Exception:  # a missing, partial or foreign entry: compile instead
        return None


def serialized(compiled):
    """(payload, in_tree, out_tree): the binary of ``compiled``, as
    :func:`jax.experimental.serialize_executable.serialize` gives it; None where it cannot."""
    from jax.experimental.serialize_executable import serialize

    try:
        return serialize(compiled)
    except Exception:  # a program that cannot be serialised: compiled per device instead
        return None


def load_on(binary, device):
    """The single-device executable ``binary`` (:func:`serialized`) loaded onto ``device``,
    whichever device it was compiled for.

    ``deserialize_and_load`` keeps the device the program was compiled for (its binary would
    refuse buffers on any other), so its unpickler is retargeted: every device the pickle
    names becomes ``device``, and the binary is loaded with ``device`` as its assignment, as
    JAX's own cache loads an executable compiled elsewhere. The code itself is unchanged.
    """
    import io

    import jax
    import numpy as np
    from jax._src.lib import xla_client as xc
    from jax.experimental.serialize_executable import _JaxPjrtUnpickler

    class Retarget(_JaxPjrtUnpickler):
        def persistent_load(self, pid):
            if pid[0] == "device":
                return device
            if pid[0] == "exec":
                options = xc.CompileOptions()
                options.device_assignment = xc.DeviceAssignment.create(np.array([[device.id]]))
                return self.backend.deserialize_executable(
                    pid[1], xc.DeviceList((device,)), options
                )
            return super().persistent_load(pid)

    payload, in_tree, out_tree = binary
    unloaded, args_info, no_kwargs = Retarget(io.BytesIO(payload), device.client, [device]).load()
    return jax.stages.Compiled(
        unloaded.load(), [], in_tree.unflatten(args_info), out_tree, no_kwargs=no_kwargs
    )


def on_devices(devices, binary, compiled, compile_on) -> list:
    """One single-device program on each of ``devices`` (a list, in order).

    ``compiled`` (or None), compiled for ``devices[0]``, serves that device; every other one
    loads ``binary``, the same code (:func:`load_on`). Where that fails (no binary, or a JAX
    without the private pieces :func:`load_on` uses), ``compile_on(device)`` compiles the
    same HLO for the device, through the same single-device pipeline.
    """
    out = []
    for i, device in enumerate(devices):
        program = compiled if i == 0 else None
        if program is None and binary is not None:
            try:
                program = load_on(binary, device)
            except Exception:  # see the docstring: compiled again, to the same code
                program = None
        out.append(program if program is not None else compile_on(device))
    return out


def save(key: Key | None, binary, args) -> bool:
    """Store ``binary`` (:func:`serialized`) under ``key`` (atomically), signed (module
    docstring); False where it cannot be stored."""
    if key is None or binary is None:
        return False
    import jax

    from fpijax.batch._cache import signing_key

    secret = signing_key()
    if secret is None:
        return False

    try:
        payload, in_tree, out_tree = binary
        outputs = list(jax.tree.unflatten(out_tree, [0] * out_tree.num_leaves))
        # Only flat dicts of arrays are stored: their trees rebuild exactly from the names.
        if in_tree != jax.tree.structure(((args,), {})) or out_tree != jax.tree.structure(
            {name: 0 for name in outputs}
        ):
            return False
        header = json.dumps(
            {"format": FORMAT, "key": str(key), "inputs": key.inputs, "outputs": outputs}
        ).encode()
        body = header + b"\n" + payload
        mac = hmac.new(secret, body, hashlib.sha256).hexdigest().encode()
        path = _path(key)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".fpijax-exe-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(mac + b"\n" + body)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return True
    except Exception:  # a full disk, a read-only cache: the run goes on uncached
        return False


def declarations(static) -> dict:
    """field → declaration of a Static-like NamedTuple: every field holding an object with a
    ``name`` (a Plant, Law, Kinematic, …), not a plain value."""
    plain = (str, bytes, int, float, bool, type(None))
    return {k: v for k, v in static._asdict().items()
            if not isinstance(v, plain) and isinstance(getattr(v, "name", None), str)}
