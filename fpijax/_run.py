"""``fpijax.run``: one closed-loop simulation, with its summary, traces and figures."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fpijax._precision import enable_x64
from fpijax.io._config import Config, load_config, normalize_overrides
from fpijax.io._results import RunResult, summary_to_python


def run(config: str | Path | Mapping | Config | None = None, **overrides) -> RunResult:
    """Simulate one closed loop.

    ``config`` is a YAML path, a mapping or a :class:`~fpijax.io._config.Config`; keyword
    overrides use ``section__key`` (``fpijax.run("sweeps/exact.yaml", plant__m2=2.0)``), or
    pass dotted keys with ``**{"plant.m2": 2.0}``. The ``sweep`` section is ignored.
    """
    cfg = load_config(config, normalize_overrides(overrides))
    enable_x64()
    import jax

    from fpijax._loop import closed_loop_jit
    from fpijax._params import from_config

    params, static = from_config(cfg)
    start = time.perf_counter()
    summary, traces = closed_loop_jit(params, static, traces=True)
    jax.block_until_ready((summary, traces))
    wall = time.perf_counter() - start
    out = summary_to_python(summary)
    out["cycles"] = cfg.n_cycles
    out["wall_seconds"] = wall
    return RunResult(cfg, out, {k: np.asarray(v) for k, v in traces.items()})
