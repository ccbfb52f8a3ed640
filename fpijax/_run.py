"""``fpijax._run``: one closed-loop simulation, with its summary, traces and figures."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpijax.io._config import Config, load_config, normalize_overrides
from fpijax._precision import enable_x64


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

        return plots.run_figures(self.traces, only=which)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write summary.json, traces.npz, config.yaml and the PNG figures to ``out``."""
        from fpijax.io._results import save_run

        return save_run(self, Path(out), force=force)


def summary_to_python(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Device scalars → JSON-ready Python values (t_diverged is None unless diverged)."""
    from fpijax._names import SUMMARY_NAMES

    out: dict[str, Any] = {}
    for key in SUMMARY_NAMES:
        value = np.asarray(summary[key])
        if key == "diverged":
            out[key] = bool(value)
        elif key == "overflow":
            out[key] = int(value)
        else:
            v = float(value)
            out[key] = None if (key == "t_diverged" and math.isnan(v)) else v
    return out


def run(config: str | Path | Mapping | Config | None = None, **overrides) -> RunResult:
    """Simulate one closed loop.

    ``config`` is a YAML path, a mapping or a :class:`~fpijax.io._config.Config`; keyword
    overrides use ``section__key`` (``fpijax.run("sweeps/exact.yaml", plant__m2=2.0)``), or
    pass dotted keys with ``**{"plant.m2": 2.0}``. The ``sweep`` section is ignored.
    """
    cfg = load_config(config, normalize_overrides(overrides))
    enable_x64()
    import jax

    from fpijax._params import from_config
    from fpijax._loop import closed_loop_jit

    params, static = from_config(cfg)
    start = time.perf_counter()
    summary, traces = closed_loop_jit(params, static, traces=True)
    jax.block_until_ready((summary, traces))
    wall = time.perf_counter() - start
    out = summary_to_python(summary)
    out["cycles"] = cfg.n_cycles
    out["wall_seconds"] = wall
    return RunResult(cfg, out, {k: np.asarray(v) for k, v in traces.items()})
