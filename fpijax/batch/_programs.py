"""The compiled program of a sweep, one per device, and its reuse within the process.

A sweep compiles one single-device program, the jitted ``vmap`` of the summary-only closed
loop for one device's share of a chunk, and runs that one binary on every device
(:func:`on_devices`), so that every device runs the same code, whatever the device count or
the process. A partitioned (SPMD) program is optimised in another pass order (CSE before the
algebraic simplifier), so its arithmetic, and so its rounding, would differ from one device's.

The program comes, in this order, from this process's earlier sweeps of the same shapes
(neither JAX's cache nor fpijax's answers before tracing and lowering), from fpijax's
executable cache (:mod:`fpijax.batch._executable_store`), or from compiling.
"""

from __future__ import annotations

import json
from collections import OrderedDict

# Module attributes, looked up when called: a test may replace one.
from fpijax.batch import _compile_options as xla_options
from fpijax.batch import _executable_store as store
from fpijax.batch import _program_key as program_key
from fpijax.batch._cache import count_cache_hits


def _batched_fn():
    import jax

    from fpijax._loop import closed_loop

    def summaries(params, static, axes):
        run = lambda p: closed_loop(p, static, traces=False)[0]  # noqa: E731
        return jax.vmap(run, in_axes=(axes,))(params)

    return jax.jit(summaries, static_argnames=("static", "axes"))


_BATCHED = None


def batched_summaries():
    """The jitted ``vmap`` of the summary-only closed loop (created once per process).

    **Returns:**

    A jitted function ``(params, static, axes) → summaries``: ``params`` batched along the
    axes marked 0 in ``axes`` (vmap ``in_axes``), ``static`` the static settings; the
    summaries are a dict of arrays of shape (batch,).
    """
    global _BATCHED
    if _BATCHED is None:
        _BATCHED = _batched_fn()
    return _BATCHED


# Programs this process compiled or loaded, by what makes them; a few only.
_PROGRAMS: OrderedDict = OrderedDict()
_MAX_PROGRAMS = 8


def share_programs(first, static, axes, local) -> tuple[list, int, bool]:
    """The single-device program of a share like ``first``, on every local device.

    **Arguments:**

    - ``first``: one device's share of a chunk (a parameter pytree), on ``local[0]``'s device.
    - ``static``: the static settings.
    - ``axes``: the vmap ``in_axes`` tree of ``first``.
    - ``local``: ``(place in the mesh, device)`` of this process's devices, in mesh order.

    **Returns:**

    ``(programs, cache_hits, reused)``: one program per local device, in order, each called
    as ``program(share)``; the persistent-cache hits of the compile (1 for an entry of
    fpijax's cache); whether this process already had them.
    """
    import jax

    fn = batched_summaries()
    devices = [d for _, d in local]
    options = xla_options.compile_options(devices[0].platform)
    leaves, tree = jax.tree.flatten(first)
    # A second sweep of the same shapes in this process runs the programs it already has; the
    # declarations' content is in the key, so one whose content changed is compiled again.
    memo = (
        static, program_key.declaration_contents(static), axes, tree,
        tuple((x.shape, str(x.dtype)) for x in leaves),
        tuple(d.id for d in devices), xla_options.describe(options),
        json.dumps(program_key.build_inputs(), sort_keys=True),
    )
    if memo in _PROGRAMS:
        _PROGRAMS.move_to_end(memo)
        return _PROGRAMS[memo], 0, True

    def compile_on(args):
        return fn.lower(args, static, axes).compile(compiler_options=options or None)

    key = program_key.entry_key(first, static, axes)
    cached = store.load(key, first)
    if cached is not None:
        (binary, compiled), cache_hits = cached, 1
    else:
        binary = None
        with count_cache_hits() as hits, store.instead_of_jax_cache(key):
            compiled = compile_on(first)
        cache_hits = len(hits)
        # Only a fresh binary is stored or copied: one that JAX's cache loaded serialises
        # into a copy that fails to run ("Function wrapped_iota not found"); without it,
        # the other devices compile (from JAX's cache, after the first time).
        if not cache_hits and (key is not None or len(local) > 1):
            binary = store.serialized(compiled)
        store.save(key, binary, first)
    programs = on_devices(
        devices, binary, compiled, lambda d: compile_on(jax.device_put(first, d))
    )
    _PROGRAMS[memo] = programs
    while len(_PROGRAMS) > _MAX_PROGRAMS:
        _PROGRAMS.popitem(last=False)
    return programs, cache_hits, False


def on_devices(devices, binary, compiled, compile_on) -> list:
    """One single-device program on each of ``devices``.

    Where loading the binary fails (no binary, or a device other than the one it was
    compiled for: :func:`~fpijax.batch._executable_store.load_on`), the device compiles the
    same HLO, through the same single-device pipeline, to the same code.

    **Arguments:**

    - ``devices``: a list of devices.
    - ``binary``: ``(payload, in_tree, out_tree)``
      (:func:`~fpijax.batch._executable_store.serialized`), or None.
    - ``compiled``: the program compiled for ``devices[0]``, or None.
    - ``compile_on``: ``device → program``, compiling for ``device``.

    **Returns:**

    The programs, in the order of ``devices``: ``compiled`` for the first, ``binary`` loaded
    (or the program compiled) on each other one.
    """
    out = []
    for i, device in enumerate(devices):
        program = compiled if i == 0 else None
        if program is None and binary is not None:
            try:
                program = store.load_on(binary, device)
            except Exception:  # see the docstring: compiled again, to the same code
                program = None
        out.append(program if program is not None else compile_on(device))
    return out
