"""``fpijax.run``: one closed-loop simulation, with its summary, traces and figures."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fpijax._names import RATIO_NAMES
from fpijax._precision import enable_x64
from fpijax.io._config import Config, load_config, normalize_overrides
from fpijax.io._results import RunResult, summary_to_python


def floor_config(config: Config) -> Config:
    """The exact-model floor run of SPEC §8: every plant parameter at the model's value
    (plant-only ones at 0); nominal, controller, simulation and initial unchanged."""
    plant = config.plant_type
    values = {f"plant.{k}": float(config.model[k]) if k in config.model else 0.0
              for k in plant.params}
    return config.replace(values)


def run(config: str | Path | Mapping | Config | None = None, **overrides) -> RunResult:
    """Simulate one closed loop.

    ``config`` is a YAML path, a mapping or a :class:`~fpijax.io._config.Config`; keyword
    overrides use ``section__key`` (``fpijax.run("sweeps/exact.yaml", plant__m2=2.0)``), or
    pass dotted keys with ``**{"plant.m2": 2.0}``. The ``sweep`` section is ignored.

    The exact-model floor run (:func:`floor_config`) runs in the same compiled call; its
    sigma_*_max divide the run's into ``sigma_d_ratio`` and ``sigma_q_ratio`` (SPEC §8).
    """
    cfg = load_config(config, normalize_overrides(overrides))
    enable_x64()
    import jax

    from fpijax._loop import closed_loop_with_floor
    from fpijax._params import from_config

    params, static = from_config(cfg)
    floor_params, _ = from_config(floor_config(cfg))
    start = time.perf_counter()
    summary, traces, floor = closed_loop_with_floor(params, floor_params, static)
    jax.block_until_ready((summary, traces, floor))
    wall = time.perf_counter() - start
    summary = dict(summary)
    summary["floor_diverged"] = floor["diverged"]
    for name, metric in zip(RATIO_NAMES, ("sigma_d_max", "sigma_q_max")):
        ratio = float(summary[metric]) / float(floor[metric])
        summary[name] = float("nan") if bool(floor["diverged"]) else ratio
    out = summary_to_python(summary)
    out["cycles"] = cfg.n_cycles
    out["wall_seconds"] = wall
    return RunResult(cfg, out, {k: np.asarray(v) for k, v in traces.items()})
