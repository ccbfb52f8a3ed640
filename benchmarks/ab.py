"""A/B pairs of fpijax variants in one run: XLA flags, engine edits, batch per device.

Each variant is a worker process (``timing_worker.py --serve``) with its own copy of the
package (the tree's ``fpijax``, with the variant's source edits applied) and its own
environment (``XLA_FLAGS``). All compile the same two_mass grid (plant.m2 0.5–2 kg, closed
forms) and horizon; their runs then alternate round by round (the order rotates and reverses
every round), so that the load of a shared machine falls on all of them alike. Reported per
variant: best wall and CPU-time cycles/s, the median of the per-round ratios to the first
variant, kernels (fusions) per cycle and XLA's flops and bytes per point-cycle, compile
seconds, and the largest relative difference of its summaries from the first variant's
(performance changes must keep every number).

    python benchmarks/ab.py                         # the default candidate list
    python benchmarks/ab.py --variants base vw512 --devices 2 --rounds 8
    python benchmarks/ab.py --list
    python benchmarks/ab.py --check                 # every variant's edits apply to the tree

A variant's edits are exact text replacements; when the source moves on, ``--check`` names
the ones that no longer apply (remove them, or rewrite them for the new source).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import timing_worker  # noqa: E402


def xla_flags(flags: str, note: str = "") -> dict:
    """A variant that only sets XLA_FLAGS; its doc is the flags and the note."""
    return {
        "doc": f"XLA_FLAGS={flags}" + (f" ({note})" if note else ""),
        "env": {"XLA_FLAGS": flags},
    }


#: name → {"doc", "env" (extra environment), "edits" [(file, old, new)], "batch" override}.
VARIANTS: dict[str, dict] = {
    "base": {"doc": "the tree as it is"},
    "vw512": xla_flags("--xla_cpu_prefer_vector_width=512", "XLA's default is 256 bits"),
    "eigen_single": xla_flags("--xla_cpu_multi_thread_eigen=false", "no intra-op thread pool"),
    "concurrency_scheduler": xla_flags("--xla_cpu_enable_concurrency_optimized_scheduler=true"),
    "thunks_off": xla_flags("--xla_cpu_use_thunk_runtime=false", "the flag is still parsed"),
    "no_fusion_emitters": xla_flags(
        "--xla_cpu_use_fusion_emitters=false", "the older loop emitter"
    ),
    "fastdiv": xla_flags(
        "--xla_cpu_enable_fast_math=true --xla_cpu_fast_math_honor_nans=true "
        "--xla_cpu_fast_math_honor_infs=true --xla_cpu_fast_math_honor_functions=true "
        "--xla_cpu_fast_math_honor_division=false",
        "NaNs, infinities and functions honoured, division not: x/m may become x*(1/m)",
    ),
    "noynn": xla_flags("--xla_cpu_experimental_ynn_fusion_type=", "no YNNPACK reduction fusions"),
    "tiling": xla_flags("--xla_cpu_experimental_enable_tiling_propagation=true"),
    "unroll2": {
        "doc": "lax.scan over cycles with unroll=2",
        "edits": [
            (
                "fpijax/_loop.py",
                "jax.lax.scan(step, carry0, jnp.arange(static.n_cycles))",
                "jax.lax.scan(step, carry0, jnp.arange(static.n_cycles), unroll=2)",
            )
        ],
    },
    "recip_mass": {
        "doc": "two_mass vector field multiplies by 1/m1, 1/m2 (hoisted out of the loop) "
        "instead of dividing (changes rounding by an ulp per operation)",
        "edits": [
            (
                "fpijax/plants/two_mass.py",
                "    return (v1, v2, (force - f1) / p.m1, (f1 - p.k2 * d2 - p.b2 * v2) / p.m2)",
                "    return (v1, v2, (force - f1) * (1.0 / p.m1), "
                "(f1 - p.k2 * d2 - p.b2 * v2) * (1.0 / p.m2))",
            )
        ],
    },
    "recip_keep": {
        "doc": "two_mass vector field multiplies by hoisted 1/m1, 1/m2 and marks each acceleration "
        "as kept (a sum over a broadcast pair, which XLA materialises once)",
        "edits": [
            (
                "fpijax/plants/two_mass.py",
                "    return (v1, v2, (force - f1) / p.m1, (f1 - p.k2 * d2 - p.b2 * v2) / p.m2)",
                "    keep = lambda a: jnp.sum(jnp.broadcast_to(a, (2,) + jnp.shape(a)) * "
                "jnp.array([1.0, 0.0]).reshape((2,) + (1,) * jnp.ndim(a)), axis=0)\n"
                "    return (v1, v2, keep((force - f1) * (1.0 / p.m1)), "
                "keep((f1 - p.k2 * d2 - p.b2 * v2) * (1.0 / p.m2)))",
            )
        ],
    },
    "keep_only": {
        "doc": "control for recip_keep: the kept-pair marks on the divided accelerations",
        "edits": [
            (
                "fpijax/plants/two_mass.py",
                "    return (v1, v2, (force - f1) / p.m1, (f1 - p.k2 * d2 - p.b2 * v2) / p.m2)",
                "    keep = lambda a: jnp.sum(jnp.broadcast_to(a, (2,) + jnp.shape(a)) * "
                "jnp.array([1.0, 0.0]).reshape((2,) + (1,) * jnp.ndim(a)), axis=0)\n"
                "    return (v1, v2, keep((force - f1) / p.m1), "
                "keep((f1 - p.k2 * d2 - p.b2 * v2) / p.m2))",
            )
        ],
    },
    "keep_asin": {
        "doc": "each angle coordinate (arcsin polynomial) divided by a runtime 1 = D/D: XLA never "
        "duplicates a division, so the polynomial is computed once instead of in every consumer",
        "edits": [
            (
                "fpijax/_metrics.py",
                "    return asin(x / D), overflowed\n",
                "    return asin(x / D) / (D / D), overflowed\n",
            )
        ],
    },
    "keep_sin": {
        "doc": "the deformation's sine divided by a runtime 1 = D/D (computed once)",
        "edits": [
            (
                "fpijax/laws/rotation.py",
                "    return D * sin(theta_def_prev + lam * (theta_des - theta_real_prev))\n",
                "    return D * sin(theta_def_prev + lam * (theta_des - theta_real_prev)) "
                "/ (D / D)\n",
            )
        ],
    },
    "stack_acc": {
        "doc": "two_mass vector field divides both forces by both masses in one (2,) division, "
        "so that one kernel per RK4 stage holds both accelerations",
        "edits": [
            (
                "fpijax/plants/two_mass.py",
                "    return (v1, v2, (force - f1) / p.m1, (f1 - p.k2 * d2 - p.b2 * v2) / p.m2)",
                "    acc = jnp.stack([force - f1, f1 - p.k2 * d2 - p.b2 * v2]) "
                "/ jnp.stack([p.m1, p.m2])\n"
                "    return (v1, v2, acc[0], acc[1])",
            ),
        ],
    },
    "once_force": {
        "doc": "the cycle's force Q = a + b r_def through computed_once (read by 16 RK4 stages)",
        "edits": [
            (
                "fpijax/_cycle.py",
                "    force = apply_need(need, r_def)\n",
                "    from fpijax._once import computed_once\n\n"
                "    force = computed_once(apply_need(need, r_def))\n",
            ),
        ],
    },
    "once_stages": {
        "doc": "each RK4 stage state x + c h k through computed_once",
        "edits": [
            (
                "fpijax/_rk4.py",
                "        k2 = f(tmap(lambda a, b: a + 0.5 * h * b, x, k1))\n"
                "        k3 = f(tmap(lambda a, b: a + 0.5 * h * b, x, k2))\n"
                "        k4 = f(tmap(lambda a, b: a + h * b, x, k3))\n",
                "        from fpijax._once import computed_once as o\n\n"
                "        k2 = f(tmap(lambda a, b: o(a + 0.5 * h * b), x, k1))\n"
                "        k3 = f(tmap(lambda a, b: o(a + 0.5 * h * b), x, k2))\n"
                "        k4 = f(tmap(lambda a, b: o(a + h * b), x, k3))\n",
            ),
        ],
    },
    "once_substeps": {
        "doc": "each RK4 substep's end state through computed_once",
        "edits": [
            (
                "fpijax/_rk4.py",
                "            lambda a, b1, b2, b3, b4: a + (h / 6.0) * "
                "(b1 + 2.0 * b2 + 2.0 * b3 + b4),",
                "            lambda a, b1, b2, b3, b4: __import__('fpijax._once', fromlist=['_'])."
                "computed_once("
                "a + (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4)),",
            ),
        ],
    },
    "once_spring_derivatives": {
        "doc": "two_mass closed forms: spring 1's F, F', F'' through computed_once",
        "edits": [
            (
                "fpijax/plants/two_mass.py",
                "    return f, df, ddf\n",
                "    return computed_once(f), computed_once(df), computed_once(ddf)\n",
            ),
        ],
    },
    "rk4_rolled": {
        "doc": "RK4 substeps as a rolled lax.scan (a while loop) instead of unrolled",
        "edits": [
            (
                "fpijax/_rk4.py",
                "unroll=substeps <= 8)",
                "unroll=1)",
            )
        ],
    },
    "rk4_states": {
        "doc": "RK4 combination from the stage states, (x2 + 2 x3 + x4 - x)/3 + h/6 k4, so that "
        "each stage's derivative has one consumer (changes rounding)",
        "edits": [
            (
                "fpijax/_rk4.py",
                """        k1 = f(x)
        k2 = f(tmap(lambda a, b: a + 0.5 * h * b, x, k1))
        k3 = f(tmap(lambda a, b: a + 0.5 * h * b, x, k2))
        k4 = f(tmap(lambda a, b: a + h * b, x, k3))
        new = tmap(
            lambda a, b1, b2, b3, b4: a + (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            x,
            k1,
            k2,
            k3,
            k4,
        )""",
                """        x2 = tmap(lambda a, b: a + 0.5 * h * b, x, f(x))
        x3 = tmap(lambda a, b: a + 0.5 * h * b, x, f(x2))
        x4 = tmap(lambda a, b: a + h * b, x, f(x3))
        k4 = f(x4)
        new = tmap(
            lambda a, s2, s3, s4, b4: (s2 + 2.0 * s3 + s4 - a) / 3.0 + (h / 6.0) * b4,
            x,
            x2,
            x3,
            x4,
            k4,
        )""",
            )
        ],
    },
    "no_together": {
        "doc": "a MIMO plant's RK4 stage without computed_together (one kernel per joint "
        "acceleration, each recomputing the trigonometry, M and det M; issue 29)",
        "edits": [("fpijax/_cycle.py", "    if static.plant.inputs > 1:\n", "    if False:\n")],
    },
    "arm2_cdiv": {
        "doc": "arm2's two accelerations by one complex division by det M (in place of "
        "computed_together's division by 1 + 0i after two real ones; issue 29)",
        "edits": [
            ("fpijax/_cycle.py", "    if static.plant.inputs > 1:\n", "    if False:\n"),
            (
                "fpijax/plants/arm2.py",
                "    return (w1, w2, (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det)",
                "    from jax import lax\n"
                "    acc = lax.complex(m22 * rhs1 - m12 * rhs2, m11 * rhs2 - m12 * rhs1) / "
                "lax.complex(det, 0.0 * det)\n"
                "    return (w1, w2, lax.real(acc), lax.imag(acc))",
            ),
        ],
    },
    "inv2x2": {
        "doc": "closed-form inverse of a 2 x 2 force-need matrix (arm2) instead of "
        "jnp.linalg.inv (LAPACK getrf + 2 trsm per cycle) — "
        "merged in de92be9 (applies to its parent's tree)",
        "edits": [
            (
                "fpijax/_lie.py",
                "    gain = jnp.linalg.inv(B)\n",
                "    if m == 2:\n"
                "        det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]\n"
                "        gain = jnp.stack([jnp.stack([B[1, 1], -B[0, 1]]), "
                "jnp.stack([-B[1, 0], B[0, 0]])]) / det\n"
                "    else:\n"
                "        gain = jnp.linalg.inv(B)\n",
            )
        ],
    },
    "ablate_metric_acc": {
        "doc": "ABLATION (changes the summaries): no sigma_d, sigma_q, phi accumulators",
        "ablation": True,
        "edits": [
            (
                "fpijax/_loop.py",
                "        sigma_d_sq=add(acc.sigma_d_sq, rec.sigma_d),\n"
                "        sigma_d_max=top(acc.sigma_d_max, rec.sigma_d),\n"
                "        sigma_q_sq=add(acc.sigma_q_sq, rec.sigma_q),\n"
                "        sigma_q_max=top(acc.sigma_q_max, rec.sigma_q),\n",
                "        sigma_d_sq=acc.sigma_d_sq,\n        sigma_d_max=acc.sigma_d_max,\n"
                "        sigma_q_sq=acc.sigma_q_sq,\n        sigma_q_max=acc.sigma_q_max,\n",
            ),
            (
                "fpijax/_loop.py",
                "        phi_max=top(acc.phi_max, rec.phi),\n",
                "        phi_max=acc.phi_max,\n",
            ),
        ],
    },
}
for _b in (1024, 2048, 8192):
    VARIANTS[f"batch{_b}"] = {"doc": f"{_b} points per device instead of 4096", "batch": _b}
#: plant → (swept key, grid); two_mass runs on its closed forms, the others on autodiff.
PLANTS = {
    "two_mass": ("plant.m2", (0.5, 2.0)),
    "duffing": ("plant.k3", (5.0, 20.0)),
    "arm2": ("plant.m2", (0.5, 2.0)),
    "bergman": ("plant.p3", (2.5e-5, 1.0e-4)),
}
DEFAULT = ["base", "vw512", "unroll2", "thunks_off", "batch2048", "batch8192"]


def resolve(name: str) -> dict:
    """A variant by name; ``a+b`` combines a and b (environments merged, XLA_FLAGS joined,
    edits applied in order)."""

    def part(p):
        if p.startswith("tree="):
            return {"doc": f"the package of {p[5:]}", "root": p[5:]}
        if p.startswith("git="):
            return {"doc": f"the package at commit {p[4:]}", "commit": p[4:]}
        return VARIANTS[p]

    parts = [part(p) for p in name.split("+")]
    out: dict = {"doc": " + ".join(p["doc"] for p in parts), "env": {}, "edits": []}
    for p in parts:
        for k, v in p.get("env", {}).items():
            out["env"][k] = f"{out['env'][k]} {v}" if k in out["env"] else v
        out["edits"] += p.get("edits", [])
        for key in ("batch", "root", "commit"):
            if key in p:
                out[key] = p[key]
    return out


def make_package(root: Path, edits, where: Path, commit: str | None = None) -> Path:
    """A copy of ``root``'s fpijax package (or of commit ``commit``'s) under ``where``, with
    ``edits`` applied."""
    if commit is not None:
        where.mkdir(parents=True)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, "fpijax"], check=True, capture_output=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    else:
        shutil.copytree(
            root / "fpijax", where / "fpijax", ignore=shutil.ignore_patterns("__pycache__")
        )
    for rel, old, new in edits or ():
        f = where / rel
        text = f.read_text()
        if text.count(old) != 1:
            raise RuntimeError(f"edit of {rel}: expected one occurrence of {old!r}")
        f.write_text(text.replace(old, new))
    return where


def stale(root: Path) -> dict[str, list[str]]:
    """Variants whose edits do not apply to ``root``'s source: name → the files that miss."""
    out = {}
    for name, v in VARIANTS.items():
        bad = [
            rel for rel, old, _ in v.get("edits", ()) if (root / rel).read_text().count(old) != 1
        ]
        if bad:
            out[name] = bad
    return out


def run(names, root, batch, devices, t_end, rounds, repeats, log, plant="two_mass") -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="fpijax-ab-"))
    workers: dict[str, timing_worker.Worker] = {}
    out = {
        "command": "python benchmarks/ab.py " + " ".join(sys.argv[1:]),
        "root": str(root),
        "devices": devices,
        "t_end": t_end,
        "plant": plant,
        "grid": f"{PLANTS[plant][0]} in linspace({PLANTS[plant][1]}, batch)"
        + (", closed forms" if plant == "two_mass" else ", autodiff"),
        "rounds": rounds,
        "repeats_per_round": repeats,
        "variants": {},
    }
    try:
        for name in names:
            v = resolve(name)
            pkg = make_package(
                Path(v.get("root", root)), v.get("edits"), tmp / str(len(workers)), v.get("commit")
            )
            workers[name] = timing_worker.Worker(pkg, pkg, env=v.get("env", {}))
            workers[name].ask(op="hello")
        sums = {}
        for name, w in workers.items():
            v = resolve(name)
            b = v.get("batch", batch) * devices
            reply = w.ask(
                op="prepare",
                id="x",
                config={"plant": {"type": plant}, "simulation": {"t_end": t_end}},
                key=PLANTS[plant][0],
                grid=list(PLANTS[plant][1]),
                batch=b,
                devices=devices,
                closed_form=plant == "two_mass",
            )
            hlo = w.ask(op="hlo", id="x")
            sums[name] = w.ask(op="summary", id="x", names=["sigma_d_max", "error_rms", "phi_max"])
            out["variants"][name] = {
                "doc": v["doc"],
                "env": v.get("env", {}),
                "edits": [e[0] for e in v.get("edits", [])],
                "batch": b,
                "cycles": reply["cycles"],
                "compile_seconds": reply["compile_seconds"],
                "fusions_per_cycle": hlo.get("fusions_per_cycle"),
                "copies_per_cycle": hlo.get("copies_per_cycle"),
                "divides_in_kernels_per_cycle": hlo.get("ops_in_fusions", {}).get("divide", 0),
                "sqrts_in_kernels_per_cycle": hlo.get("ops_in_fusions", {}).get("sqrt", 0),
                "xla_flops_per_point_cycle": hlo["cost"].get("flops", np.nan) * devices / b,
                "xla_bytes_per_point_cycle": hlo["cost"].get("bytes accessed", np.nan)
                * devices
                / b,
            }
            log(
                f"{name}: compiled in {reply['compile_seconds']:.2f} s, "
                f"{hlo.get('fusions_per_cycle')} fusions per cycle"
            )
        base = names[0]
        for name in names:  # same numbers (same batch only)
            if out["variants"][name]["batch"] != out["variants"][base]["batch"]:
                continue
            diff = 0.0
            for k in sums[base]:
                a, b = np.asarray(sums[name][k], float), np.asarray(sums[base][k], float)
                diff = max(diff, float(np.nanmax(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))))
            out["variants"][name]["summary_max_rel_diff_vs_first"] = diff
        wall = {n: [] for n in names}
        cpu = {n: [] for n in names}
        for r in range(rounds):
            order = names[r % len(names) :] + names[: r % len(names)]
            if r % 2:
                order = order[::-1]
            for name in order:
                reply = workers[name].ask(op="time", id="x", repeats=repeats)
                wall[name].append(min(reply["seconds"]))
                cpu[name].append(min(reply["cpu_seconds"]))
            log(
                f"round {r + 1}/{rounds}: "
                + ", ".join(f"{n} {wall[base][-1] / wall[n][-1]:.3f}" for n in names[1:])
            )
        for name in names:
            v = out["variants"][name]
            pc = v["batch"] * v["cycles"]
            ratios = [
                (pc / w) / (out["variants"][base]["batch"] * out["variants"][base]["cycles"] / wb)
                for w, wb in zip(wall[name], wall[base])
            ]
            cpu_ratios = [
                (pc / c) / (out["variants"][base]["batch"] * out["variants"][base]["cycles"] / cb)
                for c, cb in zip(cpu[name], cpu[base])
            ]
            v.update(
                {
                    "cycles_per_second": pc / min(wall[name]),
                    "cycles_per_cpu_second": pc / min(cpu[name]),
                    "ratio_vs_first_median_of_rounds": statistics.median(ratios),
                    "ratio_vs_first_per_round": ratios,
                    "cpu_ratio_vs_first_median_of_rounds": statistics.median(cpu_ratios),
                    "run_seconds": wall[name],
                    "cpu_seconds": cpu[name],
                }
            )
        return out
    finally:
        for w in workers.values():
            w.close()
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--variants", nargs="*", default=DEFAULT)
    parser.add_argument("--root", type=Path, default=ROOT, help="tree whose fpijax is copied")
    parser.add_argument("--batch", type=int, default=4096, help="points per device")
    parser.add_argument("--devices", type=int, default=1)
    parser.add_argument("--t-end", type=float, default=0.5)
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--plant", default="two_mass", choices=sorted(PLANTS))
    parser.add_argument("--list", action="store_true")
    parser.add_argument("--check", action="store_true", help="exit 1 if a variant's edit misses")
    args = parser.parse_args(argv)
    if args.check:
        bad = stale(args.root.resolve())
        for name, files in bad.items():
            print(f"{name}: edit does not apply to {', '.join(files)}", file=sys.stderr)
        print(f"{len(VARIANTS) - len(bad)} of {len(VARIANTS)} variants apply", file=sys.stderr)
        return 1 if bad else 0
    if args.list:
        for name, v in VARIANTS.items():
            print(f"{name:20s} {v['doc']}")
        return 0

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    out = run(
        args.variants,
        args.root.resolve(),
        args.batch,
        args.devices,
        args.t_end,
        args.rounds,
        args.repeats,
        log,
        args.plant,
    )
    out["wall_seconds"] = time.perf_counter() - t0
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
