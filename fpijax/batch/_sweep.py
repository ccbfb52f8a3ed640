"""``fpijax.batch._sweep``: summaries over a grid of perturbed parameters, vmapped in chunks.

One jit-compiled ``vmap`` of the summary-only closed loop, for one device's share of a chunk,
serves every chunk and every device: the chunks are balanced (:func:`chunk_points`) and the
last one is padded to the same batch size, so nothing recompiles, and every device runs the
one binary, so no point depends on the layout. Only the keys that vary over the points are
batched; the others stay shared scalar leaves. Summaries are reduced in the scan carry, so
memory grows with the number of points, never with points × cycles.
"""

from __future__ import annotations

import json
import math
import time
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fpijax.config import _arguments as checks
from fpijax._errors import ConfigError
from fpijax._names import RESULT_NAMES, SUMMARY_NAMES
from fpijax._precision import enable_x64
from fpijax._run_result import summary_to_python
from fpijax._sweep_result import SweepResult
from fpijax._version import __version__
from fpijax.batch._devices import points_mesh, request_cpu_devices
from fpijax.batch._floors import add_floor_ratios, distinct_rows
from fpijax.batch._grid import Grid, parse_grid
from fpijax.batch._progress import Progress
from fpijax.config._config import Config
from fpijax.config._hash import config_hash
from fpijax.config._load import load_config, normalize_overrides
from fpijax.config._resources import check_resources

# Large enough that a typical grid runs as one chunk (docs/notes/perf.md: chunk size).
DEFAULT_BATCH = 8192
# Points per device share are padded to a multiple of this (see evaluate_points).
LANES = 32


def model_value(config: Config, key: str):
    """The approximate model's value of a swept key: where the sweep is 'exact'.

    For ``plant.X`` it is ``model.X`` (0 for a plant-only parameter, which the model form
    lacks); for any other key it is the config's own value.
    """
    section, name = key.split(".")
    if section == "plant":
        return float(config.model[name]) if name in config.model else 0.0
    value = config.get(key)
    return float(value[0]) if isinstance(value, list) else float(value)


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

    A sweep compiles it for one device's share of a chunk and runs that one binary on every
    device (:func:`evaluate_points`).
    """
    global _BATCHED
    if _BATCHED is None:
        _BATCHED = _batched_fn()
    return _BATCHED


_GATHER: dict = {}


def _gather(mesh, outs: list, batch: int) -> dict:
    """Summaries of a whole chunk (host arrays of shape (batch,)) on every process, from
    each local device's share ``outs`` (in mesh order) under ``jax.distributed``.

    One small program all-gathers them over ``mesh``: data movement only, no arithmetic.
    """
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    if mesh not in _GATHER:
        _GATHER[mesh] = jax.jit(lambda t: t, out_shardings=NamedSharding(mesh, PartitionSpec()))
    split = NamedSharding(mesh, PartitionSpec("points"))
    whole = {
        n: jax.make_array_from_single_device_arrays((batch,), split, [o[n] for o in outs])
        for n in SUMMARY_NAMES
    }
    full = _GATHER[mesh](whole)
    return {n: np.asarray(full[n].addressable_data(0)) for n in SUMMARY_NAMES}


def chunk_points(total: int, batch_size: int, devices: int) -> int:
    """Points per chunk for ``total`` points: ceil(total / cap) chunks of equal size (the last
    one up to a few points smaller), cap being ``batch_size`` plus, where the batch spans at
    least one lane group (``LANES`` × ``devices``), one lane group more. So 4097 points at
    batch 4096 on 2 devices run as one chunk of 4160 lanes, not two of 4096."""
    lanes = LANES * devices
    cap = batch_size + (lanes if batch_size >= lanes else 0)
    chunks = math.ceil(total / cap)
    return max(1, math.ceil(total / chunks))


def split_shared(values: Mapping[str, np.ndarray]) -> tuple[dict, dict]:
    """(varying, shared): the keys whose values differ somewhere (bit for bit) over the
    points, and the others with their one value. Shared keys become unbatched leaves, so
    what depends only on them is computed once per chunk (and the program is the kernel's)."""
    varying, shared = {}, {}
    for key, vals in values.items():
        vals = np.asarray(vals).reshape(-1)
        if vals.size and np.repeat(vals[:1], vals.size).tobytes() == vals.tobytes():
            shared[key] = vals[0]
        else:
            varying[key] = vals
    return varying, shared


def batch_params(base, values: Mapping[str, np.ndarray], size: int):
    """(params, axes): the swept keys set point by point from ``values`` (key → array of
    shape (size,)), with a leading batch axis; every other leaf stays shared by all points.

    ``axes`` is the matching vmap ``in_axes`` tree (0 or None). Shared leaves keep what
    depends only on them unbatched: in a plant sweep the nominal trajectory is computed once
    per chunk, not once per point.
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
) -> tuple[dict, dict]:
    """Summaries at arbitrary points (key → values of shape (P,)), vmapped in chunks.

    Each chunk's batch axis is sharded over ``devices`` devices per process (default: all);
    under ``jax.distributed`` over those of every process (a global mesh), in lockstep.
    ``store`` (a :class:`fpijax.io._resume.ChunkStore`) persists each chunk as it finishes and
    supplies the ones an interrupted run finished; under ``jax.distributed`` only process 0's
    store is used (the others may pass None) and only process 0's summaries include resumed
    chunks (the others hold NaN or 0 there). ``prepared`` is ``from_config(config)`` where the
    caller has it. Returns (summaries of shape (P,), timings).
    This is the engine under sweeps and global sensitivity analysis.
    """
    started = time.perf_counter()
    request_cpu_devices(devices)
    enable_x64()
    import jax
    import jax.numpy as jnp

    from fpijax._params import from_config, replace_dotted
    from fpijax.batch import _distributed as distributed
    from fpijax.batch._cache import cache_state

    base, static = prepared if prepared is not None else from_config(config)
    mesh = points_mesh(devices)
    me, processes = distributed.process_id(), distributed.process_count()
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
        varying = {key: np.full(total, _base_value(config, key))}
    chunk = chunk_points(total, batch_size, mesh.size)

    def layout():
        if store is None:
            return {"chunk": chunk, "done": []}
        size, done = store.begin(total, chunk, SUMMARY_NAMES)
        return {"chunk": size, "done": [list(r) for r in done]}

    # Process 0 decides which chunks are finished; all processes then skip the same ones.
    plan = distributed.share("chunks", layout) if processes > 1 else layout()
    chunk = int(plan["chunk"])
    done = {tuple(r) for r in plan["done"]}
    # Each device's share is padded to a multiple of LANES, so that every layout (devices,
    # batch size, processes, resume history) runs one code path: XLA's CPU code for a share
    # of 1 point, or a remainder loop, rounds differently from its vector loop (measured:
    # 5e-16 relative with one point per device), and a point must not depend on its layout.
    batch = mesh.size * LANES * math.ceil(chunk / (mesh.size * LANES))
    ranges = [(lo, min(lo + chunk, total)) for lo in range(0, total, chunk)]
    pending = [r for r in ranges if r not in done]
    share = batch // mesh.size
    # This process's devices, with their places in the mesh (the order of the shares).
    here = jax.process_index()
    local = [(k, d) for k, d in enumerate(mesh.devices.flat) if d.process_index == here]

    # The shared leaves go to each device once; a chunk moves only the batched ones.
    on_device: dict = {}
    axes = batch_params(base, {key: v[:1] for key, v in varying.items()}, 1)[1]

    def device_params(lo, hi, k, device):
        """(params, axes) of the k-th device's share of the chunk [lo, hi), on ``device``."""
        if device not in on_device:
            tree = jax.tree.map(jnp.asarray, base)
            if any(x.devices() != {device} for x in jax.tree.leaves(tree)):
                tree = jax.device_put(tree, device)  # from_config's leaves are on the first
            on_device[device] = tree
        params = on_device[device]  # unbatched: replace_dotted shapes from its leaves
        # Pad by repeating the chunk's last point.
        idx = np.arange(lo + k * share, lo + (k + 1) * share).clip(max=hi - 1)
        for key, v in varying.items():
            params = replace_dotted(params, key, jax.device_put(v[idx], device), batched=True)
        return params, axes

    t0 = time.perf_counter()
    programs, cache_hits, reused, first = [], 0, False, None
    if pending:
        first = device_params(*pending[0], *local[0])[0]
        programs, cache_hits, reused = _programs(first, static, axes, local)
    compile_seconds = time.perf_counter() - t0

    parts: dict[tuple[int, int], dict | None] = {}
    run_seconds = 0.0
    with Progress(total, label, enabled=progress and me == 0) as bar:
        for lo, hi in ranges:
            if (lo, hi) in done:
                parts[lo, hi] = store.load(lo, hi) if store is not None and me == 0 else None
            else:
                shares = [first if (lo, hi, k) == (*pending[0], local[0][0])
                          else device_params(lo, hi, k, d)[0] for k, d in local]
                t1 = time.perf_counter()
                # All shares are dispatched before any is awaited: the devices run side by side.
                outs = jax.block_until_ready([f(x) for f, x in zip(programs, shares)])
                if mesh.is_multi_process:
                    res = _gather(mesh, outs, batch)
                else:
                    res = {n: np.concatenate([np.asarray(o[n]) for o in outs])
                           for n in SUMMARY_NAMES}
                run_seconds += time.perf_counter() - t1
                parts[lo, hi] = {n: res[n][: hi - lo] for n in SUMMARY_NAMES}
                if store is not None and me == 0:
                    store.save(lo, hi, parts[lo, hi])
            bar.update(hi - lo)
    summaries = _merge(parts, ranges)
    mine = {
        "process_id": me,
        "chunks": len(pending),
        "compile_seconds": compile_seconds,
        "run_seconds": run_seconds,
        "wall_seconds": time.perf_counter() - started,
        "compile_cache_hit": cache_hits > 0,
    }
    per_process = distributed.gather("timings", mine) if processes > 1 else [mine]
    timings = {
        "compile_seconds": compile_seconds,
        "run_seconds": run_seconds,
        "batch_size": chunk,
        "chunks": len(ranges),
        "runs": total,
        "lanes": batch * len(ranges),
        "batched_keys": sorted(varying),
        "program_reused": reused,
        "devices": mesh.size,
        "resumed_chunks": len(done),
        "process_count": processes,
        "processes": per_process or [mine],
        "compile_cache": {**cache_state(), "hit": cache_hits > 0},
    }
    return summaries, timings


# Programs this process compiled or loaded, by what makes them (see _programs); a few only.
_PROGRAMS: OrderedDict = OrderedDict()
_MAX_PROGRAMS = 8


def _programs(first, static, axes, local) -> tuple[list, int, bool]:
    """(one program per local device, persistent-cache hits, reused in this process): the
    single-device program of a share like ``first`` (on ``local[0]``'s device)."""
    import jax

    from fpijax.batch import _executables as executables
    from fpijax.batch._cache import count_cache_hits
    from fpijax.batch._compile_options import compile_options, describe

    fn = batched_summaries()
    devices = [d for _, d in local]
    options = compile_options(devices[0].platform)
    leaves, tree = jax.tree.flatten(first)
    # A second sweep of the same shapes in this process runs the programs it already has:
    # neither JAX's cache nor fpijax's answers before tracing and lowering (0.3 s or more).
    memo = (
        static, axes, tree, tuple((x.shape, str(x.dtype)) for x in leaves),
        tuple(d.id for d in devices), describe(options),
        json.dumps(executables.build_inputs(), sort_keys=True),
    )
    if memo in _PROGRAMS:
        _PROGRAMS.move_to_end(memo)
        return _PROGRAMS[memo], 0, True

    def compile_on(args):
        return fn.lower(args, static, axes).compile(compiler_options=options or None)

    # One single-device program for a share, its binary on every device: a partitioned
    # (SPMD) program is optimised in another pass order (CSE before the algebraic
    # simplifier), so its arithmetic, and so its rounding, differs from one device's.
    key = executables.entry_key(first, static, axes)
    cached = executables.load(key, first)
    if cached is not None:
        (binary, compiled), cache_hits = cached, 1
    else:
        binary = None
        with count_cache_hits() as hits, executables.instead_of_jax_cache(key):
            compiled = compile_on(first)
        cache_hits = len(hits)
        # Only a fresh binary is stored or copied: one that JAX's cache loaded serialises
        # into a copy that fails to run ("Function wrapped_iota not found"); without it,
        # the other devices compile (from JAX's cache, after the first time).
        if not cache_hits and (key is not None or len(local) > 1):
            binary = executables.serialized(compiled)
        executables.save(key, binary, first)
    programs = executables.on_devices(
        devices, binary, compiled, lambda d: compile_on(jax.device_put(first, d))
    )
    _PROGRAMS[memo] = programs
    while len(_PROGRAMS) > _MAX_PROGRAMS:
        _PROGRAMS.popitem(last=False)
    return programs, cache_hits, False


def _merge(parts: dict, ranges: list) -> dict[str, np.ndarray]:
    """Concatenate the chunks in order; a chunk this process does not hold (resumed, on a
    process other than 0) becomes NaN (floats) or 0."""
    known = next((p for p in parts.values() if p is not None), None)
    out = {}
    for name in SUMMARY_NAMES:
        dtype = known[name].dtype if known is not None else np.dtype(float)
        fill = np.nan if np.issubdtype(dtype, np.floating) else 0
        out[name] = np.concatenate(
            [
                parts[r][name] if parts[r] is not None else np.full(r[1] - r[0], fill, dtype)
                for r in ranges
            ]
        )
    return out


def sweep(
    config: str | Path | Mapping | Config | None = None,
    *,
    batch_size: int = DEFAULT_BATCH,
    progress: bool = False,
    devices: int | None = None,
    store=None,
    **overrides,
) -> SweepResult:
    """Run the config's ``sweep:`` grid and return a :class:`SweepResult`.

    Keyword overrides use ``section__key`` like :func:`fpijax.batch._run`. ``devices`` is the number
    of devices to shard each chunk over (default: all local devices; on CPU one per core).
    ``store`` (:meth:`fpijax.io._resume.ChunkStore.open`) makes the sweep resumable: each chunk
    is written to the result directory as it finishes, and finished ones are not redone.

    Under ``jax.distributed`` (:func:`fpijax.batch._distributed.initialize`, before any JAX work)
    every process calls this with the same arguments; the chunks are sharded over the
    devices of all processes, and process 0 gets the complete result.
    """
    start = time.perf_counter()
    # Argument checks (issue 19): a ConfigError naming the argument, before anything runs.
    checks.config_source(config)
    checks.check_xla_flags()  # XLA would end the process on a flag it rejects
    checks.positive_int(batch_size, "batch_size")
    checks.flag(progress, "progress")
    checks.devices(devices)
    if store is not None and not all(hasattr(store, m) for m in ("begin", "load", "save")):
        raise ConfigError(
            f"store: got {type(store).__name__}; allowed: a fpijax.io._resume.ChunkStore "
            "or None"
        )
    cfg = load_config(config, normalize_overrides(overrides))
    grid = parse_grid(cfg)
    check_resources(cfg, points=grid.size, traces=False)
    flat = grid.flat_values()
    values = {k: np.asarray(v, dtype=float) for k, v in flat.items()}
    # The base config's own floor (model = plant at every unswept key) rides along too.
    base_point = {key: np.asarray([model_value(cfg, key)]) for key in flat}
    summaries, timings, base_floor = evaluate_with_floors(
        cfg, values, batch_size, progress=progress, devices=devices, store=store,
        extra_floor=base_point,
    )
    floor = summary_to_python(base_floor)
    shaped = {k: v.reshape(grid.shape) for k, v in summaries.items()}
    wall = time.perf_counter() - start
    diverged = int(np.sum(shaped["diverged"]))
    manifest = _manifest(cfg, grid, timings, wall, floor, diverged)
    return SweepResult(cfg, grid.axes, shaped, floor, manifest)


def floor_values(config: Config, values: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The floor point of every point (SPEC §8): each plant parameter at that point's model
    value (plant-only ones at 0); every other key as the point has it."""
    size = len(next(iter(values.values()))) if values else 1
    out = {k: np.asarray(v, dtype=float) for k, v in values.items()}
    for name in config.plant_type.params:
        model_key = f"model.{name}"
        if model_key in values:
            out[f"plant.{name}"] = np.asarray(values[model_key], dtype=float)
        else:
            out[f"plant.{name}"] = np.full(size, model_value(config, f"plant.{name}"))
    return out


def evaluate_with_floors(
    config: Config,
    values: Mapping[str, np.ndarray],
    batch_size: int = DEFAULT_BATCH,
    extra_floor: Mapping[str, np.ndarray] | None = None,
    *,
    doctor: bool = True,
    **kwargs,
):
    """Summaries at the points, with the ratios of SPEC §8 over each point's own floor.

    The points and their floors run in the same compiled calls, each distinct configuration
    once: a floor identical to a point (or to another floor) is not run again, so a plant
    sweep adds one floor, and a point at the model's values is its own floor. ``extra_floor``
    (one point, unswept keys at their config values) adds one more floor, returned as the
    third value (a dict of scalars), or None. Returns (summaries with RESULT_NAMES of shape
    (P,), timings, extra floor).

    With ``doctor`` the plant declaration is checked first (:mod:`fpijax._doctor`, at the
    point farthest from the model); a point whose exact plant cannot start is marked
    ``start_failed``, never a refusal.
    """
    # The doctor's probe starts JAX: ask for the devices first, or the sweep gets one.
    request_cpu_devices(kwargs.get("devices"))
    # Before the doctor's from_config: a process's first sweep probed in float32 (and so
    # compiled the probe again in its second).
    enable_x64()
    if config.model_type is not config.plant_type:  # a model form: its floor is another program
        from fpijax.batch._form_floor import evaluate_with_form_floors

        return evaluate_with_form_floors(
            config, values, batch_size, extra_floor, doctor=doctor, evaluate_points=evaluate_points,
            check_plant=_check_plant, floor_values=floor_values, start_failed=_start_failed,
            **kwargs,
        )
    size = len(next(iter(values.values()))) if values else 1
    floors = floor_values(config, values)
    if extra_floor is not None:
        extra = floor_values(config, {k: np.asarray(v, float) for k, v in extra_floor.items()})
        floors = {k: np.append(floors[k], extra[k]) for k in floors}
    keys = sorted(floors)  # every plant parameter, and the swept keys
    points = {k: values[k] if k in values else np.full(size, _base_value(config, k)) for k in keys}
    from fpijax._params import from_config

    prepared = from_config(config)
    if doctor:
        _check_plant(prepared, values, points, floors, size)
    # One row per configuration, points first: a row's index in ``order`` is where it runs.
    rows = np.concatenate([
        np.stack([np.asarray(points[k], float) for k in keys], axis=1),
        np.stack([np.asarray(floors[k], float) for k in keys], axis=1),
    ])
    run, where = distinct_rows(rows)
    batch = {k: run[:, i] for i, k in enumerate(keys)}
    summaries, timings = evaluate_points(config, batch, batch_size, prepared=prepared, **kwargs)
    out = {k: v[where[:size]] for k, v in summaries.items()}
    floor_of = where[size:]
    add_floor_ratios(out, summaries, floor_of[:size])
    out["start_failed"] = _start_failed(prepared, points, out)
    extra_summary = None
    if extra_floor is not None:
        j = floor_of[size]
        extra_summary = {k: v[j] for k, v in summaries.items()}
    return out, timings, extra_summary


def _check_plant(prepared, values, points, floors, size: int) -> None:
    """The plant doctor at one point: the one farthest from its model (relative distance
    summed over the plant parameters), where an exact plant's order change shows most.
    ``prepared`` is ``from_config(config)``."""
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


def _start_failed(prepared, points, out) -> np.ndarray:
    """Per point, whether its exact plant cannot start (initial state or first force not
    finite). Such a point diverges in its first cycle, so only the points that diverged at
    t = 0 are examined (one vmapped call); the normal path computes nothing."""
    failed = np.zeros(np.shape(out["diverged"]), bool)
    idx = np.flatnonzero(np.asarray(out["diverged"]) & (np.asarray(out["t_diverged"]) == 0.0))
    if idx.size:
        from fpijax._doctor import start_ok

        base, static = prepared
        params, axes = batch_params(base, {k: np.asarray(v)[idx] for k, v in points.items()},
                                    idx.size)
        failed[idx] = ~start_ok(params, static, axes)
    return failed


def _base_value(config: Config, key: str) -> float:
    value = config.get(key)
    return float(value[0]) if isinstance(value, list) else float(value)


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
        "resumed_chunks": timings["resumed_chunks"],
        "compile_cache": timings["compile_cache"],
        "process_count": timings["process_count"],
        # compile/run/wall seconds and the chunks each process computed (its share of them)
        "processes": timings["processes"],
    }
