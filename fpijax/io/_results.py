"""Writing and reading result directories. Every file is written atomically.

A file is first written to a temporary name in the same directory, flushed to disk, then
renamed over its final name (``os.replace`` is atomic on POSIX), so an interrupted run never
leaves a half-written file under a final name.
"""

from __future__ import annotations

import io
import math
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fpijax._jsonio import json_ready
from fpijax._names import RESULT_NAMES
from fpijax.io._config import Config


class ResultsError(RuntimeError):
    """A result directory that cannot be written or read as asked."""


@contextmanager
def atomic_open(path: Path, mode: str = "wb") -> Iterator[Any]:
    """Open a temporary sibling of ``path`` for writing; rename it over ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: Path, data: bytes) -> None:
    with atomic_open(path, "wb") as f:
        f.write(data)


def write_text(path: Path, text: str) -> None:
    write_bytes(path, text.encode())


def write_json(path: Path, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_bytes(path, buffer.getvalue())


def write_yaml(path: Path, obj: Any) -> None:
    write_text(path, yaml.safe_dump(obj, sort_keys=False))


def write_figure(path: Path, fig) -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, format=path.suffix.lstrip("."), dpi=120)
    write_bytes(path, buffer.getvalue())


# ---------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------


@dataclass
class RunResult:
    """One run. ``summary`` holds SPEC §4's summary names (plus ``cycles`` and
    ``wall_seconds``); ``traces`` maps trace names to NumPy arrays of shape (cycles,)."""

    config: Config
    summary: dict[str, Any]
    traces: dict[str, np.ndarray] = field(repr=False)

    def plot(self, which: str | None = None):
        """Paper-style figures: a dict name → Figure, or one Figure if ``which`` is given."""
        from fpijax import plots

        return plots.run_figures(self, only=which)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write summary.json, traces.npz, config.yaml and the PNG figures to ``out``."""
        return save_run(self, Path(out), force=force)


def summary_to_python(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Device scalars → JSON-ready Python values (t_diverged is None unless diverged)."""
    out: dict[str, Any] = {}
    for key in (k for k in RESULT_NAMES if k in summary):
        value = np.asarray(summary[key])
        if key in ("diverged", "floor_diverged"):
            out[key] = bool(value)
        elif key == "overflow":
            out[key] = int(value)
        else:
            v = float(value)
            out[key] = None if (key == "t_diverged" and math.isnan(v)) else v
    return out



def save_run(result, out: Path, force: bool = False) -> Path:
    """Write a :class:`~fpijax._run.RunResult` to ``out``.

    Refuses a directory that holds a sweep result (``manifest.json``) unless ``force``.
    """
    out = Path(out)
    if (out / "manifest.json").exists() and not force:
        raise ResultsError(
            f"{out} holds a sweep result; choose another --out or pass --force to overwrite"
        )
    from fpijax import plots

    write_json(out / "summary.json", json_ready(result.summary))
    write_npz(out / "traces.npz", result.traces)
    write_yaml(out / "config.yaml", result.config.to_dict())
    for name, fig in plots.run_figures(result).items():
        write_figure(out / f"{name}.png", fig)
        plots.close(fig)
    return out


def load(path: str | Path):
    """Read a run directory (summary.json + traces.npz) or a sweep directory back."""
    from fpijax.io._config import load_config

    path = Path(path)
    if (path / "manifest.json").exists():
        return SweepResult.load(path)
    if not (path / "summary.json").exists():
        raise ResultsError(f"{path}: no summary.json or manifest.json; not a result directory")
    summary = json.loads((path / "summary.json").read_text())
    with np.load(path / "traces.npz") as data:
        traces = {k: data[k] for k in data.files}
    config = load_config(path / "config.yaml")
    return RunResult(config, summary, traces)


# ---------------------------------------------------------------------------------------
# Sweeps
# ---------------------------------------------------------------------------------------

SWEEP_FILES = ("summary.npz", "summary.csv", "manifest.json")


def prepare_directory(out: Path, force: bool, keep: tuple[str, ...] = ()) -> None:
    """Refuse a non-empty result directory unless ``force``; with it, remove the files a
    previous sweep or run wrote there (and nothing else), except the names in ``keep``.

    A sweep's ``chunks/`` folder (:mod:`fpijax.batch._resume`) counts as such a file.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ResultsError(f"{out} exists and is not a directory")
    if out.exists() and any(out.iterdir()):
        if not force:
            raise ResultsError(
                f"{out} already holds results; pass --force to overwrite, or choose --out"
            )
        import shutil

        for p in out.iterdir():
            if p.name in keep:
                continue
            if p.name in (*SWEEP_FILES, "summary.json", "traces.npz", "config.yaml") or (
                p.suffix == ".png"
            ):
                p.unlink()
            elif p.name in ("points", "chunks") and p.is_dir():
                shutil.rmtree(p)


def _csv(result) -> str:
    axes = result.axes
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    cols = [a.name for a in axes] + list(result.summary)
    lines = [",".join(cols)]
    flat_axes = [m.ravel() for m in mesh]
    flat = [np.asarray(result.summary[k]).ravel() for k in result.summary]
    for i in range(flat_axes[0].size if flat_axes else 0):
        row = [repr(float(a[i])) for a in flat_axes]
        for v in flat:
            x = v[i]
            if v.dtype == bool:
                row.append("true" if x else "false")
            elif np.issubdtype(v.dtype, np.integer):
                row.append(str(int(x)))
            else:
                row.append("" if np.isnan(x) else repr(float(x)))
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


@dataclass
class SweepResult:
    """A finished sweep. ``summary[name]`` is an array shaped like the grid (``shape``), with
    axes in ``axes`` order; ``floor`` holds the exact-model (plant = model) summaries."""

    config: Config
    axes: tuple  # of fpijax.batch._grid.Axis, in grid order
    summary: dict[str, np.ndarray] = field(repr=False)
    floor: dict[str, Any] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.values.size for a in self.axes)

    @property
    def coords(self) -> dict[str, np.ndarray]:
        return {a.name: a.values for a in self.axes}

    def _axis_index(self, name: str) -> int:
        name = name.replace("__", ".")
        names = [a.name for a in self.axes]
        if name in names:
            return names.index(name)
        short = [i for i, a in enumerate(self.axes) if a.name.split(".")[-1] == name]
        if len(short) == 1:
            return short[0]
        raise KeyError(f"no axis {name!r}; axes are {', '.join(names)}")

    def sel(self, selection: Mapping[str, float] | None = None, **coords):
        """Pick the grid points nearest to the given coordinates.

        ``result.sel(m2=1.2)``, ``result.sel(plant__m2=1.2)`` or ``result.sel({"plant.m2": 1.2})``.
        Returns a SweepResult over the remaining axes, or a dict of scalars when none remain.
        """
        wanted = {**(selection or {}), **coords}
        index: list[Any] = [slice(None)] * len(self.axes)
        for name, value in wanted.items():
            i = self._axis_index(name)
            index[i] = int(np.argmin(np.abs(self.axes[i].values - value)))
        keep = [a for a, ix in zip(self.axes, index) if isinstance(ix, slice)]
        picked = {k: v[tuple(index)] for k, v in self.summary.items()}
        if not keep:
            return {k: v.item() for k, v in picked.items()}
        return SweepResult(self.config, tuple(keep), picked, self.floor, self.manifest)

    def plot(self, name: str | None = None, ax=None):
        """The map of one summary (1-D curve or 2-D heatmap), or the default maps' figure."""
        from fpijax import plots

        return plots.plot_sweep(self, name=name, ax=ax)

    def to_xarray(self):
        """An ``xarray.Dataset`` (needs the ``xarray`` extra); ``.to_netcdf()`` exports it."""
        try:
            import xarray as xr
        except ImportError:
            raise ImportError('to_xarray needs xarray: pip install "fpijax[xarray]"') from None
        dims = [a.name for a in self.axes]
        data = {k: (dims, v) for k, v in self.summary.items()}
        coords = {a.name: a.values for a in self.axes}
        attrs = {
            "config": repr(self.config.to_dict()),
            "floor_sigma_d_max": self.floor.get("sigma_d_max", np.nan),
            "tied_keys": repr({a.name: list(a.keys) for a in self.axes}),
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def save(self, out: str | Path, force: bool = False) -> Path:
        return save_sweep(self, Path(out), force=force)

    @classmethod
    def load(cls, path: str | Path) -> SweepResult:
        return load_sweep(Path(path))


def save_sweep(result, out: Path, force: bool = False, keep: tuple[str, ...] = ()) -> Path:
    """Write summary.npz, summary.csv, manifest.json and the map PNGs, each atomically.

    manifest.json is written last: a directory without it is not a finished sweep. ``keep``
    names entries that ``force`` leaves in place (the resumable sweep keeps ``chunks/`` until
    the merged result is written, then removes it).
    """
    from fpijax import plots

    prepare_directory(out, force, keep)
    arrays = dict(result.summary)
    for axis in result.axes:
        arrays[axis.name] = axis.values
    write_text(out / "summary.csv", _csv(result))
    for name, fig in plots.sweep_figures(result).items():
        write_figure(out / f"{name}.png", fig)
        plots.close(fig)
    write_npz(out / "summary.npz", arrays)
    manifest = dict(result.manifest)
    manifest["floor"] = result.floor
    write_json(out / "manifest.json", json_ready(manifest))
    return out


def load_sweep(path: Path):
    from fpijax.batch._grid import Axis
    from fpijax.io._config import load_config

    manifest = json.loads((path / "manifest.json").read_text())
    with np.load(path / "summary.npz") as data:
        arrays = {k: data[k] for k in data.files}
    axes = tuple(
        Axis(
            a["name"],
            tuple(a["keys"]),
            np.asarray(a["values"], dtype=float),
            {k: np.asarray(v, dtype=float) for k, v in a["key_values"].items()},
        )
        for a in manifest["axes"]
    )
    summary = {k: arrays[k] for k in manifest["summary_names"]}
    floor = {
        k: (np.nan if v is None and k != "t_diverged" else v) for k, v in manifest["floor"].items()
    }
    return SweepResult(load_config(manifest["config"]), axes, summary, floor, manifest)
