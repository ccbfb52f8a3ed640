"""Which devices a sweep shards its batch over.

On CPU, XLA runs one device's program on one thread, so a sweep on several cores needs as
many CPU devices. Their count (``jax_num_cpu_devices``) must be set before JAX starts its
backends; the entry points call :func:`request_cpu_devices` first thing.

Measured on the 2-core development machine (benchmarks/README.md): two CPU devices run a
4096-point sweep about 2.8× faster than one, so the default is one device per core.
"""

from __future__ import annotations

import os
import warnings

_REQUESTED: int | None = None


def available_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def request_cpu_devices(count: int | None = None) -> None:
    """Ask for ``count`` CPU devices (default: one per core) if JAX has not started yet.

    Once JAX's backends run, the count is fixed: a different request then only warns, and
    the sweep uses the devices there are.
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
    """A 1-D Mesh named ``points`` over ``count`` local devices (default: all)."""
    import jax
    import numpy as np
    from jax.sharding import Mesh

    devices = jax.local_devices()
    if count is not None:
        devices = devices[: max(1, min(count, len(devices)))]
    return Mesh(np.array(devices), ("points",))


def shard_points(tree, mesh):
    """Place every leaf of ``tree`` with its leading (batch) axis split over ``mesh``."""
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    def put(x):
        spec = PartitionSpec("points", *([None] * (x.ndim - 1)))
        return jax.device_put(x, NamedSharding(mesh, spec))

    return jax.tree.map(put, tree)
