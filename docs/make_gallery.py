"""Regenerate the README's figures (docs/m2_map.png, docs/gallery/*.png) and print, as JSON,
the numbers the README quotes about them, so that every number is re-measured with them.

    python docs/make_gallery.py            # writes into docs/, results into a temp folder
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import fpijax  # noqa: E402

DOCS = Path(__file__).resolve().parent
MAPS = {
    "two_mass": "sweeps/m2_kc.yaml",
    "duffing": "sweeps/duffing_m_k3.yaml",
    "arm2": "sweeps/arm2_m2_a2.yaml",
    "bergman": "sweeps/bergman_p3_p2.yaml",
}
RANKINGS = {
    "two_mass": ("sweeps/m2.yaml", {"plant.m2": 1.5}),
    "duffing": ("sweeps/duffing.yaml", {}),
    "arm2": ("sweeps/arm2.yaml", {}),
    "bergman": ("sweeps/bergman.yaml", {}),
}


def counts(result) -> dict:
    s = result.summary
    return {
        "points": int(np.size(s["diverged"])),
        "diverged": int(np.sum(s["diverged"])),
        "overflowed": int(np.sum(np.asarray(s["overflow"]) > 0)),
        "overflowed_not_diverged": int(np.sum((np.asarray(s["overflow"]) > 0) & ~s["diverged"])),
        "start_failed": int(np.sum(s.get("start_failed", False))),
    }


def main() -> None:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        m2 = fpijax.sweep("sweeps/m2.yaml")
        m2.save(Path(tmp) / "m2")
        shutil.copy(Path(tmp) / "m2" / "map.png", DOCS / "m2_map.png")
        out["m2"] = {**counts(m2), "floor_sigma_d_max": m2.floor["sigma_d_max"],
                     "ratio_at_2kg": float(m2.sel(m2=2.0)["sigma_d_ratio"]),
                     "ratio_at_1.1kg": float(m2.sel(m2=1.1)["sigma_d_ratio"])}
        for plant, preset in MAPS.items():
            result = fpijax.sweep(preset)
            drawn = result.plot("sigma_d_ratio")
            fig = getattr(drawn, "figure", drawn)
            fig.savefig(DOCS / "gallery" / f"{plant}_map.png", dpi=100)
            plt.close(fig)
            out[plant] = counts(result)
            if plant == "arm2":  # the cells the README quotes
                out[plant]["a2_1.1_m2_1"] = float(result.sel(m2=1.0, a2=1.1)["sigma_d_max"])
                out[plant]["a2_1_m2_1.17"] = float(result.sel(m2=1.17, a2=1.0)["sigma_d_max"])
        for plant, (preset, overrides) in RANKINGS.items():
            sens = fpijax.sensitivity(preset, **overrides)
            fig = sens.plot()
            fig.savefig(DOCS / "gallery" / f"{plant}_sensitivity.png", dpi=100)
            plt.close(fig)
            out[f"{plant}_sensitivity"] = {
                name: sens.ranking(name)[:5] for name in ("sigma_d_rms", "error_rms")
            }
    print(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
