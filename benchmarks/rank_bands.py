"""Do `fpijax rank`'s bands hold when the numerical settings change? For every shipped
plant's rank preset, the rank at the preset's dt, dt/2 and 2·dt, and at 10·D; prints JSON
(per plant and parameter: band, E10, E50 and the ±10 % ratio at each setting, and the flips)
and a Markdown table. A flip is reported, never tuned away.

    python benchmarks/rank_bands.py [--plants two_mass duffing] [--t-end 10]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import fpijax

PRESETS = {
    "two_mass": "sweeps/exact.yaml",
    "duffing": "sweeps/duffing.yaml",
    "arm2": "sweeps/arm2.yaml",
    "bergman": "sweeps/bergman.yaml",
}


def settings(config) -> dict[str, dict]:
    dt, D = config.simulation.dt, config.controller.D
    return {
        "dt x1": {},
        "dt x0.5": {"simulation.dt": dt / 2},
        "dt x2": {"simulation.dt": dt * 2},
        "D x10": {"controller.D": D * 10},
    }


def study(plant: str, t_end: float | None) -> dict:
    base = {"simulation.t_end": t_end} if t_end else {}
    config = fpijax.load_config(PRESETS[plant], base)
    out = {}
    for label, overrides in settings(config).items():
        start = time.perf_counter()
        result = fpijax.rank(PRESETS[plant], **{**base, **overrides})
        out[label] = {
            "seconds": round(time.perf_counter() - start, 2),
            "rows": {
                r.key: {
                    "band": r.band,
                    "E10": r.E10,
                    "E50": r.E50,
                    "ratio_10": float(np.nanmax([r.ratio[-0.1], r.ratio[0.1], np.nan])),
                    "statuses": sorted(set(r.status.values())),
                }
                for r in result.rows
            },
        }
    keys = list(out["dt x1"]["rows"])
    flips = {
        k: {label: out[label]["rows"][k]["band"] for label in out}
        for k in keys
        if len({out[label]["rows"][k]["band"] for label in out}) > 1
    }
    return {"preset": PRESETS[plant], "settings": out, "flips": flips}


def markdown(results: dict) -> str:
    lines = [
        "| plant | parameter | band at dt ×1 / ×0.5 / ×2 / D ×10 | E10 | ratio ±10 % |",
        "|---|---|---|---|---|",
    ]
    for plant, res in results.items():
        labels = list(res["settings"])
        for key in res["settings"]["dt x1"]["rows"]:
            rows = [res["settings"][lab]["rows"][key] for lab in labels]
            bands = [r["band"] for r in rows]
            band = bands[0] if len(set(bands)) == 1 else " / ".join(bands) + " **(flip)**"
            e10 = " / ".join(f"{r['E10']:.3g}" for r in rows)
            ratio = " / ".join(f"{r['ratio_10']:.3g}" for r in rows)
            lines.append(f"| {plant} | {key.removeprefix('plant.')} | {band} | {e10} | {ratio} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="*", default=list(PRESETS))
    parser.add_argument("--t-end", type=float, default=None, help="override the presets' t_end")
    args = parser.parse_args()
    results = {p: study(p, args.t_end) for p in args.plants}
    print(json.dumps(results, indent=1, default=float))
    print(markdown(results))


if __name__ == "__main__":
    main()
