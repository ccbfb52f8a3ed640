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
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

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
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
    """Write a :class:`~fpijax.run.RunResult` to ``out``.

    Refuses a directory that holds a sweep result (``manifest.json``) unless ``force``.
    """
    out = Path(out)
    if (out / "manifest.json").exists() and not force:
        raise ResultsError(
            f"{out} holds a sweep result; choose another --out or pass --force to overwrite"
        )
    from . import plots

    write_json(out / "summary.json", {k: json_safe(v) for k, v in result.summary.items()})
    write_npz(out / "traces.npz", result.traces)
    write_yaml(out / "config.yaml", result.config.to_dict())
    for name, fig in plots.run_figures(result.traces).items():
        write_figure(out / f"{name}.png", fig)
        plots.close(fig)
    return out


def load(path: str | Path):
    """Read a run directory (summary.json + traces.npz) or a sweep directory back."""
    from .config import load_config

    path = Path(path)
    if (path / "manifest.json").exists():
        from .sweep import SweepResult

        return SweepResult.load(path)
    if not (path / "summary.json").exists():
        raise ResultsError(f"{path}: no summary.json or manifest.json; not a result directory")
    from .run import RunResult

    summary = json.loads((path / "summary.json").read_text())
    with np.load(path / "traces.npz") as data:
        traces = {k: data[k] for k in data.files}
    config = load_config(path / "config.yaml")
    return RunResult(config, summary, traces)
