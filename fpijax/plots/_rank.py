"""The figure of a :class:`~fpijax.RankResult`: the ratio per step and E10, E50 against
their thresholds, most significant parameter first."""

from __future__ import annotations

import textwrap

import numpy as np

from fpijax._result import draw
from fpijax.analysis._rank import BANDS, PRECISE, ROUGH, STEPS, RankResult, step_label

SHORT_BANDS = dict(zip(BANDS, ("precise", "moderate", "rough", "not measured")))
LOW = 1e-4  # E at or below it (none, or a negative excess) is drawn there, dotted
LABEL_CHARS = 12  # a tick label's lines are wrapped to this many characters


@draw.register(RankResult)
def plot_rank(result: RankResult, ax=None):
    """Two panels, most significant parameter first: the ratio per step (log bars; hatched
    where overflowed, ✕ where diverged, ○ where skipped; a model form's one measurement as
    one grey bar) and E10, E50 against their thresholds (with convergence, E∞ ± its error
    bar as black whiskers; borderline rows named so under their tick).

    **Arguments:**

    - `result`: the :class:`~fpijax.RankResult` to draw.
    - `ax`: a pair of axes, top and bottom (made if None).

    **Returns:**

    The pair of axes (top: σ_d ratio, dimensionless; bottom: elasticity E, dimensionless).
    """
    import matplotlib.pyplot as plt

    rows = result.rows
    labels = [tick_label(r) for r in rows]
    if ax is None:
        widest = max((len(line) for t in labels for line in t.split("\n")), default=8)
        per_row = max(0.9, 0.085 * widest + 0.25)  # inches: a label never reaches the next
        width = max(7.0, per_row * len(rows) + 3.5)
        _, ax = plt.subplots(2, 1, figsize=(width, 6.8), layout="constrained", sharex=True)
    top, bottom = ax
    _draw_ratios(top, rows, plt)
    plant, name = result.config.plant_type.name, result.config.name
    preset = "" if name == plant else f", preset '{name}'"
    top.set_title(f"{plant}{preset}: one parameter off the model at a time")
    _draw_elasticities(bottom, rows, plt)
    bottom.set_xticks(np.arange(len(rows)), labels, fontsize="small")
    return top, bottom


def tick_label(row) -> str:
    """A row's tick label: its name (a form's as ``form:`` and its plant type, wrapped at
    underscores), its band, and ``borderline`` where it is."""
    if row.form:
        name = row.key.removeprefix("model.type=")
        # break only after an underscore: "arm2_no_" / "coriolis", never inside a word
        wrapped = textwrap.wrap(name.replace("_", "_ "), LABEL_CHARS, break_long_words=False)
        lines = ["form:", *[w.replace("_ ", "_").replace(" ", "") for w in wrapped or [name]]]
    else:
        lines = [row.key.removeprefix("plant.")]
    lines.append(SHORT_BANDS[row.band])
    if row.borderline:
        lines.append("(borderline)")
    return "\n".join(lines)


def _draw_ratios(top, rows, plt) -> None:
    """The top panel: one bar per step of each parameter, one bar for a form."""
    x = np.arange(len(rows))
    width = 0.8 / len(STEPS)
    forms = [k for k, r in enumerate(rows) if r.form]
    for i, step in enumerate(STEPS):
        at = x + (i - (len(STEPS) - 1) / 2) * width
        colour = plt.cm.coolwarm(i / (len(STEPS) - 1))
        params = [k for k, r in enumerate(rows) if not r.form]
        shown = [rows[k].ratio[step] if rows[k].status[step] in ("measured", "overflowed")
                 else np.nan for k in params]
        bars = top.bar(at[params], shown, width, color=colour, label=step_label(step))
        for bar, k in zip(bars, params):
            bar.set_hatch("///" if rows[k].status[step] == "overflowed" else "")
        _status_markers(top, [rows[k] for k in params], at[params], step)
    if forms:
        first = STEPS[0]
        shown = [rows[k].ratio[first] if rows[k].status[first] in ("measured", "overflowed")
                 else np.nan for k in forms]
        bars = top.bar(x[forms], shown, 0.8 * 0.6, color="0.6",
                       label="model form (one run, no step)")
        for bar, k in zip(bars, forms):
            bar.set_hatch("///" if rows[k].status[first] == "overflowed" else "")
        _status_markers(top, [rows[k] for k in forms], x[forms], first)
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


def _status_markers(top, rows, at, step) -> None:
    """Diverged, skipped and floor-diverged steps: a marker on the floor line."""
    for status, marker in (("diverged", "x"), ("skipped", "o"), ("floor-diverged", "s")):
        hit = [k for k, r in enumerate(rows) if r.status[step] == status]
        if hit:
            top.plot(np.asarray(at)[hit], np.ones(len(hit)), ls="none", marker=marker, ms=7,
                     mfc="none" if marker != "x" else None,
                     color="C3" if status == "diverged" else "0.4")


def _draw_elasticities(bottom, rows, plt) -> None:
    """The bottom panel: E10 and E50 bars against the thresholds; E∞ ± bar where measured."""
    x = np.arange(len(rows))
    converged = any(r.convergence is not None for r in rows)
    for k, (name, colour) in enumerate((("E10", "C0"), ("E50", "C1"))):
        heights = np.array([getattr(r, name) for r in rows])
        at = x + (k - 0.5) * 0.35
        bars = bottom.bar(at, np.maximum(heights, LOW), 0.35, color=colour,
                          label=f"{name} (±{10 if name == 'E10' else 50} %)")
        for bar, h in zip(bars, heights):
            if np.isfinite(h) and h <= LOW:
                bar.set_hatch("..")
        missing = np.flatnonzero(~np.isfinite(heights))
        if missing.size:
            bottom.plot(at[missing], np.full(missing.size, LOW), "o", mfc="none",
                        color="0.4")
        if converged:
            _limits(bottom, rows, at, name)
    bottom.set_yscale("log")
    bottom.axhline(PRECISE, color="C3", lw=0.8, ls="--", label=f"E10 >= {PRECISE:g}: precise")
    bottom.axhline(ROUGH, color="C2", lw=0.8, ls="--", label=f"E50 < {ROUGH:g}: rough")
    handles, labels = bottom.get_legend_handles_labels()
    handles += [plt.Rectangle((0, 0), 1, 1, fc="white", ec="0.2", hatch=".."),
                plt.Line2D([], [], ls="none", marker="o", mfc="none", color="0.4")]
    labels += [f"E <= {LOW:g} (drawn at {LOW:g})", "not measured"]
    if any(r.borderline for r in rows):
        handles.append(plt.Line2D([], [], ls="none"))
        labels.append("(borderline): a threshold\nlies " + (
            "inside E∞ ± bar" if converged else "within 15 % of E;\nrank --convergence "
            "settles it"))
    bottom.set_ylabel("elasticity E of the mismatch")
    bottom.legend(handles, labels, fontsize="small", loc="upper left",
                  bbox_to_anchor=(1.01, 1.0))


def _limits(bottom, rows, at, name) -> None:
    """E∞ ± its error bar over each bar (a whisker clipped at LOW on the log axis)."""
    conv = [r.convergence for r in rows]
    limit = np.array([getattr(c, name) if c is not None else np.nan for c in conv])
    bar = np.array([getattr(c, f"{name}_bar") if c is not None else np.nan for c in conv])
    ok = np.isfinite(limit) & np.isfinite(bar) & (limit > LOW)
    if not ok.any():
        return
    lower = np.minimum(bar[ok], limit[ok] - LOW)  # a whisker below LOW would leave the axis
    label = "E∞ ± error bar (dt → 0)" if name == "E10" else None
    bottom.errorbar(at[ok], limit[ok], yerr=[lower, bar[ok]], fmt="_", color="k", ms=10,
                    capsize=3, lw=1.0, label=label)
