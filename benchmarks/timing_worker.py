"""Compile and time fpijax's batched summary-only loop (the compiled call alone): a library for
throughput.py's diagnostic row and kernel_profile.py, or the JSON-lines worker of ab.py.

It works with the package as it is and with the pre-redesign layout (flat modules
``fpijax.config``, ``fpijax.params``, ``fpijax.sweep``, ..., commit 763b24f), so that
``ab.py git=COMMIT`` can time old commits too. As a worker::

    python benchmarks/timing_worker.py --serve [--path DIR] [--cpus 0,1]

imports ``fpijax`` from ``DIR`` alone (:func:`isolate`), then reads one JSON request
per line on stdin and answers one JSON line on stdout:

    {"op": "hello"}                          -> fpijax.__file__, layout, devices, jax version
    {"op": "prepare", "id": ..., "config": {...}, "key": "plant.m2", "grid": [lo, hi],
     "batch": 4096, "devices": 1, "closed_form": true}
                                             -> compile_seconds, cycles, devices
    {"op": "time", "id": ..., "repeats": 3}  -> seconds, cpu_seconds: one per repeat
    {"op": "summary", "id": ..., "names": [...]} -> the summaries of the grid, as lists
    {"op": "hlo", "id": ...}                 -> fusions per cycle and XLA's cost analysis
    {"op": "quit"}

Timing is the same everywhere: AOT ``lower().compile()`` timed on its own, then each run
ended by ``jax.block_until_ready``.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np


def isolate(path: str) -> None:
    """Import ``fpijax`` from ``path`` alone: put it first on ``sys.path`` and drop the
    editable install's meta-path finder, which would otherwise supply any submodule missing
    from ``path``'s package (``fpijax._params`` for the old layout) from the working tree."""
    sys.path.insert(0, path)
    sys.meta_path[:] = [
        f
        for f in sys.meta_path
        if not (
            getattr(f, "__name__", "") == "_EditableFinder"
            and "fpijax" in getattr(f, "__module__", "")
        )
    ]


def foreign_modules() -> list[str]:
    """Loaded ``fpijax.*`` modules whose file lies outside the imported package."""
    import fpijax

    home = Path(fpijax.__file__).resolve().parent
    out = []
    for name, mod in list(sys.modules.items()):
        if name == "fpijax" or name.startswith("fpijax."):
            f = getattr(mod, "__file__", None)
            if f is not None and home not in Path(f).resolve().parents:
                out.append(f"{name}: {f}")
    return out


def package() -> SimpleNamespace:
    """The modules this process's ``fpijax`` has, under one set of names."""
    import fpijax

    if (Path(fpijax.__file__).parent / "_params.py").exists():
        from fpijax import _params as params
        from fpijax import _precision as precision
        from fpijax.batch import _devices as devices
        try:  # since the restructure: the batched program and its inputs in their own modules
            from fpijax.batch import _evaluate, _programs

            sweep = SimpleNamespace(
                batch_params=_evaluate.batch_params,
                batched_summaries=_programs.batched_summaries,
            )
        except ImportError:
            from fpijax.batch import _sweep as sweep
        try:
            from fpijax import config  # a package of its own since the restructure
        except ImportError:
            from fpijax.io import _config as config

        layout = "redesign"
    else:  # the pre-redesign flat layout; fpijax.sweep there is also a function's name
        config, devices, params, precision, sweep = (
            importlib.import_module(f"fpijax.{m}")
            for m in ("config", "devices", "params", "precision", "sweep")
        )
        layout = "pre-redesign"
    return SimpleNamespace(
        fpijax=fpijax,
        layout=layout,
        config=config,
        params=params,
        devices=devices,
        sweep=sweep,
        precision=precision,
    )


def start() -> SimpleNamespace:
    """One CPU device per core (before JAX starts), float64; returns :func:`package`."""
    pkg = package()
    pkg.devices.request_cpu_devices(pkg.devices.available_cores())
    pkg.precision.enable_x64()
    return pkg


def while_body_stats(hlo_text: str) -> dict:
    """Kernels per cycle of the compiled loop, from its optimized HLO text.

    The closed loop is the while loop with the most instructions in its body; its body's
    fusions are the kernels one cycle runs (each one pass over the points), and the ops
    inside them are counted by kind (``ops_in_fusions``)."""
    import re

    comps = {}
    for block in re.split(r"\n(?=(?:ENTRY )?%[\w.\-]+ [^\n]*\{\n)", hlo_text):
        m = re.match(r"\s*(?:ENTRY )?(%[\w.\-]+)", block)
        if m:
            comps[m.group(1)] = block

    def ops(name):
        out: dict[str, int] = {}
        for line in comps.get(name, "").split("\n")[1:]:
            m = re.search(r"= [^ ]+ ([\w\-]+)\(", line)
            if m:
                out[m.group(1)] = out.get(m.group(1), 0) + 1
        return out

    bodies = re.findall(r" while\(.*?body=(%[\w.\-]+)", hlo_text)
    if not bodies:
        return {}
    body = max(bodies, key=lambda b: sum(ops(b).values()))
    own = ops(body)
    inner: dict[str, int] = {}
    params = 0
    for line in comps[body].split("\n")[1:]:
        m = re.search(r" fusion\(.*?calls=(%[\w.\-]+)", line)
        if m:
            for k, v in ops(m.group(1)).items():
                inner[k] = inner.get(k, 0) + v
            params += ops(m.group(1)).get("parameter", 0)
    return {
        "fusions_per_cycle": own.get("fusion", 0),
        "copies_per_cycle": own.get("copy", 0),
        "custom_calls_per_cycle": own.get("custom-call", 0),
        "fusion_parameters_per_cycle": params,
        "ops_in_fusions": dict(sorted(inner.items(), key=lambda kv: -kv[1])),
        "body_ops": own,
    }


def cost(compiled) -> dict:
    c = compiled.cost_analysis()
    c = c[0] if isinstance(c, (list, tuple)) else c
    c = c or {}
    return {k: float(c[k]) for k in ("flops", "bytes accessed", "transcendentals") if k in c}


@dataclass
class Prepared:
    compiled: Any
    params: Any
    batch: int
    cycles: int
    devices: int
    compile_seconds: float
    flops: float


def prepare(
    pkg: SimpleNamespace,
    config: dict,
    key: str,
    grid: tuple[float, float],
    batch: int,
    devices: int,
    closed_form: bool | None = None,
) -> Prepared:
    """Compile the batched loop over ``batch`` values of ``key`` in ``linspace(*grid)``,
    sharded over ``devices`` CPU devices. ``closed_form`` None: the package's default."""
    cfg = pkg.config.load_config(config)
    if closed_form is None:
        base, static = pkg.params.from_config(cfg)
    elif pkg.layout == "pre-redesign":
        if not closed_form:
            raise ValueError("the pre-redesign package has no autodiff path")
        base, static = pkg.params.from_config(cfg)
    else:
        base, static = pkg.params.from_config(cfg, closed_form=closed_form)
    mesh = pkg.devices.points_mesh(devices)
    values = np.linspace(grid[0], grid[1], batch)
    params, axes = pkg.sweep.batch_params(base, {key: values}, batch)
    params = pkg.devices.shard_points(params, mesh, axes)
    t0 = time.perf_counter()
    compiled = pkg.sweep.batched_summaries().lower(params, static, axes).compile()
    compile_seconds = time.perf_counter() - t0
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    flops = float(cost.get("flops", float("nan"))) if cost else float("nan")
    return Prepared(compiled, params, batch, cfg.n_cycles, mesh.size, compile_seconds, flops)


def time_runs(prepared: Prepared, repeats: int) -> list[float]:
    """Seconds of ``repeats`` runs, each ended by ``block_until_ready``."""
    return [wall for wall, _ in timed_runs(prepared, repeats)]


def timed_runs(prepared: Prepared, repeats: int) -> list[tuple[float, float]]:
    """(wall seconds, this process's CPU seconds, all threads) of ``repeats`` runs.

    On a shared machine the CPU time is the steadier measure of the work: it does not grow
    while other processes hold the cores (wall time does)."""
    import jax

    out = []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        jax.block_until_ready(prepared.compiled(prepared.params))
        out.append((time.perf_counter() - t0, time.process_time() - c0))
    return out


def summaries(prepared: Prepared, names) -> dict[str, list]:
    res = prepared.compiled(prepared.params)
    return {n: np.asarray(res[n]).tolist() for n in names}


def serve() -> int:
    pkg = start()
    import jax

    held: dict[str, Prepared] = {}
    for line in sys.stdin:
        if not line.strip():
            continue
        req = json.loads(line)
        op = req["op"]
        try:
            if op == "quit":
                break
            if op == "hello":
                reply = {
                    "file": pkg.fpijax.__file__,
                    "layout": pkg.layout,
                    "devices": len(jax.local_devices()),
                    "jax": jax.__version__,
                    "foreign_modules": foreign_modules(),
                }
            elif op == "prepare":
                p = prepare(
                    pkg,
                    req["config"],
                    req["key"],
                    tuple(req["grid"]),
                    req["batch"],
                    req["devices"],
                    req.get("closed_form"),
                )
                held[req["id"]] = p
                reply = {
                    "compile_seconds": p.compile_seconds,
                    "cycles": p.cycles,
                    "devices": p.devices,
                    "flops": p.flops,
                    "foreign_modules": foreign_modules(),
                }
            elif op == "time":
                runs = timed_runs(held[req["id"]], req["repeats"])
                reply = {"seconds": [w for w, _ in runs], "cpu_seconds": [c for _, c in runs]}
            elif op == "hlo":
                p = held[req["id"]]
                reply = {
                    **while_body_stats(p.compiled.as_text()),
                    "cost": cost(p.compiled),
                    "batch": p.batch,
                    "devices": p.devices,
                }
            elif op == "summary":
                reply = summaries(held[req["id"]], req["names"])
            else:
                raise ValueError(f"unknown op {op!r}")
        except Exception as exc:  # the parent reports it
            reply = {"error": f"{type(exc).__name__}: {exc}"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()
    return 0


class Worker:
    """The client of a ``timing_worker.py --serve`` process whose ``fpijax`` comes from
    ``path`` (shared by throughput.py and ab.py)."""

    def __init__(self, path: Path, cwd: Path, env: dict | None = None, args=()):
        self.proc = subprocess.Popen(
            [
                sys.executable,
                str(Path(__file__).resolve()),
                "--serve",
                "--path",
                str(path),
                *args,
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            cwd=cwd,
            env={**os.environ, **(env or {})},
        )

    def ask(self, **req):
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker exited ({self.proc.wait()})")
        reply = json.loads(line)
        if "error" in reply:
            raise RuntimeError(reply["error"])
        return reply

    def close(self):
        if self.proc.poll() is None:
            try:
                self.ask(op="quit")
            except (RuntimeError, BrokenPipeError, ValueError):
                pass
            self.proc.wait(timeout=30)


if __name__ == "__main__":
    if "--serve" not in sys.argv:
        sys.exit(__doc__)
    if "--cpus" in sys.argv:  # pin the process (all threads JAX starts) to these cores
        import os

        cpus = sys.argv[sys.argv.index("--cpus") + 1]
        os.sched_setaffinity(0, {int(c) for c in cpus.split(",")})
    if "--path" in sys.argv:
        isolate(sys.argv[sys.argv.index("--path") + 1])
    sys.exit(serve())
