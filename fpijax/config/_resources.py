"""Memory and disk a run or sweep needs, what the machine has (/proc, cgroups, statvfs), and
the refusal before computing when it does not fit. Sizes read in powers of 1024.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path

from fpijax._errors import ConfigError, clip
from fpijax._names import RESULT_NAMES, SIGNAL_TRACES, trace_names
from fpijax.config._config import Config

# --------------------------------------------------------------------------------------
# Resource estimates (no JAX): what a run or sweep will hold in memory and write to disk.
# --------------------------------------------------------------------------------------

_FLOAT_BYTES = 8
# A run's traces live on the device, in the host copy and in the npz buffer while saving.
_TRACE_COPIES = 3
# A sweep's per-point values: chunk outputs, the merged arrays, the floor points, the files.
_POINT_COPIES = 4


def trace_values_per_cycle(config: Config) -> int:
    """Float64 values one run traces per cycle: one per trace name, m for the m-vector
    signals (error, force, r_*, sigma_*, phi) of a plant with m > 1."""
    plant = config.plant_type
    return sum(plant.inputs if n in SIGNAL_TRACES else 1 for n in trace_names(plant))


def trace_bytes(config: Config) -> int:
    """Bytes of one run's traces: cycles × values per cycle × 8."""
    return config.n_cycles * trace_values_per_cycle(config) * _FLOAT_BYTES


def _axes_keys(config: Config) -> int:
    sweep = config.sweep or {}
    keys = 0
    for spec in sweep.values():
        keys += len(spec["keys"]) if isinstance(spec, Mapping) and isinstance(
            spec.get("keys"), list) else 1
    return keys


def estimate_memory(config: Config, points: int = 1, traces: bool = True) -> int:
    """Peak bytes of memory that ``points`` closed loops of ``config`` need, traced or not.

    Traces: per traced point, cycles × :func:`trace_values_per_cycle` × 8 bytes, held three
    times (device buffers, host copy, the npz buffer while saving). Summaries: per point,
    the result names and the swept keys' values, 8 bytes each, held four times. The
    compiled program and the batch working set are not counted (tens of MB).
    """
    points = max(int(points), 0)
    per_point = (len(RESULT_NAMES) + _axes_keys(config)) * _FLOAT_BYTES * _POINT_COPIES
    total = points * per_point
    if traces:
        total += points * trace_bytes(config) * _TRACE_COPIES
    return total


def estimate_disk(config: Config, points: int = 1, traces: bool = True) -> int:
    """Bytes that the results of ``points`` closed loops write: traces.npz per traced
    point; per point the summary values in summary.npz, summary.csv (~25 characters a
    value) and the resumable chunk store."""
    points = max(int(points), 0)
    values = len(RESULT_NAMES) + _axes_keys(config)
    total = points * values * (_FLOAT_BYTES * 2 + 25)
    if traces:
        total += points * trace_bytes(config)
    return total


def available_memory() -> int | None:
    """Bytes of memory available to this process now: MemAvailable, capped by a cgroup
    limit (containers, SLURM jobs); None where neither is known."""
    found = []
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    for limit, used in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
         "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        try:
            cap = Path(limit).read_text().strip()
            if cap != "max" and int(cap) < 1 << 60:
                found.append(int(cap) - int(Path(used).read_text().strip()))
        except (OSError, ValueError):
            pass
    if not found:
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            return None
    return max(min(found), 0)


def available_disk(path: str | Path) -> int | None:
    """Free bytes on the file system that holds ``path`` (or its nearest existing parent)."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def size_text(n: float) -> str:
    """Bytes in words: '512 B', '3.2 GiB', '1.1e+04 TiB'."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB" if n < 1e4 else f"{n:.2g} TiB"


def check_resources(
    config: Config,
    points: int = 1,
    traces: bool = True,
    out: str | Path | None = None,
    memory: int | None = None,
    disk: int | None = None,
    hint: str = "",
) -> None:
    """Refuse (ConfigError) what would not fit: :func:`estimate_memory` against ``memory``
    (default :func:`available_memory`), and with ``out`` :func:`estimate_disk` against
    ``disk`` (default the free space where ``out`` goes). Call it before computing.
    ``hint`` adds the command's own remedy (e.g. "pass --no-traces")."""
    memory = available_memory() if memory is None else memory
    need = estimate_memory(config, points, traces)
    n = config.n_cycles
    what = f"{points} point(s) x {n} cycles" + (
        f" x {trace_values_per_cycle(config)} traced values x 8 bytes"
        f" (x{_TRACE_COPIES}: device, host and file buffer)"
        if traces
        else ""
    )
    shorter = "a shorter simulation.t_end or a larger simulation.dt" + (
        ", or no traces (a sweep keeps summaries only)" if traces else ""
    ) + (", or fewer grid points" if points > 1 else "")
    if memory is not None and need > memory:
        raise ConfigError(
            f"resources: {what} need about {size_text(need)} of memory, but "
            f"{size_text(memory)} are available; use {hint or shorter}, or a machine with "
            "more memory"
        )
    if out is not None:
        disk = available_disk(out) if disk is None else disk
        writes = estimate_disk(config, points, traces)
        if disk is not None and writes > disk:
            raise ConfigError(
                f"resources: {points} point(s) x {n} cycles write about {size_text(writes)} "
                f"to {clip(str(out), 200)}, but {size_text(disk)} are free there; use "
                f"{hint or shorter}, or an --out with more free space"
            )
