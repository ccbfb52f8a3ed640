"""The hand-vectorised C peer (``c_reference.c``): compiled on the fly, called via ctypes.

An independent implementation of the two-mass closed loop (SPEC §1–§4) written the way a
performance engineer writes it: structure of arrays, grid points in SIMD lanes
(``#pragma omp simd`` with glibc's vector ``asin``/``sin`` from libmvec), blocks of 64
points spread over cores by OpenMP, and

    gcc -O3 -march=native -mprefer-vector-width=512 -ffast-math -fno-finite-math-only

It imports nothing from ``fpijax``. The compiler is ``$CC``, else ``gcc``, else ``cc``;
where none works, :func:`unavailable` says why and the benchmark skips this peer.
Libraries are cached by a hash of the source and the flags (one per variant: friction or
not, RK4 substeps, response at the cycle start or averaged).

    python benchmarks/peers/c_reference.py --points 4096 --t-end 1 --threads 1
    python benchmarks/peers/c_reference.py --check        # SPEC §6 check values
"""

from __future__ import annotations

import argparse
import ctypes
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "c_reference.c"
FLAGS = (
    "-O3",
    "-march=native",
    "-mprefer-vector-width=512",
    "-ffast-math",
    "-fno-finite-math-only",
    "-fopenmp",
    "-fPIC",
)
# Linked apart, without -ffast-math: linking with it adds crtfastmath.o, whose constructor
# sets flush-to-zero for the whole process at load time (it broke hypothesis's subnormal
# floats in the same test process).
LINK = ("-shared", "-fopenmp")

PLANT_KEYS = ("m1", "m2", "k1", "k2", "kc", "k6", "eps", "l1", "l2", "b1", "b2")
PAPER_PLANT = dict(
    zip(PLANT_KEYS, (1.0, 1.0, 100.0, 100.0, 100.0, 1.0e12, 1.0e-4, 0.1, 0.1, 0.0, 0.0))
)
MODEL_KEYS = PLANT_KEYS[:9]
DEFAULT_SETTINGS: dict[str, object] = {
    "simulation.dt": 1.0e-3,
    "simulation.substeps": 4,
    "simulation.error_limit": 1.0,
    "simulation.t_skip": 0.0,
    "controller.Lambda": 20.0,
    "controller.lam": 0.5,
    "controller.D": 1.0e4,
    "controller.D_q": 1.0e3,
    "controller.start": 1,
    "controller.response": "average",
    "nominal.m": 5.0,
    "nominal.k": 500.0,
    "nominal.a": 0.01,
    "nominal.mu": 1.0e5,
    "nominal.x0": 1.0e-4,
    "nominal.v0": 0.0,
    "nominal.shift": 0.05,
}
NOMINAL_KEYS = ("m", "k", "a", "mu", "x0", "v0", "shift")
FLOAT_SUMMARIES = (
    "sigma_d_max",
    "sigma_d_rms",
    "sigma_q_max",
    "sigma_q_rms",
    "error_max",
    "error_rms",
    "force_max",
    "phi_max",
    "t_diverged",
)

_LIBS: dict[tuple, ctypes.CDLL] = {}
_REASON: list[str | None] = []


class CompilerUnavailable(RuntimeError):
    """No C compiler that builds the peer (the message says which were tried and why)."""


def compiler() -> str | None:
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _cache_dir() -> Path:
    d = Path(tempfile.gettempdir()) / f"fpijax-c-reference-{os.getuid()}"
    d.mkdir(mode=0o700, exist_ok=True)
    return d


def library(friction: bool = False, substeps: int = 4, response_start: bool = False):
    """The compiled peer for one variant (built once per source, flags and variant)."""
    key = (bool(friction), int(substeps), bool(response_start))
    if key in _LIBS:
        return _LIBS[key]
    cc = compiler()
    if cc is None:
        raise CompilerUnavailable("no C compiler found ($CC, gcc, cc)")
    defines = (
        f"-DFRICTION={int(friction)}",
        f"-DSUBSTEPS={int(substeps)}",
        f"-DRESPONSE_START={int(response_start)}",
    )
    src = SOURCE.read_bytes()
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    digest = hashlib.sha256(src + repr((cc, version, FLAGS, LINK, defines)).encode()).hexdigest()[
        :16
    ]
    out = _cache_dir() / f"c_reference-{digest}.so"
    if not out.exists():
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        obj = out.with_suffix(f".{os.getpid()}.o")
        for command in (
            [cc, *FLAGS, *defines, "-c", "-o", str(obj), str(SOURCE)],
            [cc, *LINK, "-o", str(tmp), str(obj), "-lm"],
        ):
            proc = subprocess.run(command, capture_output=True, text=True)
            if proc.returncode != 0:
                raise CompilerUnavailable(f"{cc} failed: {proc.stderr.strip()[-2000:]}")
        obj.unlink()
        os.replace(tmp, out)
    # Passive OpenMP threads: spinning workers would steal the cores of the JAX runs timed
    # after this peer in the same process (libgomp reads this when it starts).
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    lib = ctypes.CDLL(str(out))
    dp = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    ip = np.ctypeslib.ndpointer(np.int64, flags="C_CONTIGUOUS")
    lib.fpi_run.argtypes = [
        ctypes.c_int64,
        dp,
        dp,
        dp,
        dp,
        dp,
        ctypes.c_int64,
        ctypes.c_int,
        ctypes.c_int,
        dp,
        ip,
    ]
    lib.fpi_run.restype = ctypes.c_int
    lib.fpi_max_threads.restype = ctypes.c_int
    _LIBS[key] = lib
    lib.path = str(out)
    lib.command = " ".join(
        [cc, *FLAGS, *defines, "-c", SOURCE.name, "&&", cc, *LINK, "-o", out.name, "-lm"]
    )
    return lib


def unavailable() -> str | None:
    """None when the peer builds here, else why not (cached)."""
    if not _REASON:
        try:
            library()
            _REASON.append(None)
        except (CompilerUnavailable, OSError) as exc:
            _REASON.append(str(exc))
    return _REASON[0]


def kinematic_coefficients(lambdas) -> np.ndarray:
    """[c4, c3, c2, c1, c0] of s⁵ + c4 s⁴ + … + c0 = Π (s + Λ_i)."""
    poly = np.array([1.0])
    for lam in lambdas:
        poly = np.convolve(poly, [1.0, float(lam)])
    return poly[1:].copy()


def prepare(plant: dict, settings: dict | None = None):
    """(plant (11, P), model (9,), nominal (7,), c (5,), ctrl (7,), substeps, response)."""
    unknown = set(plant) - set(PLANT_KEYS)
    if unknown:
        raise ValueError(f"unknown plant keys {sorted(unknown)}")
    arrays = {k: np.atleast_1d(np.asarray(v, dtype=np.float64)) for k, v in plant.items()}
    sizes = {a.shape for a in arrays.values()}
    if len(sizes) > 1 or any(len(s) != 1 for s in sizes):
        raise ValueError("plant arrays must be 1-D and of equal length")
    P = next(iter(sizes))[0] if sizes else 1
    table = np.empty((len(PLANT_KEYS), P))
    for j, key in enumerate(PLANT_KEYS):
        table[j] = arrays.get(key, PAPER_PLANT[key])
    merged = dict(DEFAULT_SETTINGS)
    model = {k: PAPER_PLANT[k] for k in MODEL_KEYS}
    for key, value in (settings or {}).items():
        if key.startswith("model."):
            name = key.split(".", 1)[1]
            if name not in MODEL_KEYS:
                raise ValueError(f"{key}: the model form is frictionless")
            model[name] = float(value)
        elif key in merged:
            merged[key] = value
        else:
            raise ValueError(f"unknown setting {key!r}")
    lam = merged["controller.Lambda"]
    lambdas = [lam] * 5 if np.isscalar(lam) else list(lam)
    if len(lambdas) != 5:
        raise ValueError("controller.Lambda must be one value or a list of five")
    ctrl = np.array(
        [
            merged["simulation.dt"],
            merged["controller.lam"],
            merged["controller.D"],
            merged["controller.D_q"],
            merged["controller.start"],
            merged["simulation.error_limit"],
            merged["simulation.t_skip"],
        ],
        dtype=np.float64,
    )
    if merged["controller.response"] not in ("average", "start"):
        raise ValueError("controller.response must be 'average' or 'start'")
    return (
        np.ascontiguousarray(table),
        np.array([model[k] for k in MODEL_KEYS]),
        np.array([float(merged["nominal." + k]) for k in NOMINAL_KEYS]),
        kinematic_coefficients(lambdas),
        ctrl,
        int(merged["simulation.substeps"]),
        merged["controller.response"] == "start",
    )


def simulate(
    plant: dict,
    t_end: float,
    adaptive: bool = True,
    *,
    settings: dict | None = None,
    threads: int | None = None,
    friction: bool | None = None,
) -> dict[str, np.ndarray]:
    """Summaries of the grid ``plant`` (SPEC §1 keys → 1-D arrays of one length P).

    ``threads``: OpenMP threads (default: OpenMP's, i.e. OMP_NUM_THREADS or the cores).
    ``friction``: build with the exact plant's b1, b2 (default: when any is nonzero).
    Returns the SPEC §4 summaries as length-P arrays (t_diverged NaN where none).
    """
    table, model, nominal, c, ctrl, substeps, start = prepare(plant, settings)
    if friction is None:
        friction = bool(np.any(table[9:] != 0.0))
    elif not friction and np.any(table[9:] != 0.0):
        raise ValueError("friction=False with nonzero b1 or b2")
    lib = library(friction, substeps, start)
    P = table.shape[1]
    n_cycles = int(round(t_end / ctrl[0]))
    fout = np.empty((len(FLOAT_SUMMARIES), P))
    iout = np.zeros((2, P), dtype=np.int64)
    threads = int(threads) if threads else int(lib.fpi_max_threads())
    lib.fpi_run(
        P, table, model, nominal, c, ctrl, n_cycles, int(bool(adaptive)), threads, fout, iout
    )
    out = {k: fout[j].copy() for j, k in enumerate(FLOAT_SUMMARIES)}
    out["overflow"] = iout[0].copy()
    out["diverged"] = iout[1].astype(bool)
    return out


def time_grid(points: int, t_end: float, threads: int, repeats: int = 3) -> dict:
    """Best of ``repeats`` runs on plant.m2 = linspace(0.5, 2, points), frictionless."""
    grid = {"m2": np.linspace(0.5, 2.0, points)}
    simulate(grid, 0.01, threads=threads)  # load and warm
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(grid, t_end, threads=threads)
        runs.append(time.perf_counter() - t0)
    cycles = int(round(t_end / 1e-3))
    return {
        "points": points,
        "cycles": cycles,
        "threads": threads,
        "run_seconds": runs,
        "cycles_per_second": points * cycles / min(runs),
    }


CHECK = (  # SPEC §6, t_end 3 s
    ({"m2": 1.5}, True, (2.607012e-3, 2.607036e-4, 1.093217e-5, 5.182553, 1.167289e-3)),
    ({"m2": 1.5}, False, (2.572867e-3, 2.572891e-4, 4.124850e-5, 5.179905, 0.0)),
    ({"b1": 0.3, "b2": 0.2}, True, (1.918186e-4, 1.918210e-5, 1.433695e-5, 6.102602, 1.959373e-2)),
)


def run_check() -> bool:
    names = ("sigma_d_max", "sigma_q_max", "error_max", "force_max", "phi_max")
    ok = True
    for overrides, adaptive, expected in CHECK:
        out = simulate({k: np.full(3, v) for k, v in overrides.items()}, 3.0, adaptive)
        dev = max(abs(out[n][0] - e) / (abs(e) if e else 1.0) for n, e in zip(names, expected))
        ok &= dev <= 1e-6 and not out["diverged"].any() and not out["overflow"].any()
        print(f"{overrides} adaptive={adaptive}: max rel dev vs SPEC {dev:.2e}", file=sys.stderr)
    return bool(ok)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=4096)
    parser.add_argument("--t-end", type=float, default=1.0)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args(argv)
    reason = unavailable()
    if reason:
        print(f"C peer skipped: {reason}", file=sys.stderr)
        return 0 if not args.check else 1
    if args.check:
        return 0 if run_check() else 1
    threads = args.threads or library().fpi_max_threads()
    result = time_grid(args.points, args.t_end, threads, args.repeats)
    result["command"] = library().command
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
