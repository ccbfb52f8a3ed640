"""What a run, sweep or analysis will cost before it computes: its time from measured
throughput, its memory and disk (from :mod:`fpijax.config._resources`), and the refusal of
work estimated to take longer than the caller allows. No JAX import.

The time of batched work is not points × cycles / rate. A chunk's points are padded to
:data:`LANES` per device (every layout runs one code path, fpijax/batch/_evaluate.py), and
each control cycle of a chunk costs :data:`CYCLE_SECONDS` whatever its lanes (the scan's
per-iteration work, kernel launches, the cycle's scalar parts). So a small batch runs
lane-starved: on a 2-core AVX2 EPYC, 2 points cost what 64 do, about 1e-4 s a cycle, a
hundred times the 9e6 lane-cycles/s of a full batch per point. The model is

    seconds = chunks × cycles × (CYCLE_SECONDS + lanes per chunk / lane rate)

with the lane rate of the plant's full batches (:data:`SWEEP_CYCLES_PER_SECOND`).
"""

from __future__ import annotations

import math
import os
from typing import Any

from fpijax._errors import DurationError
from fpijax.config._config import Config
from fpijax.config._resources import estimate_disk, estimate_memory

# Cycles per second measured on a 2-core machine (see docs/notes/perf.md); a plant not
# listed gets the slowest. The sweep rates are lane-cycles per second of full batches.
SWEEP_CYCLES_PER_SECOND = {"two_mass": 9e6, "duffing": 1.5e7, "arm2": 9e5, "bergman": 1e7}
RUN_CYCLES_PER_SECOND = {"two_mass": 3e4, "duffing": 6e4, "arm2": 1.3e4, "bergman": 3e4}
#: seconds compiling took, from a warm compile cache to a cold one
COMPILE_SECONDS = (2, 10)
# The sweep rates above were measured with this many devices.
_MEASURED_DEVICES = 2
#: the lanes a device's share of a chunk is padded to (fpijax.batch._evaluate.LANES; a
#: test holds them equal)
LANES = 32
#: seconds one control cycle of one chunk costs whatever its lanes. Measured for two_mass on
#: a 2-core AVX2 EPYC (2 devices, 64 lanes): 2 points x 1e6 cycles ran 102.6 s on a quiet
#: machine and 208 s on a loaded one; 1e4 cycles of 1, 2, 8 and 64 points 0.8 to 1.6 s
#: each, of 512 points 3.5 s (loaded): about 1e-4 s a cycle below a lane group
CYCLE_SECONDS = 1.0e-4
#: points per compiled call of a sweep (fpijax.batch._sweep.DEFAULT_BATCH)
DEFAULT_BATCH = 8192


def rates(
    config: Config, devices: int | None = None, processes: int = 1
) -> tuple[float, float, bool]:
    """Throughput of ``config``'s plant, in cycles per second.

    **Arguments:**

    - `config`: the validated config.
    - `devices`: devices a sweep shards over (default: one per CPU core).
    - `processes`: processes of a multi-process sweep.

    **Returns:**

    (sweep rate, run rate, whether the plant was measured). The sweep's scales with the
    devices (measured with 2) and the processes; an unmeasured plant gets the slowest rates.
    """
    name = config.plant_type.name
    measured = name in SWEEP_CYCLES_PER_SECOND
    sweep = SWEEP_CYCLES_PER_SECOND.get(name, min(SWEEP_CYCLES_PER_SECOND.values()))
    run = RUN_CYCLES_PER_SECOND.get(name, min(RUN_CYCLES_PER_SECOND.values()))
    devices = devices or os.cpu_count() or _MEASURED_DEVICES
    return sweep * max(devices, 1) / _MEASURED_DEVICES * max(processes, 1), run, measured


def chunk_lanes(points: int, devices: int, batch_size: int = DEFAULT_BATCH) -> tuple[int, int]:
    """(chunks, lanes per chunk) of ``points`` batched over ``devices`` devices, as
    fpijax.batch._evaluate lays them out: equal chunks of at most ``batch_size`` points (one
    lane group more where the batch spans one), each padded to :data:`LANES` per device."""
    points, devices = max(int(points), 1), max(int(devices), 1)
    group = LANES * devices
    cap = batch_size + (group if batch_size >= group else 0)
    chunks = math.ceil(points / cap)
    chunk = math.ceil(points / chunks)
    return chunks, group * math.ceil(chunk / group)


def batched_seconds(points: int, cycles: int, rate: float, devices: int,
                    batch_size: int = DEFAULT_BATCH) -> float:
    """Seconds of ``points`` closed loops of ``cycles`` cycles in vmapped chunks.

    **Arguments:**

    - `points`: the closed loops (grid points and floor runs).
    - `cycles`: control cycles each.
    - `rate`: lane-cycles per second of full batches on all the devices (:func:`rates`).
    - `devices`: the devices a chunk is split over (all processes').
    - `batch_size`: points per compiled call.

    **Returns:**

    chunks × cycles × (:data:`CYCLE_SECONDS` + lanes per chunk / rate), compilation not
    included (the module docstring says why a small batch costs what a lane group does).
    """
    chunks, lanes = chunk_lanes(points, devices, batch_size)
    return chunks * cycles * (CYCLE_SECONDS + lanes / rate)


def _devices(devices: int | None, processes: int) -> int:
    return max(devices or os.cpu_count() or _MEASURED_DEVICES, 1) * max(processes, 1)


def estimate_cost(
    config: Config, grid: Any = None, devices: int | None = None, processes: int = 1,
    batch_size: int | None = None,
) -> dict:
    """What ``run`` and ``sweep`` of ``config`` will take, estimated without computing.

    **Arguments:**

    - `config`: the validated config.
    - `grid`: its parsed sweep grid (anything with ``size`` and ``axes``, each axis with its
      ``keys``), or None for a run alone. The caller parses it: the grid is batch's, a layer
      above this one.
    - `devices`, `processes`: as for :func:`rates`.
    - `batch_size`: a sweep's points per compiled call (default :data:`DEFAULT_BATCH`).

    **Returns:**

    A dict: ``cycles``, ``measured``, ``sweep_rate`` (lane-cycles/s of full batches) and
    ``run_rate`` (cycles/s of the traced run), ``run_seconds`` (the run and its floor, as
    2 batched points, and the traced run; compilation not included),
    ``run_memory_bytes`` and ``run_disk_bytes``; with a grid also ``points`` (grid points and
    floor runs), ``grid_points``, ``sweep_seconds``, ``sweep_memory_bytes`` and
    ``sweep_disk_bytes``. Seconds are from :func:`batched_seconds`, bytes from
    :func:`fpijax.config.estimate_memory` and :func:`fpijax.config.estimate_disk`.
    """
    sweep_rate, run_rate, measured = rates(config, devices, processes)
    count = _devices(devices, processes)
    cycles = config.n_cycles
    out = {
        "cycles": cycles,
        "measured": measured,
        "sweep_rate": sweep_rate,
        "run_rate": run_rate,
        # fpijax.run: the summaries of the run and its floor from the sweep's batched
        # program (2 points: lane-starved), then the traced program alone.
        "run_seconds": batched_seconds(2, cycles, sweep_rate, count) + cycles / run_rate,
        "run_memory_bytes": estimate_memory(config, 2, traces=True),
        "run_disk_bytes": estimate_disk(config, 1, traces=True),
    }
    if grid is not None:
        plant_only = all(k.startswith("plant.") for a in grid.axes for k in a.keys)
        floors = 1 if plant_only else grid.size  # at most one floor run per grid point
        points = grid.size + floors
        out.update(
            {
                "points": points,
                "grid_points": grid.size,
                "sweep_seconds": batched_seconds(points, cycles, sweep_rate, count,
                                                 batch_size or DEFAULT_BATCH),
                "sweep_memory_bytes": estimate_memory(config, points, traces=False),
                "sweep_disk_bytes": estimate_disk(config, points, traces=False),
            }
        )
    return out


def estimate_work(config: Config, *, points: int | tuple = 0, runs: int = 0,
                  tangents: int = 0, devices: int | None = None) -> dict:
    """What an analysis will take: ``points`` closed loops batched (rank, gsa), and ``runs``
    unbatched ones each carrying ``tangents`` forward-mode directions (sensitivity,
    identify), estimated without computing.

    **Arguments:**

    - `config`: the validated config.
    - `points`: closed loops in one vmapped batch (floor runs included), or a tuple of
      such counts, one per batched call.
    - `runs`: closed loops run one at a time.
    - `tangents`: forward-mode directions each of the ``runs`` carries (each costs about
      one more run).
    - `devices`: as for :func:`rates`.

    **Returns:**

    A dict: ``cycles``, ``points``, ``runs``, ``tangents``, ``sweep_rate``, ``run_rate``
    and ``seconds`` (compilation not included).
    """
    sweep_rate, run_rate, measured = rates(config, devices)
    cycles = config.n_cycles
    seconds = runs * (1 + tangents) * cycles / run_rate
    batches = tuple(points) if isinstance(points, (tuple, list)) else (points,)
    for size in batches:
        if size:
            seconds += batched_seconds(size, cycles, sweep_rate, _devices(devices, 1))
    return {"cycles": cycles, "points": sum(batches), "runs": runs, "tangents": tangents,
            "measured": measured, "sweep_rate": sweep_rate, "run_rate": run_rate,
            "seconds": seconds}


def check_duration(cost: dict, max_hours: float, sweep: bool) -> None:
    """Refuse (:class:`~fpijax._errors.DurationError`, a ConfigError) work estimated to take
    longer than ``max_hours``.

    **Arguments:**

    - `cost`: what :func:`estimate_cost` returned (with a grid, for a sweep).
    - `max_hours`: the limit in hours (the CLI's ``--max-hours``).
    - `sweep`: check the sweep's estimate, else the run's.

    **Returns:**

    Nothing; raises naming the work, its estimate, the throughput and a remedy.
    """
    if sweep:
        seconds, rate = cost["sweep_seconds"], cost["sweep_rate"]
        what = f"{cost['points']} points x {cost['cycles']} cycles"
        fix = (
            "fewer grid points, a shorter simulation.t_end, more --devices, or a cluster "
            "(--num-processes)"
        )
    else:
        seconds, rate = cost["run_seconds"], cost["sweep_rate"]
        what = f"2 x {cost['cycles']} cycles (the run and its floor)"
        fix = "a shorter simulation.t_end or a larger simulation.dt"
    check_seconds(seconds, max_hours, what, fix, rate)


def check_seconds(seconds: float, max_hours: float, what: str, fix: str,
                  rate: float | None = None) -> None:
    """Refuse work estimated at ``seconds`` where that is more than ``max_hours``.

    **Arguments:**

    - `seconds`: the estimate (:func:`estimate_cost`, :func:`estimate_work`).
    - `max_hours`: the limit in hours (``--max-hours``).
    - `what`: the work in words ("72 points x 1000000000 cycles").
    - `fix`: what makes it cheaper.
    - `rate`: the lane-cycles per second of full batches the estimate assumed, for the
      message.

    **Returns:**

    Nothing; raises :class:`~fpijax._errors.DurationError` (key ``--max-hours``, with the
    estimate and the limit as attributes).
    """
    if seconds > max_hours * 3600:
        at = f"{rate:.2g} cycles/s of full batches and " if rate else ""
        raise DurationError(
            f"resources: {what} take about {duration_text(seconds)} (estimated from the "
            f"throughput measured on a 2-core machine: {at}{CYCLE_SECONDS:g} s a cycle for "
            f"a batch of up to {LANES} points a device), more than --max-hours {max_hours:g}; "
            f"use {fix}, or pass a larger --max-hours if this machine is faster",
            key="--max-hours", seconds=seconds, max_hours=max_hours,
        )


def duration_text(seconds: float) -> str:
    """Seconds in words: 'under 0.01 s', '6.7 s', '1.85 h', 'forever'."""
    if not math.isfinite(seconds):
        return "forever"
    if seconds < 0.01:
        return "under 0.01 s"
    for unit, size in (("d", 86400), ("h", 3600), ("min", 60)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.2g} s"
