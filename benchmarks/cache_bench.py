"""Cold and warm process times of the headline commands with the persistent compile cache.

Each command runs as a new process: first against a fresh, empty cache directory (cold:
it compiles and writes the cache), then ``--repeat`` times against that directory (warm:
it loads; the minimum is reported). ``--jax-only`` also times the warm runs with fpijax's
executable store switched off (JAX's persistent cache alone), for the store's decision.

    python benchmarks/cache_bench.py [--repeat 2] [--jax-only]

Prints one JSON object: the CPU, and per command its cold and warm wall seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "rank exact": ["rank", "sweeps/exact.yaml"],
    "rank bergman": ["rank", "sweeps/bergman.yaml"],
    "sweep m2": ["sweep", "sweeps/m2.yaml"],
}


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def timed(argv: list[str], env: dict, out: Path) -> float:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "fpijax.cli", *argv, "--out", str(out),
                           "--force"], cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2, help="warm runs per command (min)")
    parser.add_argument("--jax-only", action="store_true",
                        help="also time warm runs with fpijax's executable store off")
    parser.add_argument("--only", nargs="*", default=list(COMMANDS), help="command names")
    args = parser.parse_args()
    results = {}
    with tempfile.TemporaryDirectory(prefix="fpijax-cache-bench-") as scratch:
        for name in args.only:
            where = Path(scratch) / name.replace(" ", "-")
            where.mkdir(mode=0o700)
            env = {**os.environ, "FPIJAX_CACHE_DIR": str(where / "cache"),
                   "FPIJAX_CACHE_KEY": str(where / "cache.key")}
            out = where / "out"
            row = {"cold_s": timed(COMMANDS[name], env, out)}
            row["warm_s"] = min(timed(COMMANDS[name], env, out) for _ in range(args.repeat))
            if args.jax_only:
                bad = where / "unusable.key"  # a key readable by others: the store is off
                bad.write_bytes(os.urandom(32))
                bad.chmod(0o644)
                jax_env = {**env, "FPIJAX_CACHE_KEY": str(bad)}
                row["warm_jax_cache_only_s"] = min(
                    timed(COMMANDS[name], jax_env, out) for _ in range(args.repeat))
            results[name] = {k: round(v, 2) for k, v in row.items()}
    print(json.dumps({"cpu": cpu_name(), "cores": os.cpu_count(),
                      "load_average": os.getloadavg(), "results": results}, indent=2))


if __name__ == "__main__":
    main()
