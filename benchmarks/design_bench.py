"""The cost of one `fpijax design`: on duffing and on two_mass, seconds and compiled programs,
the compile counted apart from the run.

    python benchmarks/design_bench.py [--starts 8] [--steps 20] [--plants duffing two_mass]

Prints JSON with the CPU and device: per case the settings, the compile seconds of the
second-order program, the run seconds of its iterations (and per iteration), the wall
seconds of the whole call (the preset's experiment, the nominal traces and the figure data
included), the number of XLA programs compiled during the call (counted by JAX's
backend-compile events), and the sd before and after.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

CASES = {
    # duffing's cubic stiffness, barely visible at a small amplitude: make it learnable.
    "duffing": dict(config="sweeps/duffing.yaml", for_keys=["plant.k3"],
                    vary=["nominal.amplitude=0.1:2"], overrides={"simulation__t_end": 5.0,
                                                                 "nominal__amplitude": 0.2}),
    # two_mass: both masses, by the van der Pol limit cycle's amplitude parameter a.
    "two_mass": dict(config="sweeps/exact.yaml", for_keys=["plant.m1", "plant.m2"],
                     vary=["nominal.a=0.005:0.03"], overrides={"simulation__t_end": 2.0}),
}


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


class CompileCounter:
    """Counts XLA backend compiles (jax.monitoring duration events)."""

    def __init__(self):
        import jax

        self.count = 0
        jax.monitoring.register_event_duration_secs_listener(self._listen)

    def _listen(self, event: str, duration: float, **_) -> None:
        if "backend_compile" in event:
            self.count += 1


def run_case(name: str, starts: int, steps: int, counter: CompileCounter) -> dict:
    import fpijax

    case = CASES[name]
    before = counter.count
    start = time.perf_counter()
    result = fpijax.design(case["config"], for_keys=case["for_keys"], vary=case["vary"],
                           starts=starts, steps=steps, **case["overrides"])
    wall = time.perf_counter() - start
    t = result.timings
    return {
        "case": name, "config": case["config"], "for": case["for_keys"], "vary": case["vary"],
        "overrides": case["overrides"], "starts": starts, "steps": steps,
        "compile_seconds": t["compile_seconds"], "run_seconds": t["run_seconds"],
        "seconds_per_iteration": t["run_seconds"] / t["iterations"],
        "wall_seconds": wall, "compiled_programs": counter.count - before,
        "chosen": result.chosen, "sd_before": result.sd_before, "sd_after": result.sd_after,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="*", default=list(CASES))
    parser.add_argument("--starts", type=int, default=8)
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    import jax

    jax.config.update("jax_enable_x64", True)
    counter = CompileCounter()
    rows = [run_case(p, args.starts, args.steps, counter) for p in args.plants]
    print(json.dumps({"cpu": _cpu(), "device": str(jax.devices()[0]), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
