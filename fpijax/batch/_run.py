"""``fpijax.run``: one closed-loop simulation, with its summary, traces and figures."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fpijax._precision import enable_x64
from fpijax._run_result import RunResult, summary_to_python
from fpijax.config._arguments import check_xla_flags, config_source
from fpijax.config._config import Config
from fpijax.config._load import load_config, normalize_overrides
from fpijax.config._resources import check_resources


def run(config: str | Path | Mapping | Config | None = None, **overrides) -> RunResult:
    """Simulate one closed loop.

    ``config`` is a YAML path, a mapping or a :class:`~fpijax.config.Config`; keyword
    overrides use ``section__key`` (``fpijax.run("sweeps/exact.yaml", plant__m2=2.0)``), or
    pass dotted keys with ``**{"plant.m2": 2.0}``. The ``sweep`` section is ignored.

    The exact-model floor run (docs/method.md: every plant parameter at the model's value) runs in
    the same compiled call; its sigma_*_max divide the run's into ``sigma_d_ratio`` and
    ``sigma_q_ratio``.

    The plant doctor (:mod:`fpijax._doctor`) checks the declaration first: a plant that
    fails it, or an exact plant that cannot start, raises :class:`fpijax.PlantError`; an
    exact plant whose true relative order differs from the model's is a warning.

    **Arguments:**

    - `config`: a YAML path, a mapping, a :class:`~fpijax.Config` or None (the paper preset).
    - `**overrides`: dotted keys (``section__key`` or ``**{"plant.m2": 2.0}``) and values.

    **Returns:**

    A :class:`~fpijax.RunResult`: ``summary`` (the summaries of docs/method.md, the two
    ratios, floats in the plant's units), ``traces`` (per cycle) and ``config``; ``table()``,
    ``plot()``, ``save(out)``. Raises :class:`~fpijax.ConfigError` for a config it refuses
    (before any computation). Switches on float64 for the process if it is off, and says so once.
    """
    config_source(config)  # issue 19: a ConfigError naming a bad argument, not a TypeError
    check_xla_flags()  # XLA would end the process on a flag it rejects: say so first
    cfg = load_config(config, normalize_overrides(overrides))
    check_resources(
        cfg,
        points=1,
        traces=True,
        hint="a shorter simulation.t_end, `fpijax sweep` of the point (summaries only)",
    )
    enable_x64()
    import jax

    from fpijax._doctor import diagnose_params
    from fpijax._loop import closed_loop_jit
    from fpijax._params import from_config
    from fpijax.batch._compile_options import compile_options
    from fpijax.batch._sweep import evaluate_with_floors

    params, static = from_config(cfg)
    diagnose_params(params, static, exact="raise")  # before simulating: refuse, don't diverge
    start = time.perf_counter()
    # The summary comes from the sweep's own batched program (with the exact-model floor in
    # the same call), so that a run and a sweep agree at the same point (to a few ulp: each
    # batches only the keys that vary in it); the traced program supplies the traces.
    batched, _, _ = evaluate_with_floors(cfg, {}, progress=False, doctor=False,
                                         prepared=(params, static))
    options = compile_options(jax.devices()[0].platform)
    if options:  # the sweep's XLA options (AVX-512) for the traced program too
        traced = closed_loop_jit.lower(params, static, traces=True).compile(
            compiler_options=options
        )
        _, traces = traced(params)
    else:
        _, traces = closed_loop_jit(params, static, traces=True)
    traces = jax.block_until_ready(traces)
    wall = time.perf_counter() - start
    summary = {k: v[0] for k, v in batched.items()}
    out = summary_to_python(summary)
    out["cycles"] = cfg.n_cycles
    out["wall_seconds"] = wall
    return RunResult(cfg, out, {k: np.asarray(v) for k, v in traces.items()})
