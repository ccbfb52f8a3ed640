"""fpijax's executable cache on disk: compiled sweep programs, serialised and signed.

Entries live beside JAX's in its cache directory, named ``fpijax-exe-<key>``
(:mod:`fpijax.batch._program_key` gives the key); under ``jax.distributed`` every process
reads and writes them (writes are atomic). Any failure to read, write or load an entry falls
back to compiling, with nothing lost.

Loading an entry runs it (its payload is a pickle), so only this user's own entries are
loaded. An entry is ``<hmac>\\n<header>\\n<payload>``: the hex HMAC-SHA256, under the user's
key (:func:`fpijax.batch._cache.signing_key`, kept outside the cache), of everything after
it. The HMAC is checked before anything else in the file is parsed; then the header must
name this very key and the same inputs (:func:`fpijax.batch._program_key.build_inputs`, the
static settings and the argument signature), so an entry renamed from another config's is a
miss too. A failed check is a miss with a warning.

A stored program is a single-device one, one device's share of a chunk; its binary loads on
the device it was compiled for (:func:`load_on`), and the other devices compile the same HLO.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from fpijax.batch._cache import signing_key
from fpijax.batch._program_key import FORMAT, Key

_MAX_ENTRY_BYTES = 1 << 30


@contextmanager
def instead_of_jax_cache(key: str | None):
    """Keep the compiles in this block out of JAX's cache where this cache stores them.

    A binary JAX's cache loads re-serialises into a copy that fails to run (NOT_FOUND:
    Function wrapped_iota not found), so an entry of JAX's beside a lost or damaged one of
    ours would keep ours from being written again.

    **Arguments:**

    - ``key``: the program's :class:`~fpijax.batch._program_key.Key`; None leaves JAX's
      cache as it is.
    """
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
    """The cached program for ``key``, loaded on the device of ``args``.

    **Arguments:**

    - ``key``: the program's :class:`~fpijax.batch._program_key.Key`, or None.
    - ``args``: the program's parameter pytree, its leaves on one device.

    **Returns:**

    ``(binary, program)``: the cached binary (as :func:`serialized` gives it) and it loaded,
    called as ``program(args)``; None on a miss (no key, no entry, a failed check).
    """
    if key is None:
        return None
    import jax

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
    """The binary of a compiled program.

    **Arguments:**

    - ``compiled``: a ``jax.stages.Compiled`` single-device program.

    **Returns:**

    ``(payload, in_tree, out_tree)``, as
    :func:`jax.experimental.serialize_executable.serialize` gives it; None where it cannot.
    """
    from jax.experimental.serialize_executable import serialize

    try:
        return serialize(compiled)
    except Exception:  # a program that cannot be serialised: compiled per device instead
        return None


def load_on(binary, device):
    """A single-device binary loaded onto ``device``, through JAX's public
    ``deserialize_and_load``.

    The binary names the device it was compiled for, and loads only there: on any other
    device this raises, and the caller compiles the same HLO for that device instead (the
    same single-device pipeline, so the same code and the same bits). Loading it elsewhere
    would need JAX's private unpickler and device-assignment types, which fpijax does not use.

    **Arguments:**

    - ``binary``: ``(payload, in_tree, out_tree)`` from :func:`serialized`.
    - ``device``: a JAX device.

    **Returns:**

    A ``jax.stages.Compiled`` that runs on ``device``.

    **Raises:**

    - `KeyError` (or JAX's error) where the binary was compiled for another device.
    """
    from jax.experimental.serialize_executable import deserialize_and_load

    payload, in_tree, out_tree = binary
    return deserialize_and_load(payload, in_tree, out_tree, backend=device.client,
                                execution_devices=[device])


def save(key: Key | None, binary, args) -> bool:
    """Store a binary under its key, signed (module docstring), atomically.

    **Arguments:**

    - ``key``: the program's :class:`~fpijax.batch._program_key.Key`, or None.
    - ``binary``: ``(payload, in_tree, out_tree)`` from :func:`serialized`, or None.
    - ``args``: the program's parameter pytree (its tree is checked against ``in_tree``).

    **Returns:**

    Whether it was stored: False with no key or binary, no signing key, a program whose
    input or output is not a flat dict of arrays, or a failed write.
    """
    if key is None or binary is None:
        return False
    import jax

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
