"""``fpijax.batch._sweep``: summaries over a grid of perturbed parameters, with their floors.

The points and each one's exact-model floor (docs/method.md) run in the same compiled calls of
:func:`fpijax.batch._evaluate.evaluate_points`, vmapped in chunks over the devices; a model
form's floors run in the model's own program (:mod:`fpijax.batch._form_floor`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fpijax._errors import ConfigError
from fpijax._names import RESULT_NAMES
from fpijax._precision import enable_x64
from fpijax._run_result import summary_to_python
from fpijax._sweep_result import SweepResult
from fpijax._version import __version__
from fpijax.batch._devices import request_cpu_devices
from fpijax.batch._evaluate import (
    check_plant,
    evaluate_points,
    floor_values,
    model_value,
    start_failed,
    with_plant_keys,
)
from fpijax.batch._floors import add_floor_ratios, distinct_rows
from fpijax.batch._form_floor import evaluate_with_form_floors, is_form
from fpijax.batch._grid import Grid, parse_grid
from fpijax.config import _arguments as checks
from fpijax.config._config import Config
from fpijax.config._hash import config_hash
from fpijax.config._load import load_config, normalize_overrides
from fpijax.config._register import declarations_record
from fpijax.config._resources import check_resources

# Large enough that a typical grid runs as one chunk (docs/notes/perf.md: chunk size).
DEFAULT_BATCH = 8192


def sweep(
    config: str | Path | Mapping | Config | None = None,
    *,
    batch_size: int = DEFAULT_BATCH,
    progress: bool = False,
    devices: int | None = None,
    store=None,
    client=None,
    retries: int = 3,
    **overrides,
) -> SweepResult:
    """Run the config's ``sweep:`` grid and return a :class:`SweepResult` (in memory; the
    public ``fpijax.sweep`` adds ``out=`` for a result directory).

    **Arguments:**

    - `config`: a YAML path, a mapping or a :class:`~fpijax.Config` with a ``sweep:`` section.
    - `batch_size`: points per chunk at most (chunks are balanced; memory grows with it).
    - `progress`: a bar (terminal) or a line every few seconds (a log) on stderr.
    - `devices`: devices to split each chunk over (None: all; on CPU one per core); with
      `client`, per worker (None: the worker's own).
    - `store`: a chunk store that makes the sweep resumable (the CLI's ``--resume``).
    - `client`: a ``distributed.Client``: each chunk runs as one task on its cluster
      (needs ``fpijax[dask]``); None computes in this process.
    - `retries`: with `client`, how often the driver resubmits a chunk lost with its worker.
    - `**overrides`: dotted keys and values, as for :func:`fpijax.run`.

    **Returns:**

    A :class:`~fpijax.SweepResult`: ``summary`` (name → array over the grid's shape, with
    ``diverged`` flagging a diverged point, never an exception), ``floor``, ``coords``,
    ``sel(...)``, ``table()``, ``plot(name)``, ``save(out)``. Raises
    :class:`~fpijax.ConfigError` for a config or grid it refuses, before any computation.
    """
    checks.config_source(config)
    checks.check_xla_flags()  # XLA would end the process on a flag it rejects
    check_sweep_arguments(batch_size=batch_size, progress=progress, devices=devices,
                          store=store, client=client, retries=retries)
    cfg = load_config(config, normalize_overrides(overrides))
    grid = parse_grid(cfg)
    check_resources(cfg, points=grid.size, traces=False)
    return sweep_grid(cfg, grid, batch_size=batch_size, progress=progress, devices=devices,
                      store=store, client=client, retries=retries)


def check_sweep_arguments(*, batch_size=DEFAULT_BATCH, progress=False, devices=None,
                          store=None, client=None, retries=3) -> None:
    """Refuse a bad argument of :func:`sweep` (issue 19): a ConfigError naming it, before
    anything is read or runs."""
    checks.positive_int(batch_size, "batch_size")
    checks.flag(progress, "progress")
    checks.devices(devices)
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ConfigError(f"retries: got {retries!r}; allowed: an integer >= 0")
    if store is not None and not all(hasattr(store, m) for m in ("begin", "load", "save")):
        raise ConfigError(
            f"store: got {type(store).__name__}; allowed: a fpijax.io._resume.ChunkStore "
            "or None"
        )
    if client is not None and not hasattr(client, "submit"):
        raise ConfigError(
            f"client: got {type(client).__name__}; allowed: a distributed.Client or None"
        )


def sweep_grid(
    cfg: Config,
    grid: Grid,
    *,
    batch_size: int = DEFAULT_BATCH,
    progress: bool = False,
    devices: int | None = None,
    store=None,
    client=None,
    retries: int = 3,
) -> SweepResult:
    """:func:`sweep` of a config already loaded and checked, and its parsed grid (the one
    path of ``fpijax.sweep`` and ``fpijax sweep``: nothing is loaded or parsed again).

    **Arguments:**

    - `cfg`: the validated config.
    - `grid`: ``parse_grid(cfg)``.
    - the others: as for :func:`sweep`.

    **Returns:**

    The :class:`~fpijax.SweepResult`.
    """
    start = time.perf_counter()
    check_sweep_arguments(batch_size=batch_size, progress=progress, devices=devices,
                          store=store, client=client, retries=retries)
    flat = grid.flat_values()
    values = {k: np.asarray(v, dtype=float) for k, v in flat.items()}
    # The base config's own floor (model = plant at every unswept key) rides along too.
    base_point = {key: np.asarray([model_value(cfg, key)]) for key in flat}
    summaries, timings, base_floor = evaluate_with_floors(
        cfg, values, batch_size, progress=progress, devices=devices, store=store,
        extra_floor=base_point, client=client, retries=retries,
    )
    floor = summary_to_python(base_floor)
    shaped = {k: v.reshape(grid.shape) for k, v in summaries.items()}
    wall = time.perf_counter() - start
    diverged = int(np.sum(shaped["diverged"]))
    manifest = _manifest(cfg, grid, timings, wall, floor, diverged)
    return SweepResult(cfg, grid.axes, shaped, floor, manifest)


def evaluate_with_floors(
    config: Config,
    values: Mapping[str, np.ndarray],
    batch_size: int = DEFAULT_BATCH,
    extra_floor: Mapping[str, np.ndarray] | None = None,
    *,
    doctor: bool = True,
    prepared: tuple | None = None,
    **kwargs,
):
    """Summaries at the points, with the significance ratios over each point's own floor.

    The points and their floors run in the same compiled calls, each distinct configuration
    once: a floor identical to a point (or to another floor) is not run again, so a plant
    sweep adds one floor, and a point at the model's values is its own floor. ``extra_floor``
    (one point, unswept keys at their config values) adds one more floor, returned as the
    third value (a dict of scalars), or None. Returns (summaries with RESULT_NAMES of shape
    (P,), timings, extra floor).

    With ``doctor`` the plant declaration is checked first (:mod:`fpijax._doctor`, at the
    point farthest from the model); a point whose exact plant cannot start is marked
    ``start_failed``, never a refusal. ``prepared``: ``from_config(config)`` where the
    caller has it.
    """
    # The doctor's probe starts JAX: ask for the devices first, or the sweep gets one.
    if kwargs.get("client") is None:
        request_cpu_devices(kwargs.get("devices"))
    # Before the doctor's from_config: a process's first sweep probed in float32 (and so
    # compiled the probe again in its second).
    enable_x64()
    if is_form(config):  # a model form: its floor is another program
        return evaluate_with_form_floors(config, values, batch_size, extra_floor, doctor=doctor,
                                         prepared=prepared, **kwargs)
    size = len(next(iter(values.values()))) if values else 1
    floors = floor_values(config, values)
    if extra_floor is not None:
        extra = floor_values(config, {k: np.asarray(v, float) for k, v in extra_floor.items()})
        floors = {k: np.append(floors[k], extra[k]) for k in floors}
    keys = sorted(floors)  # every plant parameter, and the swept keys
    points = with_plant_keys(config, values, size)
    from fpijax._params import from_config

    prepared = prepared or from_config(config)
    if doctor:
        check_plant(prepared, values, points, floors, size)
    # One row per configuration, points first: a row's index in ``order`` is where it runs.
    rows = np.concatenate([
        np.stack([np.asarray(points[k], float) for k in keys], axis=1),
        np.stack([np.asarray(floors[k], float) for k in keys], axis=1),
    ])
    run, where = distinct_rows(rows)
    batch = {k: run[:, i] for i, k in enumerate(keys)}
    summaries, timings = evaluate_points(config, batch, batch_size, prepared=prepared,
                                         point_rows=where[:size], **kwargs)
    out = {k: v[where[:size]] for k, v in summaries.items()}
    floor_of = where[size:]
    add_floor_ratios(out, summaries, floor_of[:size])
    out["start_failed"] = start_failed(prepared, points, out)
    extra_summary = None
    if extra_floor is not None:
        j = floor_of[size]
        extra_summary = {k: v[j] for k, v in summaries.items()}
    return out, timings, extra_summary


def _manifest(
    cfg: Config, grid: Grid, timings: dict, wall: float, floor: dict, diverged: int
) -> dict:
    import jax

    from fpijax.batch._compile_options import compile_options

    points = grid.size
    cycles = cfg.n_cycles
    run_seconds = timings["run_seconds"]
    return {
        "name": cfg.name,
        "config": cfg.to_dict(),
        "grid_shape": list(grid.shape),
        "axes": [
            {
                "name": a.name,
                "keys": list(a.keys),
                "values": a.values.tolist(),
                "key_values": {k: v.tolist() for k, v in a.key_values.items()},
                "model_value": model_value(cfg, a.keys[0]),
            }
            for a in grid.axes
        ],
        "summary_names": list(RESULT_NAMES),
        "floor": floor,
        "versions": {"fpijax": __version__, "jax": jax.__version__, "numpy": np.__version__},
        "device": str(jax.devices()[0]),
        "device_count": timings["devices"],
        "points": points,
        "cycles": cycles,
        "batch_size": timings["batch_size"],
        "chunks": timings["chunks"],
        # the distinct configurations run (points and floors), the lanes computed (chunks x
        # padded batch), the keys batched, the XLA options
        "runs": timings["runs"],
        "lanes": timings["lanes"],
        "batched_keys": timings["batched_keys"],
        "compile_options": compile_options(jax.devices()[0].platform),
        "compile_seconds": timings["compile_seconds"],
        "run_seconds": run_seconds,
        "wall_seconds": wall,
        "cycles_per_second": points * cycles / run_seconds if run_seconds > 0 else None,
        "diverged_points": diverged,
        "config_hash": config_hash(cfg),
        # name, origin and content hash of each declaration used (what resume compares)
        "declarations": declarations_record(cfg),
        "resumed_chunks": timings["resumed_chunks"],
        "compile_cache": timings["compile_cache"],
        # in-process or dask; the chunks each process (this one, or each worker) computed,
        # with its compile and run seconds
        "executor": timings["executor"],
        "processes": timings["processes"],
    }
