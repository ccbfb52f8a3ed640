"""One chunk of points on this process's devices: the step every executor runs.

The in-process sweep and each Dask worker (:mod:`fpijax.batch._dask`) run a chunk the same
way: its points are split into one share per local device, each share padded to a multiple
of ``LANES`` points, and every device runs the one single-device program
(:mod:`fpijax.batch._programs`) on its share. A point's bits depend neither on the chunk
size, nor on the device count, nor on the process or machine that ran it (of one vector
width): XLA's CPU code for a share of 1 point, or a remainder loop, rounds differently from
its vector loop (docs/notes/perf.md), so every share runs the vector loop.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

import numpy as np

from fpijax._names import SUMMARY_NAMES
from fpijax.batch._programs import share_programs

# Points per device share are padded to a multiple of this (module docstring).
LANES = 32


def local_devices(count: int | None = None) -> list:
    """The first ``count`` devices of this process (all by default), by id.

    **Arguments:**

    - ``count``: how many (at least 1, at most what there is); None for all.

    **Returns:**

    A list of JAX devices.
    """
    import jax

    devices = sorted(jax.local_devices(), key=lambda d: d.id)
    return devices[: max(1, min(count, len(devices)))] if count is not None else devices


def padded_batch(chunk: int, devices: int) -> int:
    """The lanes a chunk of ``chunk`` points runs in on ``devices`` devices: one share per
    device, each a multiple of ``LANES``.

    **Arguments:**

    - ``chunk``: points per chunk.
    - ``devices``: the devices a chunk is split over.

    **Returns:**

    The padded batch (a multiple of ``LANES`` × ``devices``).
    """
    return devices * LANES * math.ceil(chunk / (devices * LANES))


class ChunkRunner:
    """Runs chunks of one sweep's points on this process's devices, compiling once.

    **Arguments:**

    - ``base``: the parameter pytree with the shared keys set (unbatched).
    - ``static``: the static settings.
    - ``axes``: the vmap ``in_axes`` tree of a share (0 at the varying keys).
    - ``chunk``: points per chunk (the last may be smaller; it is padded like the others).
    - ``devices``: how many local devices to split a chunk over (None: all).

    Calling it with ``{key: values of shape (n,)}`` (n ≤ chunk, the varying keys) returns
    ``{summary name: host array of shape (n,)}``. ``compile_seconds``, ``run_seconds`` and
    ``cache_hits`` add up over the calls; ``reused`` says whether this process already had
    the programs.
    """

    def __init__(self, base, static, axes, chunk: int, devices: int | None = None):
        self.base, self.static, self.axes = base, static, axes
        self.devices = local_devices(devices)
        self.batch = padded_batch(chunk, len(self.devices))
        self.share = self.batch // len(self.devices)
        self.programs = None
        self.compile_seconds = self.run_seconds = 0.0
        self.cache_hits, self.reused = 0, False
        self._on_device: dict = {}

    def _share(self, varying: Mapping[str, np.ndarray], k: int, device):
        """The k-th device's share of a chunk, on ``device``, padded with its last point."""
        import jax
        import jax.numpy as jnp

        from fpijax._params import replace_dotted

        if device not in self._on_device:  # the shared leaves go to each device once
            tree = jax.tree.map(jnp.asarray, self.base)
            if any(x.devices() != {device} for x in jax.tree.leaves(tree)):
                tree = jax.device_put(tree, device)
            self._on_device[device] = tree
        params = self._on_device[device]
        n = len(next(iter(varying.values())))
        idx = np.arange(k * self.share, (k + 1) * self.share).clip(max=n - 1)
        for key, v in varying.items():
            params = replace_dotted(params, key, jax.device_put(np.asarray(v)[idx], device),
                                    batched=True)
        return params

    def __call__(self, varying: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        import jax

        n = len(next(iter(varying.values())))
        shares = [self._share(varying, k, d) for k, d in enumerate(self.devices)]
        if self.programs is None:
            t0 = time.perf_counter()
            local = list(enumerate(self.devices))
            self.programs, self.cache_hits, self.reused = share_programs(
                shares[0], self.static, self.axes, local
            )
            self.compile_seconds += time.perf_counter() - t0
        t1 = time.perf_counter()
        # All shares are dispatched before any is awaited: the devices run side by side.
        outs = jax.block_until_ready([f(x) for f, x in zip(self.programs, shares)])
        res = {name: np.concatenate([np.asarray(o[name]) for o in outs])[:n]
               for name in SUMMARY_NAMES}
        self.run_seconds += time.perf_counter() - t1
        return res
