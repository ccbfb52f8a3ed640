"""What `fpijax rank --identifiability` adds to a rank: its warm cost beside the rank's own
warm run, once per shipped rank preset (the decision whether it is the default: only if it
stays under a tenth of the rank's warm run on every one).

    python benchmarks/rank_identifiability_cost.py [--plants two_mass duffing arm2 bergman]

Prints JSON: per preset the rank's cold and warm seconds, the identifiability columns' cold
and warm seconds, and their warm ratio, the combined table (Markdown rows) and the
invisible directions; the CPU.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

PRESETS = {
    "two_mass": "sweeps/exact.yaml",
    "duffing": "sweeps/duffing.yaml",
    "arm2": "sweeps/arm2.yaml",
    "bergman": "sweeps/bergman.yaml",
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


def measure(preset: str, repeats: int = 2) -> dict:
    import fpijax
    from fpijax.analysis._rank_identifiability import identifiability_columns

    out = {"preset": preset}
    times = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        result = fpijax.rank(preset)
        times.append(time.perf_counter() - start)
    out["rank_cold_seconds"], out["rank_warm_seconds"] = times[0], min(times[1:])
    times = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        identifiability_columns(result.config, result.rows)
        times.append(time.perf_counter() - start)
    out["identifiability_cold_seconds"] = times[0]
    out["identifiability_warm_seconds"] = min(times[1:])
    out["warm_ratio"] = out["identifiability_warm_seconds"] / out["rank_warm_seconds"]
    from fpijax.analysis._rank_identifiability import attach, markdown_rows

    attach(result)  # the combined table, for the record
    out["combined_table"] = markdown_rows(result)
    out["invisible"] = result.info["_identifiability_result"].invisible
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="*", default=list(PRESETS))
    args = parser.parse_args()
    import jax

    jax.config.update("jax_enable_x64", True)
    rows = [measure(PRESETS[p]) for p in args.plants]
    print(json.dumps({"cpu": _cpu(), "device": str(jax.devices()[0]), "rows": rows,
                      "default_ok": all(r["warm_ratio"] < 0.1 for r in rows)}, indent=1))


if __name__ == "__main__":
    main()
