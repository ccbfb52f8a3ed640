"""The figure of a :class:`~fpijax.RankResult`: the ratio per step and E10, E50 against
their thresholds, most significant parameter first."""

from __future__ import annotations

import numpy as np

from fpijax._result import draw
from fpijax.analysis._rank import BANDS, PRECISE, ROUGH, STEPS, RankResult, step_label


@draw.register(RankResult)
def plot_rank(result: RankResult, ax=None):
    """Two panels, most significant parameter first: the ratio per step (log bars; hatched
    where overflowed, ✕ where diverged, ○ where skipped) and E10, E50 against their
    thresholds.

    **Arguments:**

    - `result`: the :class:`~fpijax.RankResult` to draw.
    - `ax`: a pair of axes, top and bottom (made if None).

    **Returns:**

    The pair of axes (top: σ_d ratio, dimensionless; bottom: elasticity E, dimensionless).
    """
    import matplotlib.pyplot as plt

    rows = result.rows
    if ax is None:
        width = max(7.0, 0.9 * len(rows) + 3.5)
        _, ax = plt.subplots(2, 1, figsize=(width, 6.4), layout="constrained", sharex=True)
    top, bottom = ax
    x = np.arange(len(rows))
    width = 0.8 / len(STEPS)
    for i, step in enumerate(STEPS):
        at = x + (i - (len(STEPS) - 1) / 2) * width
        colour = plt.cm.coolwarm(i / (len(STEPS) - 1))
        shown = [r.ratio[step] if r.status[step] in ("measured", "overflowed") else np.nan
                 for r in rows]
        hatch = ["///" if r.status[step] == "overflowed" else "" for r in rows]
        bars = top.bar(at, shown, width, color=colour, label=step_label(step))
        for bar, h in zip(bars, hatch):
            bar.set_hatch(h)
        for status, marker in (("diverged", "x"), ("skipped", "o"), ("floor-diverged", "s")):
            hit = [k for k, r in enumerate(rows) if r.status[step] == status]
            if hit:
                top.plot(at[hit], np.ones(len(hit)), ls="none", marker=marker, ms=7,
                         mfc="none" if marker != "x" else None,
                         color="C3" if status == "diverged" else "0.4")
    top.set_yscale("log")
    top.axhline(1.0, color="k", lw=0.8, ls=":")
    top.set_ylabel("σ_d ratio over the floor")
    handles, labels = top.get_legend_handles_labels()
    extra = [
        (plt.Line2D([], [], color="k", lw=0.8, ls=":"), "1 = exact-model floor"),
        (plt.Rectangle((0, 0), 1, 1, fc="white", ec="0.2", hatch="///"),
         "overflowed: a bound"),
        (plt.Line2D([], [], ls="none", marker="x", color="C3"), "diverged (on the floor line)"),
        (plt.Line2D([], [], ls="none", marker="o", mfc="none", color="0.4"),
         "skipped: outside the range"),
    ]
    top.legend(handles + [h for h, _ in extra], labels + [t for _, t in extra],
               fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    top.set_title(f"{result.config.plant_type.name}: one parameter off the model at a time")
    low = 1e-4  # E at or below it (none, or a negative excess) is drawn there, dotted
    for k, (name, colour) in enumerate((("E10", "C0"), ("E50", "C1"))):
        heights = np.array([getattr(r, name) for r in rows])
        at = x + (k - 0.5) * 0.35
        bars = bottom.bar(at, np.maximum(heights, low), 0.35, color=colour,
                          label=f"{name} (±{10 if name == 'E10' else 50} %)")
        for bar, h in zip(bars, heights):
            if np.isfinite(h) and h <= low:
                bar.set_hatch("..")
        missing = np.flatnonzero(~np.isfinite(heights))
        if missing.size:
            bottom.plot(at[missing], np.full(missing.size, low), "o", mfc="none",
                        color="0.4")
    bottom.set_yscale("log")
    bottom.axhline(PRECISE, color="C3", lw=0.8, ls="--", label=f"E10 >= {PRECISE:g}: precise")
    bottom.axhline(ROUGH, color="C2", lw=0.8, ls="--", label=f"E50 < {ROUGH:g}: rough")
    handles, labels = bottom.get_legend_handles_labels()
    handles += [plt.Rectangle((0, 0), 1, 1, fc="white", ec="0.2", hatch=".."),
                plt.Line2D([], [], ls="none", marker="o", mfc="none", color="0.4")]
    labels += [f"E <= {low:g} (drawn at {low:g})", "not measured"]
    bottom.set_ylabel("elasticity E of the mismatch")
    short = dict(zip(BANDS, ("precise", "moderate", "rough", "not measured")))
    bottom.set_xticks(x, [f"{r.key.removeprefix('plant.')}\n{short[r.band]}"
                          for r in rows], fontsize="small")
    bottom.legend(handles, labels, fontsize="small", loc="upper left",
                  bbox_to_anchor=(1.01, 1.0))
    return top, bottom
