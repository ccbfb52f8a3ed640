"""Writing and reading result directories. Every file is written atomically.

A file is first written to a temporary name in the same directory, flushed to disk, then
renamed over its final name (``os.replace`` is atomic on POSIX), so an interrupted run never
leaves a half-written file under a final name.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import yaml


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


def json_safe(value):
    """NaN/inf → None, so JSON files stay standard."""
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


# ---------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------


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

    write_json(out / "summary.json", {k: json_safe(v) for k, v in result.summary.items()})
    write_npz(out / "traces.npz", result.traces)
    write_yaml(out / "config.yaml", result.config.to_dict())
    for name, fig in plots.run_figures(result.traces).items():
        write_figure(out / f"{name}.png", fig)
        plots.close(fig)
    return out


def load(path: str | Path):
    """Read a run directory (summary.json + traces.npz) or a sweep directory back."""
    from fpijax.io._config import load_config

    path = Path(path)
    if (path / "manifest.json").exists():
        from fpijax.batch._sweep import SweepResult

        return SweepResult.load(path)
    if not (path / "summary.json").exists():
        raise ResultsError(f"{path}: no summary.json or manifest.json; not a result directory")
    from fpijax._run import RunResult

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
    manifest["floor"] = {k: json_safe(v) for k, v in result.floor.items()}
    write_json(out / "manifest.json", _finite_json(manifest))
    return out


def _finite_json(obj):
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite_json(v) for v in obj]
    return json_safe(obj)


def load_sweep(path: Path):
    from fpijax.io._config import load_config
    from fpijax.batch._grid import Axis
    from fpijax.batch._sweep import SweepResult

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
