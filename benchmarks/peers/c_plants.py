"""The hand-vectorised C peers of the other shipped plants: duffing, arm2 and bergman.

Each is a C file here (``c_duffing.c``, ``c_bergman.c`` on ``scalar_loop.h``; ``c_arm2.c``)
written like ``c_reference.c`` (the two_mass peer): structure of arrays, grid points in
SIMD lanes with glibc's libmvec, blocks of 64 points over cores with OpenMP, and the same
flags (:data:`c_reference.FLAGS`), compiled on the fly and called through ctypes. It
imports nothing from ``fpijax``: each plant's defaults (parameters, nominal, controller,
simulation) are written out below from the plant's documentation, and the nominal's
derivatives come from their closed forms in NumPy (shared by all points, as in fpijax).

    python benchmarks/peers/c_plants.py arm2 --points 4096 --t-end 1 --threads 1
"""

from __future__ import annotations

import argparse
import ctypes
import hashlib
import json
import subprocess
import sys
import time
from math import comb, factorial
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import c_reference  # noqa: E402  (the compiler, flags and library cache)

FLOAT_SUMMARIES = c_reference.FLOAT_SUMMARIES


def _sine(p, order, t):
    """offset + amplitude·sin(omega·t + phase) and its derivatives, shape (n, order+1, m)."""
    amp, om, ph, off = (np.atleast_1d(np.asarray(p[k], float))
                        for k in ("amplitude", "omega", "phase", "offset"))
    angle = om[None, :] * t[:, None] + ph[None, :]
    s, c = np.sin(angle), np.cos(angle)
    cycle = (s, c, -s, -c)
    out = [off[None, :] + amp[None, :] * s]
    scale = amp
    for j in range(1, order + 1):
        scale = scale * om
        out.append(scale[None, :] * cycle[j % 4])
    return np.stack(out, axis=1)


def _approach(p, order, t):
    """target + (start − target)·e^(−x)·Σ_{k≤r} x^k/k!, x = t/tau, and its derivatives.

    d/dx [e^(−x) Σ_{k≤r} x^k/k!] = −e^(−x) x^r/r!; the higher derivatives of e^(−x)·x^r/r!
    by the product rule, term by term."""
    x = t / p["tau"]
    base = np.exp(-x) * sum(x**k / factorial(k) for k in range(order + 1))
    out = [p["target"] + (p["start"] - p["target"]) * base]
    # d^j/dx^j of −e^(−x) x^r/r! = −e^(−x) Σ_i C(j−1, i) (−1)^(j−1−i) x^(r−i)/(r−i)!
    for j in range(1, order + 1):
        total = np.zeros_like(x)
        for i in range(j):
            if order - i < 0:
                continue
            coef = comb(j - 1, i) * (-1.0) ** (j - 1 - i)
            total = total + coef * x ** (order - i) / factorial(order - i)
        out.append((p["start"] - p["target"]) * (-np.exp(-x) * total) / p["tau"] ** j)
    return np.stack(out, axis=1)[:, :, None]


#: plant → its peer: source, parameter keys and defaults (in the C file's order), relative
#: order, inputs, the nominal's closed form and defaults, controller and simulation defaults.
PLANTS = {
    "duffing": {
        "source": "c_duffing.c",
        "params": {"m": 1.0, "b": 0.1, "k": 1.0, "k3": 10.0},
        "order": 2, "inputs": 1,
        "nominal": (_sine, {"amplitude": 1.0, "omega": 1.0, "phase": 0.0, "offset": 0.0}),
        "controller": {"Lambda": 5.0, "lam": 0.5, "D": 100.0, "D_q": 1000.0, "start": 1},
        "simulation": {"dt": 1e-3, "substeps": 4, "error_limit": 10.0, "t_skip": 0.0},
    },
    "arm2": {
        "source": "c_arm2.c",
        "params": {"m1": 1.0, "m2": 1.0, "a1": 1.0, "a2": 1.0, "g": 9.81, "b1": 0.0,
                   "b2": 0.0},
        "order": 2, "inputs": 2,
        "nominal": (_sine, {"amplitude": [0.5, 0.8], "omega": [1.0, 1.5], "phase": [0.0, 0.0],
                            "offset": [0.3, 0.5]}),
        "controller": {"Lambda": 10.0, "lam": 0.5, "D": 100.0, "D_q": 3000.0, "start": 1},
        "simulation": {"dt": 1e-3, "substeps": 4, "error_limit": 10.0, "t_skip": 0.0},
    },
    "bergman": {
        "source": "c_bergman.c",
        "params": {"p1": 0.028735, "p2": 0.028344, "p3": 5.035e-5, "n": 0.0926, "VI": 12000.0,
                   "Gb": 140.0, "Ib": 15.0, "w": 1.0, "meal_tau": 20.0},
        "order": 3, "inputs": 1,
        "nominal": (_approach, {"start": 140.0, "target": 100.0, "tau": 30.0}),
        "controller": {"Lambda": 0.05, "lam": 0.5, "D": 1.0, "D_q": 1.0e7, "start": 1},
        "simulation": {"dt": 1.0, "substeps": 4, "error_limit": 200.0, "t_skip": 0.0},
    },
}

_LIBS: dict[tuple, ctypes.CDLL] = {}


def library(plant: str, substeps: int = 4):
    """The compiled peer of ``plant`` (built once per source, flags and substeps)."""
    key = (plant, int(substeps))
    if key in _LIBS:
        return _LIBS[key]
    cc = c_reference.compiler()
    if cc is None:
        raise c_reference.CompilerUnavailable("no C compiler found ($CC, gcc, cc)")
    source = HERE / PLANTS[plant]["source"]
    defines = (f"-DSUBSTEPS={int(substeps)}",)
    text = source.read_bytes() + (HERE / "scalar_loop.h").read_bytes()
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    flags = c_reference.FLAGS
    digest = hashlib.sha256(
        text + repr((cc, version, flags, c_reference.LINK, defines)).encode()
    ).hexdigest()[:16]
    out = c_reference._cache_dir() / f"c_{plant}-{digest}.so"
    if not out.exists():
        tmp = out.with_suffix(f".{id(out)}.tmp")
        obj = out.with_suffix(f".{id(out)}.o")
        for command in (
            [cc, *flags, *defines, "-I", str(HERE), "-c", "-o", str(obj), str(source)],
            [cc, *c_reference.LINK, "-o", str(tmp), str(obj), "-lm"],
        ):
            proc = subprocess.run(command, capture_output=True, text=True)
            if proc.returncode != 0:
                raise c_reference.CompilerUnavailable(
                    f"{cc} failed: {proc.stderr.strip()[-2000:]}"
                )
        obj.unlink()
        tmp.replace(out)
    import os

    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    lib = ctypes.CDLL(str(out))
    dp = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    ip = np.ctypeslib.ndpointer(np.int64, flags="C_CONTIGUOUS")
    lib.fpi_run.argtypes = [ctypes.c_int64, dp, dp, dp, dp, dp, ctypes.c_int64, ctypes.c_int,
                            ctypes.c_int, dp, ip]
    lib.fpi_run.restype = ctypes.c_int
    lib.fpi_max_threads.restype = ctypes.c_int
    lib.command = " ".join([cc, *flags, *defines, "-c", source.name, "&&", cc,
                            *c_reference.LINK, "-o", out.name, "-lm"])
    _LIBS[key] = lib
    return lib


def unavailable(plant: str = "duffing") -> str | None:
    """None when the peer of ``plant`` builds here, else why not."""
    try:
        library(plant)
        return None
    except (c_reference.CompilerUnavailable, OSError) as exc:
        return str(exc)


def simulate(plant: str, grid: dict, t_end: float, adaptive: bool = True, *,
             settings: dict | None = None, threads: int | None = None) -> dict:
    """Summaries of ``plant`` over the grid ``grid`` (parameter → 1-D arrays of one length).

    ``settings``: ``controller.*``, ``simulation.*``, ``nominal.*`` and ``model.*`` keys over
    the plant's defaults. Returns the summaries as length-P arrays (t_diverged NaN where
    none; overflow and overflow_q counts, diverged flags).
    """
    spec = PLANTS[plant]
    keys = list(spec["params"])
    arrays = {k: np.atleast_1d(np.asarray(v, float)) for k, v in grid.items()}
    unknown = set(arrays) - set(keys)
    if unknown:
        raise ValueError(f"unknown {plant} keys {sorted(unknown)}")
    P = len(next(iter(arrays.values()))) if arrays else 1
    table = np.empty((len(keys), P))
    for j, k in enumerate(keys):
        table[j] = arrays.get(k, spec["params"][k])
    model = dict(spec["params"])
    ctrl = dict(spec["controller"])
    sim = dict(spec["simulation"])
    nom_fn, nom = spec["nominal"][0], dict(spec["nominal"][1])
    for key, value in (settings or {}).items():
        section, name = key.split(".", 1)
        target = {"model": model, "controller": ctrl, "simulation": sim, "nominal": nom}[section]
        if name not in target:
            raise ValueError(f"unknown setting {key!r}")
        target[name] = value
    r = spec["order"]
    n_cycles = int(round(t_end / sim["dt"]))
    t = np.arange(n_cycles) * sim["dt"]
    nominal = np.ascontiguousarray(nom_fn(nom, r, t))  # (n, r + 1, m)
    if spec["inputs"] == 1:
        nominal = np.ascontiguousarray(nominal[:, :, 0])
    lam = ctrl["Lambda"]
    lambdas = [lam] * (r + 1) if np.isscalar(lam) else list(lam)
    c = c_reference.kinematic_coefficients(lambdas)
    control = np.array([sim["dt"], ctrl["lam"], ctrl["D"], ctrl["D_q"], ctrl["start"],
                        sim["error_limit"], sim["t_skip"]], float)
    lib = library(plant, sim["substeps"])
    fout = np.empty((len(FLOAT_SUMMARIES), P))
    iout = np.zeros((3, P), dtype=np.int64)
    threads = int(threads) if threads else int(lib.fpi_max_threads())
    lib.fpi_run(P, np.ascontiguousarray(table), np.array([model[k] for k in keys], float),
                nominal, c, control, n_cycles, int(bool(adaptive)), threads, fout, iout)
    out = {k: fout[j].copy() for j, k in enumerate(FLOAT_SUMMARIES)}
    out["overflow"] = iout[0].copy()
    out["diverged"] = iout[1].astype(bool)
    out["overflow_q"] = iout[2].copy()
    return out


def time_grid(plant: str, key: str, grid: tuple, points: int, t_end: float, threads: int,
              repeats: int = 3) -> dict:
    """Best of ``repeats`` runs over ``key`` = linspace(*grid, points)."""
    values = {key: np.linspace(grid[0], grid[1], points)}
    simulate(plant, values, t_end / 100, threads=threads)  # load and warm
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(plant, values, t_end, threads=threads)
        runs.append(time.perf_counter() - t0)
    cycles = int(round(t_end / PLANTS[plant]["simulation"]["dt"]))
    return {"plant": plant, "points": points, "cycles": cycles, "threads": threads,
            "run_seconds": runs, "cycles_per_second": points * cycles / min(runs)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("plant", choices=sorted(PLANTS))
    parser.add_argument("--key", help="the swept parameter (default: the plant's second)")
    parser.add_argument("--grid", type=float, nargs=2, default=None)
    parser.add_argument("--points", type=int, default=4096)
    parser.add_argument("--t-end", type=float, default=1.0)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    reason = unavailable(args.plant)
    if reason:
        print(f"C peer skipped: {reason}", file=sys.stderr)
        return 0
    spec = PLANTS[args.plant]
    key = args.key or list(spec["params"])[1]
    default = spec["params"][key]
    grid = args.grid or (0.5 * default, 2.0 * default)
    threads = args.threads or library(args.plant).fpi_max_threads()
    print(json.dumps(time_grid(args.plant, key, grid, args.points, args.t_end, threads,
                               args.repeats)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
