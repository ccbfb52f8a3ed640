"""Which devices a sweep splits its batch over.

Each device runs the same single-device program on its share (:mod:`fpijax.batch._programs`),
never a partitioned one, so that a point's bits do not depend on the device count. On CPU,
XLA runs one device's program on one thread, so a sweep on several cores needs as
many CPU devices. Their count (``jax_num_cpu_devices``) must be set before JAX starts its
backends; the entry points call :func:`request_cpu_devices` first thing.

The default is one CPU device per core, the fastest count measured
(docs/notes/perf.md). On a Dask cluster (:mod:`fpijax.batch._dask`) the count is per
worker, each worker its own process.
"""

from __future__ import annotations

import os
import warnings

_REQUESTED: int | None = None


def available_cores() -> int:
    """The cores this process may run on (its affinity where the OS has one)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def request_cpu_devices(count: int | None = None) -> None:
    """Ask for CPU devices, if JAX has not started yet (a process-wide JAX setting).

    Once JAX's backends run, the count is fixed: a different request then only warns, and
    the sweep uses the devices there are.

    **Arguments:**

    - ``count``: the number of CPU devices (default: :func:`available_cores`).
    """
    global _REQUESTED
    import jax

    want = count or available_cores()
    if _REQUESTED == want:
        return
    try:
        jax.config.update("jax_num_cpu_devices", want)
        _REQUESTED = want
    except RuntimeError:
        have = len(jax.devices("cpu"))
        if count is not None and have < count:
            warnings.warn(
                f"JAX already started with {have} CPU device(s); {count} were asked for. "
                "Start a fresh process (or call fpijax before any other JAX work) to get them.",
                stacklevel=3,
            )


def points_mesh(count: int | None = None):
    """The devices a partitioned benchmark program splits its points over.

    **Arguments:**

    - ``count``: how many of this process's devices (default: all).

    **Returns:**

    A 1-D :class:`jax.sharding.Mesh` with the one axis ``points``.
    """
    import numpy as np
    from jax.sharding import Mesh

    from fpijax.batch._chunk_runner import local_devices

    return Mesh(np.array(local_devices(count)), ("points",))


def shard_points(tree, mesh, axes=None):
    """Place a pytree on a mesh, batched leaves split and the others replicated. (For
    benchmarks of a partitioned program; a sweep places each device's share itself.)

    **Arguments:**

    - ``tree``: a pytree of arrays.
    - ``mesh``: a :func:`points_mesh`.
    - ``axes``: the vmap ``in_axes`` tree of ``tree`` (0 or None per leaf); None splits
      every leaf along its first axis.

    **Returns:**

    ``tree`` with its leaves as global arrays on ``mesh``.
    """
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    def put(axis, x):
        if axis is None:
            spec = PartitionSpec()
        else:
            spec = PartitionSpec("points", *([None] * (x.ndim - 1)))
        return jax.device_put(x, NamedSharding(mesh, spec))

    if axes is None:
        axes = jax.tree.map(lambda _: 0, tree)
    return jax.tree.map(put, axes, tree, is_leaf=lambda a: a is None)
