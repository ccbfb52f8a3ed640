"""The directories of a run and a sweep: writing them (``RunResult.save``,
``SweepResult.save``) and reading them back (:func:`load`, ``SweepResult.load``).

The containers live in the core (:mod:`fpijax._run_result`, :mod:`fpijax._sweep_result`);
this module registers their writers (:func:`fpijax._result.write`) and readers
(:func:`fpijax._result.read`). The figures a directory holds come from
:func:`fpijax._result.figures` (registered by :mod:`fpijax.plots`, which io never imports).
Writing goes through fpijax.io's file modules (atomic files, the directory lock and the
listing of what fpijax wrote; see there); units and long names come from
:mod:`fpijax._units`. ``summary.json``, the sweep's ``manifest.json`` and the CSV header
carry them.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from collections.abc import Mapping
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
from fpijax._result import figures, reader
from fpijax._run_result import RunResult as RunResult
from fpijax._run_result import summary_table as summary_table
from fpijax._run_result import summary_to_python as summary_to_python
from fpijax._sweep_result import SelectedPoint as SelectedPoint
from fpijax._sweep_result import SweepResult as SweepResult
from fpijax._units import LONG_NAMES as LONG_NAMES
from fpijax._units import (
    cf_unit,
    key_long_name,
    key_unit,
    long_name,
    summary_units,
    with_unit,
)
from fpijax._units import summary_unit as summary_unit
from fpijax.batch._grid import Axis
from fpijax.config._config import Config
from fpijax.io._reading import entry_kind, read_file
from fpijax.io._targets import checked_path
from fpijax.io._writers import write_result, writer

# ---------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------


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
    """Write a :class:`RunResult` to ``out``: traces.npz, config.yaml, the figures (a
    figure that fails is only a warning), then summary.json (values, units, long names).

    ``out`` must be empty or missing, unless ``force``; see :func:`prepare_directory`."""
    files, figures = _run_files(result)
    return write_result(Path(out), files, force=force, command="run", figures=figures)


@writer(RunResult, "run")
def _run_files(result):
    plant = result.config.plant_type
    files = {
        "traces.npz": result.traces,
        "config.yaml": result.config.to_dict(),
        "summary.json": summary_document(result.summary, plant),
    }
    return files, partial(figures, result)


# The analyses' result files, which load() names rather than reads.
ANALYSIS_FILES = ("rank", "sensitivity", "identify", "gsa")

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

    **Arguments:**

    - `path`: the result directory that ``fpijax run``, ``fpijax sweep`` or ``save`` wrote.

    **Returns:**

    A :class:`~fpijax.RunResult` or a :class:`~fpijax.SweepResult`, as it was saved.
    """
    path = _directory(path)
    if _kind(path, "manifest.json") is not None:
        return load_sweep(path)
    return load_run(path)


def _directory(path: str | Path) -> Path:
    path = Path(os.fspath(checked_path(path, "load: path")))
    if not path.is_dir():
        what = "does not exist" if not path.exists() else "is not a directory"
        raise ResultsError(f"{path} {what}; allowed: a run or sweep result directory")
    return path


@reader(RunResult)
def load_run(path: str | Path) -> RunResult:
    """A :class:`RunResult` from a run directory, checked against itself (see :func:`load`)."""
    path = _directory(path)
    if _kind(path, "summary.json") is None:
        for name in (f"{analysis}.json" for analysis in ANALYSIS_FILES):
            if entry_kind(path, name) == "file":
                raise ResultsError(
                    f"{path} holds a {name[:-5]} result ({name}), not a run or a sweep: "
                    f"fpijax.load reads the directories of fpijax run and fpijax sweep; read "
                    f"{name} with json.load (its fields are those of the result's to_dict()), "
                    "or call "
                    f"fpijax.{name[:-5]} again for the result object"
                )
        raise ResultsError(f"{path}: no summary.json or manifest.json; not a result directory")
    summary = json_object(path, "summary.json")
    units = summary.get("units")
    for key in METADATA_KEYS:
        summary.pop(key, None)
    for key, value in summary.items():
        if value is not None and not isinstance(value, (bool, int, float)):
            raise ResultsError(
                f"{path}/summary.json: {key[:100]!r} holds a JSON {type(value).__name__}, "
                "not a number; not a summary fpijax wrote"
            )
    cycles = summary.get("cycles")
    # A trace holds one value per cycle, at most a few columns: anything larger is refused
    # before it is read.
    limit = (cycles + 1) * 8 * 256 + (1 << 20) if isinstance(cycles, int) and cycles >= 0 else None
    traces = _npz(path, "traces.npz", limit)
    lengths = {np.shape(v)[0] if np.ndim(v) else None for v in traces.values()}
    if len(lengths) > 1 or None in lengths or any(np.ndim(v) > 2 for v in traces.values()):
        raise ResultsError(
            f"{path}/traces.npz: its traces have different lengths (or are not 1-D or 2-D "
            "arrays); not traces fpijax wrote"
        )
    if lengths and isinstance(cycles, int) and cycles != next(iter(lengths)):
        raise ResultsError(
            f"{path}: summary.json says {cycles} cycles, traces.npz holds "
            f"{next(iter(lengths))}; they are not of one run"
        )
    # JSON has no NaN: a null value (t_diverged of a run that did not diverge) reads as NaN
    summary = {k: (np.nan if v is None else v) for k, v in summary.items()}
    config = _config(path, _yaml_mapping(path, "config.yaml"), units=units)
    return RunResult(config, summary, traces)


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


def _read(path: Path, name: str, limit: int | None = None) -> bytes:
    """The bytes of ``path/name``, at most ``limit`` (default: the JSON bound for a .json
    file, none for another)."""
    _kind(path, name)
    if limit is None and name.endswith(".json"):
        limit = _MAX_JSON_BYTES
    try:
        return read_file(path, name, limit)
    except (FileNotFoundError, NotADirectoryError):
        raise ResultsError(f"{path}: {name} is missing; not a complete result directory") from None
    except OSError as exc:
        raise ResultsError(f"{path / name}: unreadable ({exc.strerror or exc})") from None


def json_object(path: Path, name: str, limit: int | None = None) -> dict:
    """The JSON object in ``path/name``, read without following a link and within ``limit``
    bytes (default: the bound of a result's own JSON files); anything else (not UTF-8, not
    JSON, too deep, not an object) is a ResultsError."""
    try:
        doc = json.loads(_read(path, name, limit).decode("utf-8"))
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


def _npz(path: Path, name: str, limit: int | None = None, expect=None, record=None) -> dict:
    """The arrays of ``path/name``, checked before anything is inflated: its size against
    ``limit`` bytes (or the byte count and sha256 of its ``record`` in the manifest), each
    member stored uncompressed (fpijax writes them so: a zip bomb cannot be), numbers only
    (no strings, objects or complex values), and ``expect(name, shape, dtype)`` (a problem
    in words, or None) for each array's header."""
    import zipfile

    where = path / name
    if isinstance(record, Mapping) and isinstance(record.get("bytes"), int):
        limit = record["bytes"]
    data = _read(path, name, limit)
    if isinstance(record, Mapping) and (
        len(data) != record.get("bytes") or hashlib.sha256(data).hexdigest() != record.get("sha256")
    ):
        raise ResultsError(
            f"{where}: its bytes do not match the sha256 manifest.json records for it (edited, "
            "or copied from another result); not this result's file"
        )
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            for info in archive.infolist():
                key = info.filename.removesuffix(".npy")[:100]
                if info.compress_type != zipfile.ZIP_STORED or info.file_size > len(data):
                    raise ResultsError(
                        f"{where}: {key} is stored compressed; fpijax writes its arrays "
                        "uncompressed (not read, so a zip bomb cannot inflate)"
                    )
                with archive.open(info) as member:
                    version = np.lib.format.read_magic(member)
                    header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                              else np.lib.format.read_array_header_2_0)
                    shape, _, dtype = header(member)
                if dtype.kind not in "biuf":
                    raise ResultsError(
                        f"{where}: {key} holds {dtype} values; fpijax writes numbers (floats, "
                        "integers or booleans); not an archive fpijax wrote"
                    )
                problem = expect(key, shape, dtype) if expect is not None else None
                if problem:
                    raise ResultsError(f"{where}: {key} {problem}; not this result's file")
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except ResultsError:
        raise
    except Exception as exc:  # noqa: BLE001 - numpy raises many kinds for a damaged archive
        raise ResultsError(
            f"{where}: unreadable ({type(exc).__name__}); not an archive fpijax wrote"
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


def _config(path: Path, raw: Any, where: str = "config.yaml", units: Any = None) -> Config:
    """The config of a result directory, from the mapping it holds (never from a path); a
    :class:`~fpijax.io._recorded.RecordedConfig` where its plug-ins are not in this process."""
    from fpijax._errors import ConfigError
    from fpijax.config._load import load_config
    from fpijax.io._recorded import RecordedConfig, missing_plugins

    if not isinstance(raw, Mapping):
        raise ResultsError(
            f"{path}/{where}: its config is a JSON {type(raw).__name__}, not the config "
            "mapping fpijax writes there; fpijax never opens a file that a result names"
        )
    missing = missing_plugins(raw)
    if missing:
        return RecordedConfig(raw, units if isinstance(units, Mapping) else {}, missing)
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


def save_sweep(result, out: Path, force: bool = False, keep: tuple[str, ...] = ()) -> Path:
    """Write summary.csv, summary.npz, the map PNGs and manifest.json, each atomically.

    manifest.json is written last (a directory without it is not a finished sweep) and
    holds the sha256, dtype and shape of what the other files hold, which :func:`load`
    checks. A figure that fails is only a warning. ``keep`` names entries that ``force``
    leaves in place (a resumed sweep keeps ``chunks/`` until the merged result is
    written). ``out`` must be empty or missing, unless ``force``; see
    :func:`prepare_directory`.
    """
    files, figures = _sweep_files(result)
    return write_result(Path(out), files, force=force, command="sweep", keep=keep, figures=figures)


@writer(SweepResult, "sweep")
def _sweep_files(result):
    arrays = dict(result.summary)
    for axis in result.axes:
        arrays[axis.name] = axis.values
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    files = {"summary.csv": _csv(result).encode(), "summary.npz": buffer.getvalue()}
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
    manifest["files"] = {n: {"sha256": hashlib.sha256(b).hexdigest(), "bytes": len(b)}
                         for n, b in files.items()}
    manifest["arrays"] = {n: {"dtype": np.asarray(v).dtype.str, "shape": list(np.shape(v))}
                          for n, v in arrays.items()}
    files["manifest.json"] = json_ready(manifest)
    return files, partial(figures, result)


@reader(SweepResult)
def load_sweep(path: str | Path) -> SweepResult:
    """A :class:`SweepResult` from a sweep directory, checked against itself (see
    :func:`load`)."""
    path = Path(path)
    manifest = json_object(path, "manifest.json")
    where = f"{path}/manifest.json"
    axes = tuple(_axis(a, i, where) for i, a in enumerate(_list(manifest, "axes", where)))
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
    arrays = _summary_arrays(path, manifest, axes, shape, summary_names)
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
    floor = {k: (np.nan if v is None else v) for k, v in floor.items()}
    config = _config(path, manifest.get("config"), "manifest.json", manifest.get("units"))
    return SweepResult(config, axes, summary, floor, manifest)


def _summary_arrays(path: Path, manifest: dict, axes, shape, summary_names) -> dict:
    """summary.npz, checked against the manifest before anything is inflated: the sha256,
    size, dtype and shape it records (older manifests: a size the grid can fill)."""
    shapes = {**{n: shape for n in summary_names}, **{a.name: (a.values.size,) for a in axes}}
    recorded = manifest.get("arrays") if isinstance(manifest.get("arrays"), dict) else {}
    files = manifest.get("files") if isinstance(manifest.get("files"), dict) else {}

    def expect(name, got, dtype):
        if name in shapes and tuple(got) != shapes[name]:
            return (f"has shape {tuple(got)}, but the axes in manifest.json make a grid of "
                    f"{shapes[name]}")
        want = recorded.get(name)
        if isinstance(want, dict) and (want.get("dtype") != dtype.str
                                       or want.get("shape") != list(got)):
            return f"holds {dtype.str} {tuple(got)}, but manifest.json records {_short(want)}"
        return None

    limit = sum(8 * int(np.prod(s)) + 1024 for s in shapes.values()) + (64 << 10)
    return _npz(path, "summary.npz", limit, expect, files.get("summary.npz"))


def _short(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, (list, int, float, str)) else type(value).__name__
    return clip(text, 60)


def _list(manifest: dict, key: str, where: str) -> list:
    value = manifest.get(key)
    if not isinstance(value, list):
        raise ResultsError(f"{where}: {key} is missing or not a list; not a sweep fpijax wrote")
    return value


def _axis(a: Any, i: int, where: str) -> Axis:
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
