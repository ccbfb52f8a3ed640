"""Summaries at points, vmapped in chunks over devices: the engine under sweeps, rank and GSA.

One compiled program for one device's share of a chunk (:mod:`fpijax.batch._programs`)
serves every chunk and every device: the chunks are balanced (:func:`chunk_points`) and the
last one is padded to the same batch size, so nothing recompiles, and every device runs the
one binary, so no point depends on the layout. Only the keys that vary over the points are
batched; the others stay shared scalar leaves. Summaries are reduced in the scan carry, so
memory grows with the number of points, never with points × cycles.

Beside it, what the callers of :func:`evaluate_points` share: each point's exact-model floor
(:func:`floor_values`, docs/method.md), the unswept plant keys filled in (:func:`with_plant_keys`),
and the plant doctor's two checks (:func:`check_plant`, :func:`start_failed`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

import numpy as np

from fpijax._names import SUMMARY_NAMES
from fpijax._precision import enable_x64
from fpijax.batch._chunk_runner import LANES as LANES
from fpijax.batch._chunk_runner import ChunkRunner, local_devices, padded_batch
from fpijax.batch._devices import request_cpu_devices
from fpijax.batch._progress import Progress
from fpijax.config._config import Config
from fpijax.config._model_value import model_value as model_value


def _config_value(config: Config, key: str) -> float:
    value = config.get(key)
    return float(value[0]) if isinstance(value, list) else float(value)


def with_plant_keys(config: Config, values: Mapping[str, np.ndarray], size: int) -> dict:
    """Points with every plant parameter given.

    **Arguments:**

    - ``config``: the configuration.
    - ``values``: key → values of shape (size,).
    - ``size``: the number of points.

    **Returns:**

    ``values`` (as float arrays), with every plant parameter not in it at the config's value.
    """
    out = {f"plant.{n}": np.full(size, _config_value(config, f"plant.{n}"))
           for n in config.plant_type.params}
    out.update({k: np.asarray(v, float) for k, v in values.items()})
    return out


def chunk_points(total: int, batch_size: int, devices: int) -> int:
    """Points per chunk: ceil(total / cap) chunks of equal size (the last one up to a few
    points smaller), cap being ``batch_size`` plus, where the batch spans at least one lane
    group (``LANES`` × ``devices``), one lane group more. So 4097 points at batch 4096 on 2
    devices run as one chunk of 4160 lanes, not two of 4096.

    **Arguments:**

    - ``total``: the number of points.
    - ``batch_size``: the points per compiled call asked for.
    - ``devices``: the devices a chunk is split over.

    **Returns:**

    The points per chunk (at least 1).
    """
    lanes = LANES * devices
    cap = batch_size + (lanes if batch_size >= lanes else 0)
    chunks = math.ceil(total / cap)
    return max(1, math.ceil(total / chunks))


def split_shared(values: Mapping[str, np.ndarray]) -> tuple[dict, dict]:
    """The keys that vary over the points, and those that do not. Shared keys become
    unbatched leaves, so what depends only on them is computed once per chunk (and the
    program is the kernel's).

    **Arguments:**

    - ``values``: key → values of shape (P,).

    **Returns:**

    ``(varying, shared)``: key → values (flattened) for the keys whose values differ
    somewhere, bit for bit; key → its one value for the others.
    """
    varying, shared = {}, {}
    for key, vals in values.items():
        vals = np.asarray(vals).reshape(-1)
        if vals.size and np.repeat(vals[:1], vals.size).tobytes() == vals.tobytes():
            shared[key] = vals[0]
        else:
            varying[key] = vals
    return varying, shared


def batch_params(base, values: Mapping[str, np.ndarray], size: int):
    """Parameters with the swept keys set point by point, along a leading batch axis.

    Every other leaf stays shared by all points: what depends only on them stays unbatched
    (in a plant sweep the nominal trajectory is computed once per chunk, not once per point).

    **Arguments:**

    - ``base``: the parameter pytree (``from_config(config)[0]``).
    - ``values``: dotted key → values of shape (size,).
    - ``size``: the number of points.

    **Returns:**

    ``(params, axes)``: the pytree, its leaves as JAX arrays, and the matching vmap
    ``in_axes`` tree (0 for a batched leaf, None for a shared one). Raises ValueError on a
    value array of another shape.
    """
    import jax
    import jax.numpy as jnp

    from fpijax._params import mark_batched, replace_dotted

    params = base
    axes = jax.tree.map(lambda _: None, base)
    for key, vals in values.items():
        vals = np.asarray(vals)
        if vals.shape != (size,):
            raise ValueError(f"{key}: expected {size} values, got shape {vals.shape}")
        params = replace_dotted(params, key, vals, batched=True)
        axes = mark_batched(axes, key)
    return jax.tree.map(jnp.asarray, params), axes


def evaluate_points(
    config: Config,
    values: Mapping[str, np.ndarray],
    batch_size: int,
    progress: bool = True,
    label: str = "sweep",
    devices: int | None = None,
    store=None,
    prepared=None,
    client=None,
    retries: int = 3,
    point_rows: np.ndarray | None = None,
) -> tuple[dict, dict]:
    """Summaries at arbitrary points, vmapped in chunks (module docstring).

    In this process, each chunk's batch axis is split over its devices; with a Dask
    ``client`` each chunk is one task on the cluster (:mod:`fpijax.batch._dask`), and this
    process only gathers the chunks as they return.

    **Arguments:**

    - ``config``: the configuration; its values hold at every key not in ``values``.
    - ``values``: key → values of shape (P,).
    - ``batch_size``: points per compiled call (:func:`chunk_points` balances the chunks).
    - ``progress``: whether to show a progress bar.
    - ``label``: the progress bar's label.
    - ``devices``: devices to split a chunk over (default: all); with ``client``, per worker.
    - ``store``: a :class:`fpijax.io._resume.ChunkStore` that persists each chunk as it
      returns and supplies the ones an interrupted run finished, or None.
    - ``prepared``: ``from_config(config)`` where the caller has it.
    - ``client``: a ``distributed.Client``, or None to compute in this process.
    - ``retries``: with ``client``, how often a chunk lost with its worker runs again.
    - ``point_rows``: for each grid point, its row in ``values`` (to name a failed chunk's
      grid points); None when the rows are the points.

    **Returns:**

    ``(summaries, timings)``: SUMMARY_NAMES → arrays of shape (P,), and the compile and run
    seconds, chunks, lanes, cache hit and per-worker records the manifest reports.
    """
    started = time.perf_counter()
    if client is None:
        request_cpu_devices(devices)
    enable_x64()
    from fpijax._params import from_config, replace_dotted
    from fpijax.batch._cache import cache_state

    base, static = prepared if prepared is not None else from_config(config)
    total = int(next(iter(values.values())).shape[0]) if values else 1
    # A key with one value for every point is a shared leaf: the program batches only what
    # varies (as the kernel benchmark does), and depends on the points, never on the chunks.
    varying, shared = split_shared(values)
    if not varying:
        # One configuration (a run at its floor): every key batched, as in a sweep over them,
        # so that it matches such a sweep's point to 1e-12 (XLA computes a shared leaf's
        # terms in scalar code, rounded otherwise).
        varying, shared = {k: np.full(total, v) for k, v in shared.items()}, {}
    for key, value in shared.items():
        base = replace_dotted(base, key, value)
    if not varying:  # vmap needs one batched leaf
        key = f"plant.{next(iter(config.plant_type.params))}"
        varying = {key: np.full(total, _config_value(config, key))}
    axes = batch_params(base, {key: v[:1] for key, v in varying.items()}, 1)[1]
    # A chunk is split over this process's devices, or over each worker's.
    width = len(local_devices(devices)) if client is None else devices or 1
    chunk = chunk_points(total, batch_size, width)
    if store is not None:  # an interrupted run's chunks are kept, and so is its layout
        chunk, finished = store.begin(total, chunk, SUMMARY_NAMES)
        done = {tuple(int(x) for x in r) for r in finished}
    else:
        done = set()
    ranges = [(lo, min(lo + chunk, total)) for lo in range(0, total, chunk)]
    pending = [r for r in ranges if r not in done]
    parts: dict[tuple[int, int], dict] = {}
    with Progress(total, label, enabled=progress) as bar:
        for r in ranges:
            if r in done:
                parts[r] = store.load(*r)
                bar.update(r[1] - r[0])

        def finished_chunk(r, part):
            parts[r] = part
            if store is not None:  # the driver alone writes the directory
                store.save(*r, part)
            bar.update(r[1] - r[0])

        if client is None:
            runner = ChunkRunner(base, static, axes, chunk, devices)
            for lo, hi in pending:
                finished_chunk((lo, hi), runner({k: v[lo:hi] for k, v in varying.items()}))
            workers = [{"worker": "this process", "chunks": len(pending),
                        "compile_seconds": runner.compile_seconds,
                        "run_seconds": runner.run_seconds,
                        "compile_cache_hit": runner.cache_hits > 0}]
            hits, reused = runner.cache_hits, runner.reused
            lanes = runner.batch
        else:
            from fpijax.batch._dask import run_on_cluster

            workers = run_on_cluster(
                client, (base, static, axes, chunk, devices), varying, pending,
                finished_chunk, retries=retries, point_rows=point_rows,
            )
            hits, reused = sum(w["compile_cache_hit"] for w in workers), False
            lanes = padded_batch(chunk, width)
    compile_seconds = max((w["compile_seconds"] for w in workers), default=0.0)
    run_seconds = sum(w["run_seconds"] for w in workers)
    summaries = {n: np.concatenate([parts[r][n] for r in ranges]) for n in SUMMARY_NAMES}
    timings = {
        "compile_seconds": compile_seconds,
        "run_seconds": run_seconds,
        "batch_size": chunk,
        "chunks": len(ranges),
        "runs": total,
        "lanes": lanes * len(ranges),
        "batched_keys": sorted(varying),
        "program_reused": reused,
        "devices": width,
        "resumed_chunks": len(done),
        "executor": "in-process" if client is None else "dask",
        "processes": workers,
        "wall_seconds": time.perf_counter() - started,
        "compile_cache": {**cache_state(), "hit": hits > 0},
    }
    return summaries, timings


def floor_values(config: Config, values: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The floor point of every point (docs/method.md): the model controlling a plant of its own
    values.

    **Arguments:**

    - ``config``: the configuration (its plant and model are of one type).
    - ``values``: key → values of shape (P,).

    **Returns:**

    key → values of shape (P,): each plant parameter at that point's model value
    (plant-only ones at 0); every other key as the point has it.
    """
    size = len(next(iter(values.values()))) if values else 1
    out = {k: np.asarray(v, dtype=float) for k, v in values.items()}
    for name in config.plant_type.params:
        model_key = f"model.{name}"
        if model_key in values:
            out[f"plant.{name}"] = np.asarray(values[model_key], dtype=float)
        else:
            out[f"plant.{name}"] = np.full(size, model_value(config, f"plant.{name}"))
    return out


def check_plant(prepared, values, points, floors, size: int) -> None:
    """The plant doctor (:func:`fpijax._doctor.diagnose_params`) at one point: the one
    farthest from its model (relative distance summed over the plant parameters), where an
    exact plant's order change shows most. It reports; it never refuses.

    **Arguments:**

    - ``prepared``: ``from_config(config)``, ``(params, static)``.
    - ``values``: the swept keys → values of shape (size,).
    - ``points``: :func:`with_plant_keys` of ``values``.
    - ``floors``: :func:`floor_values` of ``values`` (its first ``size`` rows are read).
    - ``size``: the number of points.
    """
    from fpijax._doctor import diagnose_params
    from fpijax._params import replace_dotted

    params, static = prepared
    distance = np.zeros(size)
    for name in static.plant.params:
        key = f"plant.{name}"
        plant, model = np.asarray(points[key], float), np.asarray(floors[key][:size], float)
        scale = np.maximum(np.maximum(np.abs(plant), np.abs(model)), 1e-300)
        distance += np.abs(plant - model) / scale
    at = int(np.argmax(distance))
    for key, v in values.items():
        params = replace_dotted(params, key, np.asarray(v)[at])
    diagnose_params(params, static, exact="report")


def start_failed(prepared, points, out) -> np.ndarray:
    """Per point, whether its exact plant cannot start (initial state or first force not
    finite). Such a point diverges in its first cycle, so only the points that diverged at
    t = 0 are examined (one vmapped call); the normal path computes nothing.

    **Arguments:**

    - ``prepared``: ``from_config(config)``, ``(params, static)``.
    - ``points``: key → values of shape (P,), every plant parameter given.
    - ``out``: the points' summaries (``diverged`` and ``t_diverged`` are read).

    **Returns:**

    A bool array of shape (P,).
    """
    failed = np.zeros(np.shape(out["diverged"]), bool)
    idx = np.flatnonzero(np.asarray(out["diverged"]) & (np.asarray(out["t_diverged"]) == 0.0))
    if idx.size:
        from fpijax._doctor import start_ok

        base, static = prepared
        params, axes = batch_params(base, {k: np.asarray(v)[idx] for k, v in points.items()},
                                    idx.size)
        failed[idx] = ~start_ok(params, static, axes)
    return failed
