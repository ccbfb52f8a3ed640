"""What a run or sweep will cost before it computes: its time from measured throughput, its
memory and disk (from :mod:`fpijax.config._resources`), and the refusal of work estimated to
take longer than the caller allows. No JAX import.
"""

from __future__ import annotations

import math
import os
from typing import Any

from fpijax._errors import ConfigError
from fpijax.config._config import Config
from fpijax.config._resources import estimate_disk, estimate_memory

# Cycles per second measured on a 2-core machine (see docs/notes/perf.md); a plant not
# listed gets the slowest.
SWEEP_CYCLES_PER_SECOND = {"two_mass": 9e6, "duffing": 1.5e7, "arm2": 9e5, "bergman": 1e7}
RUN_CYCLES_PER_SECOND = {"two_mass": 3e4, "duffing": 6e4, "arm2": 1.3e4, "bergman": 3e4}
#: seconds compiling took, from a warm compile cache to a cold one
COMPILE_SECONDS = (2, 10)
# The sweep rates above were measured with this many devices.
_MEASURED_DEVICES = 2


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


def estimate_cost(
    config: Config, grid: Any = None, devices: int | None = None, processes: int = 1
) -> dict:
    """What ``run`` and ``sweep`` of ``config`` will take, estimated without computing.

    **Arguments:**

    - `config`: the validated config.
    - `grid`: its parsed sweep grid (anything with ``size`` and ``axes``, each axis with its
      ``keys``), or None for a run alone. The caller parses it: the grid is batch's, a layer
      above this one.
    - `devices`, `processes`: as for :func:`rates`.

    **Returns:**

    A dict: ``cycles``, ``measured``, ``sweep_rate`` and ``run_rate`` (cycles/s),
    ``run_seconds`` (the run and its floor run; compilation not included),
    ``run_memory_bytes`` and ``run_disk_bytes``; with a grid also ``points`` (grid points and
    floor runs), ``grid_points``, ``sweep_seconds``, ``sweep_memory_bytes`` and
    ``sweep_disk_bytes``. Bytes are from :func:`fpijax.config.estimate_memory` and
    :func:`fpijax.config.estimate_disk`.
    """
    sweep_rate, run_rate, measured = rates(config, devices, processes)
    cycles = config.n_cycles
    out = {
        "cycles": cycles,
        "measured": measured,
        "sweep_rate": sweep_rate,
        "run_rate": run_rate,
        "run_seconds": 2 * cycles / run_rate,  # the run and its floor run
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
                "sweep_seconds": points * cycles / sweep_rate,
                "sweep_memory_bytes": estimate_memory(config, points, traces=False),
                "sweep_disk_bytes": estimate_disk(config, points, traces=False),
            }
        )
    return out


def check_duration(cost: dict, max_hours: float, sweep: bool) -> None:
    """Refuse (ConfigError) work estimated to take longer than ``max_hours``.

    **Arguments:**

    - `cost`: what :func:`estimate_cost` returned (with a grid, for a sweep).
    - `max_hours`: the limit in hours (the CLI's ``--max-hours``).
    - `sweep`: check the sweep's estimate, else the run's.

    **Returns:**

    Nothing; raises ConfigError naming the work, its estimate, the throughput and a remedy.
    """
    if sweep:
        seconds, rate = cost["sweep_seconds"], cost["sweep_rate"]
        what = f"{cost['points']} points x {cost['cycles']} cycles"
        fix = (
            "fewer grid points, a shorter simulation.t_end, more --devices, or a cluster "
            "(--num-processes)"
        )
    else:
        seconds, rate = cost["run_seconds"], cost["run_rate"]
        what = f"2 x {cost['cycles']} cycles (the run and its floor)"
        fix = "a shorter simulation.t_end or a larger simulation.dt"
    if seconds > max_hours * 3600:
        raise ConfigError(
            f"resources: {what} take about {duration_text(seconds)} at the {rate:.2g} cycles/s "
            f"measured on a 2-core machine, more than --max-hours {max_hours:g}; use {fix}, "
            "or pass a larger --max-hours if this machine is faster"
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
