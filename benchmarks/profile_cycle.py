"""Where a control cycle's time goes: an ablation profile of the batched sweep loop.

XLA fuses the cycle into about a hundred loop kernels, so a sampling profiler sees only
"the while loop". Instead, this script swaps one block of the cycle at a time for a trivial
stand-in (numbers change; only the timing is of interest) and reports how much faster the
loop gets. Run on one CPU device, batch 4096::

    python benchmarks/profile_cycle.py            # prints JSON
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np


def measure(batch: int, t_end: float, repeats: int) -> tuple[float, float]:
    """(seconds per control cycle for the whole batch (minimum of repeats), a checksum of
    the summaries: a stand-in that took effect changes it)."""
    import jax

    from fpijax._params import from_config
    from fpijax.batch._sweep import _batched_fn, batch_params
    from fpijax.io._config import load_config

    config = load_config({"simulation": {"t_end": t_end}})
    base, static = from_config(config)
    params, axes = batch_params(base, {"plant.m2": np.linspace(0.5, 2.0, batch)}, batch)
    compiled = _batched_fn().lower(params, static, axes).compile()  # fresh trace: sees the patch
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(params))
        best = min(best, time.perf_counter() - t0)
    checksum = float(np.nansum(out["sigma_d_rms"]) + np.nansum(out["error_rms"]))
    return best / config.n_cycles, checksum


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--t-end", type=float, default=0.5)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)

    from fpijax._precision import enable_x64

    enable_x64()
    import fpijax._cycle as cycle
    import fpijax._metrics as metrics
    import fpijax._rk4 as rk4_module
    import fpijax.laws.rotation as rotation

    run = lambda: measure(args.batch, args.t_end, args.repeats)  # noqa: E731
    full, checksum = run()
    rows, took_effect = {}, {}

    def ablate(name, module, attr, stand_in):
        original = getattr(module, attr)
        setattr(module, attr, stand_in)
        try:
            seconds, changed = run()
            rows[name] = full - seconds
            took_effect[name] = changed != checksum
        finally:
            setattr(module, attr, original)

    def euler(f, x, dt, substeps):
        return type(x)(a + dt * b for a, b in zip(x, f(x)))

    # The plant's RK4 is fpijax._cycle's binding; the nominal's (van der Pol) is looked up
    # in fpijax._rk4 at trace time.
    ablate("plant RK4: 15 of its 16 vector-field evaluations", cycle, "rk4", euler)
    ablate("nominal RK4: 15 of its 16 evaluations", rk4_module, "rk4", euler)
    # Every angle coordinate (the law's and the metrics') goes through fpijax._metrics.asin.
    ablate("five arcsin (angle coordinates)", metrics, "asin", lambda z: z)
    ablate("one sine (deformation)", rotation, "sin", lambda z: z)
    per_point_ns = full / args.batch * 1e9
    out = {
        "batch": args.batch,
        "devices": 1,
        "seconds_per_cycle": full,
        "ns_per_point_cycle": per_point_ns,
        "saved_ns_per_point_cycle": {k: v / args.batch * 1e9 for k, v in rows.items()},
        "share_of_cycle": {k: v / full for k, v in rows.items()},
        "stand_in_changed_the_summaries": took_effect,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
