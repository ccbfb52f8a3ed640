"""Result containers (:class:`RunResult`, :class:`SweepResult`) and their directories.

Writing goes through :mod:`fpijax.io._files` (atomic files, the directory lock and the
listing of what fpijax wrote; see there); units and long names come from
:mod:`fpijax.io._units`. ``summary.json``, the sweep's ``manifest.json``, the CSV header and
the xarray Datasets carry them.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._errors import DirectoryWarning as DirectoryWarning
from fpijax._errors import FiguresWarning as FiguresWarning
from fpijax._errors import LinkError as LinkError
from fpijax._errors import ResultsError as ResultsError
from fpijax._errors import clip
from fpijax._jsonio import json_ready
from fpijax._names import RESULT_NAMES
from fpijax.config._config import Config
from fpijax.io._atomic import write_json, write_npz, write_text, write_yaml
from fpijax.io._directories import RUN_FILES, SWEEP_FILES, result_directory
from fpijax.io._figures import write_figures
from fpijax.io._reading import entry_kind, read_file
from fpijax.io._targets import checked_path
from fpijax.io._units import LONG_NAMES as LONG_NAMES
from fpijax.io._units import (
    cf_unit,
    key_long_name,
    key_unit,
    long_name,
    summary_units,
    trace_long_name,
    trace_unit,
    with_unit,
)
from fpijax.io._units import summary_unit as summary_unit

# ---------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------


@dataclass
class RunResult:
    """One run. ``summary`` holds SPEC §4's summary names, the ratios of §8 and
    ``floor_diverged`` (plus ``cycles`` and ``wall_seconds``); ``traces`` maps trace names
    to NumPy arrays of shape (cycles,), or (cycles, m) for a plant with m > 1 inputs."""

    config: Config
    summary: dict[str, Any]
    traces: dict[str, np.ndarray] = field(repr=False)

    def plot(self, which: str | None = None):
        """Paper-style figures: a dict name → Figure, or one Figure if ``which`` is given."""
        from fpijax import plots

        return plots.run_figures(self, only=which)

    def units(self) -> dict[str, str]:
        """Summary name → unit ('' where dimensionless)."""
        plant = self.config.plant_type
        return {k: summary_unit(k, plant) for k in self.summary}

    def table(self) -> str:
        """The summary as an aligned text table with units."""
        return summary_table(self.summary, self.config.plant_type)

    def to_xarray(self):
        """An ``xarray.Dataset`` (needs the ``xarray`` extra): every trace a data variable
        over the dimension ``t`` (the cycle start times), with a ``component`` dimension
        (the plant's output names) for the m-vector signals of a plant with m > 1; every
        summary a 0-d variable. Each carries CF ``units`` and ``long_name`` attributes."""
        xr = _xarray()
        plant = self.config.plant_type
        t = np.asarray(self.traces["t"])
        coords = {
            "t": (
                "t",
                t,
                {"units": cf_unit(plant.unit("t")), "long_name": trace_long_name("t", plant)},
            )
        }
        data = {}
        for name, value in self.traces.items():
            if name == "t":
                continue
            value = np.asarray(value)
            attrs = {
                "units": cf_unit(trace_unit(name, plant)),
                "long_name": trace_long_name(name, plant),
            }
            if value.ndim == 1:
                data[name] = (("t",), value, attrs)
            elif value.ndim == 2:
                if "component" not in coords:
                    labels = (
                        list(plant.outputs)
                        if len(plant.outputs) == value.shape[1]
                        else (list(range(value.shape[1])))
                    )
                    coords["component"] = (
                        "component",
                        labels,
                        {"long_name": "output component (input i drives output i)"},
                    )
                data[name] = (("t", "component"), value, attrs)
            else:
                data[name] = (
                    ("t", *(f"{name}_dim{i}" for i in range(1, value.ndim))),
                    value,
                    attrs,
                )
        for name, value in self.summary.items():
            v = np.nan if value is None else value
            data[name] = (
                (),
                np.asarray(v),
                {"units": cf_unit(summary_unit(name, plant)), "long_name": long_name(name)},
            )
        attrs = {
            "title": f"fpijax run '{self.config.name}'",
            "plant_type": plant.name,
            "config": json.dumps(json_ready(self.config.to_dict()), sort_keys=True),
            "Conventions": "CF-1.8",
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write summary.json, traces.npz, config.yaml and the PNG figures to ``out``."""
        return save_run(self, Path(checked_path(out, "out")), force=force)


def _xarray():
    try:
        import xarray as xr
    except ImportError:
        raise ImportError('to_xarray needs xarray: pip install "fpijax[xarray]"') from None
    return xr


def summary_to_python(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Device scalars → JSON-ready Python values (t_diverged is None unless diverged)."""
    out: dict[str, Any] = {}
    for key in (k for k in RESULT_NAMES if k in summary):
        value = np.asarray(summary[key])
        if key in ("diverged", "floor_diverged", "start_failed"):
            out[key] = bool(value)
        elif key in ("overflow", "overflow_q"):
            out[key] = int(value)
        else:
            v = float(value)
            out[key] = None if (key == "t_diverged" and math.isnan(v)) else v
    return out


def format_value(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:.6e}"
    return str(value)


def summary_table(summary: Mapping[str, Any], plant, indent: str = "  ") -> str:
    """``name  value  unit`` lines, aligned (the unit column is empty where dimensionless)."""
    rows = [(k, format_value(v), summary_unit(k, plant)) for k, v in summary.items()]
    if not rows:
        return ""
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    return "\n".join(f"{indent}{k:<{w0}}  {v:>{w1}}  {u}".rstrip() for k, v, u in rows)


def summary_document(summary: Mapping[str, Any], plant) -> dict[str, Any]:
    """summary.json: the values at the top level, then ``units`` and ``long_names``."""
    names = list(summary)
    return {
        **json_ready(dict(summary)),
        "units": summary_units(names, plant),
        "long_names": {n: long_name(n) for n in names},
    }


METADATA_KEYS = ("units", "long_names")


def save_run(result, out: Path, force: bool = False) -> Path:
    """Write a :class:`RunResult` to ``out``: summary.json (values, units, long names),
    traces.npz, config.yaml, then the figures (a figure that fails is only a warning).

    ``out`` must be empty or missing, unless ``force``; see :func:`prepare_directory`."""
    out = Path(out)
    with result_directory(out, force, command="run", produces=RUN_FILES):
        plant = result.config.plant_type
        write_json(out / "summary.json", summary_document(result.summary, plant))
        write_npz(out / "traces.npz", result.traces)
        write_yaml(out / "config.yaml", result.config.to_dict())
        write_figures(out, partial(_run_figures, result))
    return out


def _run_figures(result):
    from fpijax import plots

    return plots.run_figures(result)


# What load() reads of a result directory, at most (a manifest holds the axes, a few MB).
_MAX_JSON_BYTES = 256 << 20


def load(path: str | Path):
    """Read a run directory (summary.json, traces.npz, config.yaml) or a sweep directory
    (manifest.json, summary.npz) back.

    What is read is checked, never trusted: every file is the directory's own (a link or
    special file where a result file belongs is refused, :class:`LinkError`); a sweep's
    axes must match the shape of every summary, its summary names the arrays of
    summary.npz, and its config is the mapping its manifest holds (a manifest naming a file
    instead is refused: nothing outside the directory is opened). A damaged or forged
    directory is a ResultsError that quotes no file's content.
    """
    path = Path(os.fspath(checked_path(path, "load: path")))
    if not path.is_dir():
        what = "does not exist" if not path.exists() else "is not a directory"
        raise ResultsError(f"{path} {what}; allowed: a run or sweep result directory")
    if _kind(path, "manifest.json") is not None:
        return SweepResult.load(path)
    if _kind(path, "summary.json") is None:
        raise ResultsError(f"{path}: no summary.json or manifest.json; not a result directory")
    summary = _json_object(path, "summary.json")
    for key in METADATA_KEYS:
        summary.pop(key, None)
    for key, value in summary.items():
        if value is not None and not isinstance(value, (bool, int, float)):
            raise ResultsError(
                f"{path}/summary.json: {key[:100]!r} holds a JSON {type(value).__name__}, "
                "not a number; not a summary fpijax wrote"
            )
    traces = _npz(path, "traces.npz")
    lengths = {np.shape(v)[0] if np.ndim(v) else None for v in traces.values()}
    if len(lengths) > 1 or None in lengths or any(np.ndim(v) > 2 for v in traces.values()):
        raise ResultsError(
            f"{path}/traces.npz: its traces have different lengths (or are not 1-D or 2-D "
            "arrays); not traces fpijax wrote"
        )
    cycles = summary.get("cycles")
    if lengths and isinstance(cycles, int) and cycles != next(iter(lengths)):
        raise ResultsError(
            f"{path}: summary.json says {cycles} cycles, traces.npz holds "
            f"{next(iter(lengths))}; they are not of one run"
        )
    return RunResult(_config(path, _yaml_mapping(path, "config.yaml")), summary, traces)


def _kind(path: Path, name: str) -> str | None:
    """ "file" or None (missing) for ``path/name``; LinkError for anything else there."""
    kind = entry_kind(path, name)
    if kind in ("link", "dir"):
        what = "a folder" if kind == "dir" else "a symbolic link or special file"
        raise LinkError(
            f"{path / name} is {what}, where fpijax wrote a file; not reading it (nothing "
            "outside a result directory is read as its result)"
        )
    return kind


def _read(path: Path, name: str) -> bytes:
    _kind(path, name)
    try:
        return read_file(path, name, _MAX_JSON_BYTES if name.endswith(".json") else None)
    except (FileNotFoundError, NotADirectoryError):
        raise ResultsError(f"{path}: {name} is missing; not a complete result directory") from None
    except OSError as exc:
        raise ResultsError(f"{path / name}: unreadable ({exc.strerror or exc})") from None


def _json_object(path: Path, name: str) -> dict:
    try:
        doc = json.loads(_read(path, name).decode("utf-8"))
    except UnicodeDecodeError:
        raise ResultsError(f"{path / name}: not UTF-8 text; not a file fpijax wrote") from None
    except RecursionError:
        raise ResultsError(f"{path / name}: nested too deeply; not a file fpijax wrote") from None
    except ValueError as exc:  # json.JSONDecodeError: its message quotes no content
        raise ResultsError(f"{path / name}: not valid JSON ({str(exc)[:80]})") from None
    if not isinstance(doc, dict):
        raise ResultsError(
            f"{path / name}: holds a JSON {type(doc).__name__}, not an object; not a file "
            "fpijax wrote"
        )
    return doc


def _npz(path: Path, name: str) -> dict[str, np.ndarray]:
    import io

    data = _read(path, name)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except Exception as exc:  # noqa: BLE001 - numpy raises many kinds for a damaged archive
        raise ResultsError(
            f"{path / name}: unreadable ({type(exc).__name__}); not an archive fpijax wrote"
        ) from None


def _yaml_mapping(path: Path, name: str) -> dict:
    from fpijax._errors import YamlError
    from fpijax._yaml import decode, loads

    try:
        raw = loads(decode(_read(path, name)))
    except YamlError as exc:
        raise ResultsError(f"{path / name}: not a config fpijax wrote ({exc})") from None
    if not isinstance(raw, dict):
        raise ResultsError(f"{path / name}: not a mapping of sections; not a config fpijax wrote")
    return raw


def _config(path: Path, raw: Any, where: str = "config.yaml") -> Config:
    """The config of a result directory, from the mapping it holds (never from a path)."""
    from fpijax._errors import ConfigError
    from fpijax.config._load import load_config

    if not isinstance(raw, Mapping):
        raise ResultsError(
            f"{path}/{where}: its config is a JSON {type(raw).__name__}, not the config "
            "mapping fpijax writes there; fpijax never opens a file that a result names"
        )
    try:
        return load_config(_without_fixed_law_keys(raw))
    except ConfigError as exc:
        raise ResultsError(f"{path}/{where}: its config is not valid ({exc})") from None


# Before laws were declarations, every config.yaml held both shipped laws' keys, whichever
# law ran; a law's keys now exist only while it is selected.
_FIXED_LAW_KEYS = {"lam": "rotation", "rfpt_K": "rfpt", "rfpt_B": "rfpt", "rfpt_A": "rfpt"}


def _without_fixed_law_keys(raw: Mapping) -> Mapping:
    """``raw`` without the shipped laws' keys that a result written by an older fpijax holds
    for a law it did not run (they were written for every run, and meant nothing there)."""
    controller = raw.get("controller")
    if not isinstance(controller, Mapping):
        return raw
    law = controller.get("law", "rotation")
    if law not in ("rotation", "rfpt"):  # no older fpijax wrote any other law
        return raw
    kept = {k: v for k, v in controller.items() if _FIXED_LAW_KEYS.get(k, law) == law}
    return {**raw, "controller": kept} if len(kept) != len(controller) else raw


# ---------------------------------------------------------------------------------------
# Sweeps
# ---------------------------------------------------------------------------------------


def _csv(result) -> str:
    axes = result.axes
    plant = result.config.plant_type
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    cols = [with_unit(a.name, key_unit(result.config, a.keys[0])) for a in axes]
    cols += [with_unit(k, summary_unit(k, plant)) for k in result.summary]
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


class SelectedPoint(dict):
    """The summaries of one grid point (a dict name → value), as :meth:`SweepResult.sel`
    returns them; ``selected`` maps each axis to the grid value that was chosen."""

    selected: dict[str, float]

    def __init__(self, values: Mapping[str, Any], selected: Mapping[str, float]):
        super().__init__(values)
        self.selected = dict(selected)

    def __repr__(self) -> str:
        where = ", ".join(f"{k}={v:g}" for k, v in self.selected.items())
        return f"SelectedPoint({where}: {dict.__repr__(self)})"


@dataclass
class SweepResult:
    """A finished sweep. ``summary[name]`` is an array shaped like the grid (``shape``), with
    axes in ``axes`` order; ``floor`` holds the exact-model (plant = model) summaries.
    ``selected`` maps the axes a :meth:`sel` fixed to the grid values it chose."""

    config: Config
    axes: tuple  # of fpijax.batch._grid.Axis, in grid order
    summary: dict[str, np.ndarray] = field(repr=False)
    floor: dict[str, Any] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict, repr=False)
    selected: dict[str, float] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.values.size for a in self.axes)

    @property
    def coords(self) -> dict[str, np.ndarray]:
        return {a.name: a.values for a in self.axes}

    def units(self) -> dict[str, str]:
        """Summary name and axis name → unit ('' where dimensionless)."""
        plant = self.config.plant_type
        out = {a.name: key_unit(self.config, a.keys[0]) for a in self.axes}
        out.update({k: summary_unit(k, plant) for k in self.summary})
        return out

    def _axis_index(self, name: str) -> int:
        name = name.replace("__", ".")
        names = [a.name for a in self.axes]
        if name in names:
            return names.index(name)
        short = [i for i, a in enumerate(self.axes) if a.name.split(".")[-1] == name]
        if len(short) == 1:
            return short[0]
        if len(short) > 1:
            raise KeyError(
                f"axis {name!r} is ambiguous: {', '.join(names[i] for i in short)}; give the "
                "dotted name (sel({'plant.m2': 1.0}) or sel(plant__m2=1.0))"
            )
        raise KeyError(f"no axis {name!r}; axes are {', '.join(names)}")

    def sel(self, selection: Mapping[str, float] | None = None, strict: bool = True, **coords):
        """Pick the grid point nearest to each given coordinate.

        ``result.sel(m2=1.2)``, ``result.sel(plant__m2=1.2)`` or ``result.sel({"plant.m2": 1.2})``.
        Returns a SweepResult over the remaining axes, or a :class:`SelectedPoint` (a dict of
        scalars) when none remain. Either says which grid values were chosen in its
        ``selected`` attribute (axis name → value). A coordinate outside the axis's range
        (beyond half a grid step of its ends) is refused with ValueError, unless
        ``strict=False`` (then the nearest end is taken: what a slice "at the model's
        value" wants); one that is not a finite number always is; an unknown axis is a
        KeyError.
        """
        wanted = {**(selection or {}), **coords}
        index: list[Any] = [slice(None)] * len(self.axes)
        chosen = dict(self.selected)
        for name, value in wanted.items():
            i = self._axis_index(name)
            axis = self.axes[i]
            values = np.asarray(axis.values, dtype=float)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"sel: {axis.name}: got {value!r}; allowed: a number") from None
            if not math.isfinite(v):
                raise ValueError(f"sel: {axis.name}: got {value!r}; allowed: a finite number")
            lo, hi = float(np.min(values)), float(np.max(values))
            step = float(np.min(np.diff(np.sort(values)))) if values.size > 1 else 0.0
            slack = 0.5 * step + 1e-9 * max(abs(lo), abs(hi), 1e-300)
            if strict and (v < lo - slack or v > hi + slack):
                raise ValueError(
                    f"sel: {axis.name} = {v:g} is outside the grid's range {lo:g} … {hi:g}"
                    + (f" ({values.size} values)" if values.size > 1 else " (a single value)")
                )
            if isinstance(index[i], int):
                raise ValueError(f"sel: {axis.name} given twice")
            index[i] = int(np.argmin(np.abs(values - v)))
            chosen[axis.name] = float(values[index[i]])
        keep = [a for a, ix in zip(self.axes, index) if isinstance(ix, slice)]
        picked = {k: v[tuple(index)] for k, v in self.summary.items()}
        if not keep:
            return SelectedPoint({k: v.item() for k, v in picked.items()}, chosen)
        return SweepResult(self.config, tuple(keep), picked, self.floor, self.manifest, chosen)

    def plot(self, name: str | None = None, ax=None):
        """The map of one summary (1-D curve or 2-D heatmap), or the default maps' figure."""
        from fpijax import plots

        return plots.plot_sweep(self, name=name, ax=ax)

    def to_xarray(self):
        """An ``xarray.Dataset`` (needs the ``xarray`` extra); ``.to_netcdf()`` exports it.

        One data variable per summary over the grid's axes (dimension names are the axis
        names), each coordinate and variable with CF ``units`` and ``long_name``
        attributes ('1' where dimensionless); the floor's summaries and ``selected`` are
        Dataset attributes."""
        xr = _xarray()
        plant = self.config.plant_type
        dims = [a.name for a in self.axes]
        data = {
            k: (
                dims,
                v,
                {"units": cf_unit(summary_unit(k, plant)), "long_name": long_name(k)},
            )
            for k, v in self.summary.items()
        }
        coords = {}
        for a in self.axes:
            attrs = {
                "units": cf_unit(key_unit(self.config, a.keys[0])),
                "long_name": key_long_name(self.config, a.keys[0]),
            }
            if len(a.keys) > 1:
                attrs["tied_keys"] = ", ".join(a.keys)
            coords[a.name] = (a.name, a.values, attrs)
        attrs = {
            "title": f"fpijax sweep '{self.config.name}'",
            "plant_type": plant.name,
            "config": json.dumps(json_ready(self.config.to_dict()), sort_keys=True),
            "tied_keys": json.dumps({a.name: list(a.keys) for a in self.axes}),
            "Conventions": "CF-1.8",
        }
        for k, v in self.floor.items():
            if isinstance(v, (bool, int, float)) and not isinstance(v, bool):
                attrs[f"floor_{k}"] = v
            elif isinstance(v, (bool, np.bool_)):
                attrs[f"floor_{k}"] = int(v)
        if self.selected:
            attrs["selected"] = json.dumps(self.selected)
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write summary.npz, summary.csv, the maps and manifest.json to ``out``."""
        return save_sweep(self, Path(checked_path(out, "out")), force=force)

    @classmethod
    def load(cls, path: str | Path) -> SweepResult:
        return load_sweep(Path(path))


def save_sweep(result, out: Path, force: bool = False, keep: tuple[str, ...] = ()) -> Path:
    """Write summary.csv, summary.npz, the map PNGs and manifest.json, each atomically.

    manifest.json is written last: a directory without it is not a finished sweep. A figure
    that fails is only a warning. ``keep`` names entries that ``force`` leaves in place
    (the resumable sweep keeps ``chunks/`` until the merged result is written, then removes
    it). ``out`` must be empty or missing, unless ``force``; see :func:`prepare_directory`.
    """
    out = Path(out)
    with result_directory(out, force, command="sweep", keep=keep, produces=SWEEP_FILES):
        arrays = dict(result.summary)
        for axis in result.axes:
            arrays[axis.name] = axis.values
        write_text(out / "summary.csv", _csv(result))
        write_npz(out / "summary.npz", arrays)
        write_figures(out, partial(_sweep_figures, result))
        manifest = dict(result.manifest)
        manifest["floor"] = result.floor
        plant = result.config.plant_type
        names = list(result.summary)
        manifest["units"] = {
            **{a.name: cf_unit(key_unit(result.config, a.keys[0])) for a in result.axes},
            **summary_units(names, plant),
        }
        manifest["long_names"] = {
            **{a.name: key_long_name(result.config, a.keys[0]) for a in result.axes},
            **{n: long_name(n) for n in names},
        }
        write_json(out / "manifest.json", json_ready(manifest))
    return out


def _sweep_figures(result):
    from fpijax import plots

    return plots.sweep_figures(result)


def load_sweep(path: Path):
    """A :class:`SweepResult` from a sweep directory, checked against itself (see
    :func:`load`)."""
    from fpijax.batch._grid import Axis

    manifest = _json_object(path, "manifest.json")
    where = f"{path}/manifest.json"
    arrays = _npz(path, "summary.npz")
    axes = tuple(_axis(a, i, where, Axis) for i, a in enumerate(_list(manifest, "axes", where)))
    if not axes:
        raise ResultsError(f"{where}: no axes; not a sweep fpijax wrote")
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise ResultsError(f"{where}: two axes have one name; not a sweep fpijax wrote")
    shape = tuple(a.values.size for a in axes)
    if "grid_shape" in manifest and manifest["grid_shape"] != list(shape):
        raise ResultsError(
            f"{where}: grid_shape {_short(manifest['grid_shape'])} does not match its axes "
            f"({' x '.join(map(str, shape))}); not a sweep fpijax wrote"
        )
    summary_names = _list(manifest, "summary_names", where)
    if not summary_names or not all(isinstance(n, str) for n in summary_names):
        raise ResultsError(f"{where}: summary_names is not a list of names")
    if len(set(summary_names)) != len(summary_names) or set(summary_names) & set(names):
        raise ResultsError(f"{where}: summary_names repeats a name (or an axis's)")
    expected = set(summary_names) | set(names)
    if set(arrays) != expected:
        extra, lacking = sorted(set(arrays) - expected), sorted(expected - set(arrays))
        raise ResultsError(
            f"{path}/summary.npz does not hold what manifest.json names"
            + (f": it lacks {', '.join(n[:60] for n in lacking[:5])}" if lacking else "")
            + (f"; it also holds {', '.join(n[:60] for n in extra[:5])}" if extra else "")
            + "; the two files are not of one sweep"
        )
    summary = {}
    for name in summary_names:
        value = arrays[name]
        if value.shape != shape:
            raise ResultsError(
                f"{path}/summary.npz: {name[:100]} has shape {value.shape}, but the axes in "
                f"manifest.json make a grid of {shape}; the two files are not of one sweep"
            )
        summary[name] = value
    for axis in axes:
        if not np.array_equal(np.asarray(arrays[axis.name], dtype=float), axis.values):
            raise ResultsError(
                f"{path}: the values of axis {axis.name[:100]!r} in summary.npz differ from "
                "manifest.json's; the two files are not of one sweep"
            )
    floor = manifest.get("floor", {})
    if not isinstance(floor, dict) or not all(
        v is None or isinstance(v, (bool, int, float)) for v in floor.values()
    ):
        raise ResultsError(f"{where}: floor is not a mapping of numbers")
    floor = {k: (np.nan if v is None and k != "t_diverged" else v) for k, v in floor.items()}
    config = _config(path, manifest.get("config"), "manifest.json")
    return SweepResult(config, axes, summary, floor, manifest)


def _short(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, (list, int, float, str)) else type(value).__name__
    return clip(text, 60)


def _list(manifest: dict, key: str, where: str) -> list:
    value = manifest.get(key)
    if not isinstance(value, list):
        raise ResultsError(f"{where}: {key} is missing or not a list; not a sweep fpijax wrote")
    return value


def _axis(a: Any, i: int, where: str, Axis):
    """One manifest axis, checked: a name, its keys, finite values and each key's values."""
    bad = f"{where}: axis {i + 1} "
    if not isinstance(a, dict):
        raise ResultsError(bad + "is not an object; not a sweep fpijax wrote")
    name, keys, values, key_values = (
        a.get("name"),
        a.get("keys"),
        a.get("values"),
        a.get("key_values"),
    )
    if not isinstance(name, str) or not name:
        raise ResultsError(bad + "has no name")
    if not isinstance(keys, list) or not keys or not all(isinstance(k, str) for k in keys):
        raise ResultsError(bad + f"({name[:100]}) has no keys")
    try:
        vals = np.asarray(values, dtype=float)
        per_key = {k: np.asarray(key_values[k], dtype=float) for k in keys}
    except (TypeError, ValueError, KeyError, IndexError):
        raise ResultsError(
            bad + f"({name[:100]}): its values are not numbers for each key"
        ) from None
    if not isinstance(key_values, dict) or set(key_values) != set(keys):
        raise ResultsError(bad + f"({name[:100]}): key_values does not match its keys")
    if vals.ndim != 1 or vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ResultsError(bad + f"({name[:100]}): its values are not a list of finite numbers")
    if any(v.shape != vals.shape or not np.all(np.isfinite(v)) for v in per_key.values()):
        raise ResultsError(bad + f"({name[:100]}): a key's values do not match the axis's")
    return Axis(name, tuple(keys), vals, per_key)
