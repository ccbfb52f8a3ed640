"""Sweep maps for any plant: curves over one axis, a heatmap over two, and for a boolean
axis (``controller.adaptive: {values: [false, true]}``) one curve or marker per value.

What the maps read (SPEC §8): the significance **ratio**, ``sigma_d_ratio`` = max σ_d over
the max σ_d of the same point's exact-model run (plant = model), on a log axis with a line
at 1 ("indistinguishable from a perfect model"). σ_q's ratio joins it only where it adds
information: where σ_q/σ_d is not nearly one constant over the grid (it varies by more than
``ADDS_INFORMATION`` over the points that neither diverged nor overflowed); otherwise it
would repeat the σ_d map. The raw angles stay available by name
(``result.plot("sigma_d_max")``), with the exact-model floor of each point drawn beside
them; results without ratios (older ones) show the raw σ_d first.

Honest marks:

- Diverged points leave the curve (a heatmap masks them) and are red crosses.
- Points that overflowed (the deformed input hit its bound D in some cycle: saturated, not
  measured) are open orange circles; a heatmap's colour scale leaves them out.
- Points whose floor run diverged (their ratio is NaN) are grey triangles.
- Each legend counts its marks: "diverged (3)".
- A boolean axis is categorical: markers at false and true, or one curve per value over the
  other axis, never a line from false to true nor a two-row heatmap.
- The reference point is named with its value: "model's value (m2 = 1 kg)" for a plant
  parameter, "config's value (lam = 0.5)" for any other key.
- The tracking-error panel carries no "floor": a wrong model can track better than the
  exact one (a lighter m2 does). Where every axis is a plant parameter, a dotted line gives
  the exact model's own error, named so.

Axis labels carry the units the config declares for each key (``config.unit(key)``); the
summaries' units follow the plant (errors in its y unit, the input in its u unit, the
ratios dimensionless: "(-)"). Log axes are labelled at 1, 2 and 5 per decade, more densely
over short ranges, and with plain ticks under a factor 3 (see :func:`log_axis`).
"""

from __future__ import annotations

import math

import numpy as np

from fpijax.plots._common import (
    axes,
    legend,
    log_axis,
    log_ticks,
    number,
    per_time,
    pretty_unit,
    pyplot,
    with_unit,
)

# The default panels: the significance ratios and the tracking error. Results without the
# ratios fall back on RAW_MAP_SUMMARIES.
MAP_SUMMARIES = ("sigma_d_ratio", "sigma_q_ratio", "error_max")
RAW_MAP_SUMMARIES = ("sigma_d_max", "sigma_q_max", "error_max")
# σ_q joins the maps where σ_q/σ_d varies by more than this factor over the regular points.
ADDS_INFORMATION = 2.0

# Summary name → (label, which unit): "rad", or the plant's "y", "u" or "t" unit, "-" for a
# dimensionless ratio, "cycles" for a count.
LABELS = {
    "sigma_d_max": ("max $\\sigma_d$", "rad"),
    "sigma_d_rms": ("rms $\\sigma_d$", "rad"),
    "sigma_q_max": ("max $\\sigma_q$", "rad"),
    "sigma_q_rms": ("rms $\\sigma_q$", "rad"),
    "sigma_d_ratio": ("max $\\sigma_d$ / exact-model floor", "-"),
    "sigma_q_ratio": ("max $\\sigma_q$ / exact-model floor", "-"),
    "error_max": ("max $|e_0|$", "y"),
    "error_rms": ("rms $e_0$", "y"),
    "force_max": ("max $|u|$", "u"),
    "phi_max": ("max $|\\varphi|$", "rad"),
    "mismatch_max": ("max $|r_{real} - r_{def}|$", "r"),
    "mismatch_rel": ("max $|r_{real} - r_{def}|$ / max $|y_N^{(r)}|$", "-"),
    "overflow": ("overflow", "cycles"),
    "t_diverged": ("divergence time", "t"),
}
# The raw angle behind each ratio, and back.
RAW = {"sigma_d_ratio": "sigma_d_max", "sigma_q_ratio": "sigma_q_max"}
RATIO = {raw: ratio for ratio, raw in RAW.items()}
PERFECT_MODEL = "1 = indistinguishable from a perfect model"


def summary_label(name: str, config=None) -> str:
    """'max |e0| (mg/dL)': a summary's label with its unit for the config's plant."""
    text, which = LABELS.get(name, (name, ""))
    if which in ("y", "u", "t"):
        unit = config.plant_type.unit(which) if config is not None else ""
    elif which == "r":  # the unit of y^(r)
        plant = config.plant_type if config is not None else None
        unit = per_time(plant.unit("y"), plant.unit("t"), plant.order) if plant else ""
    else:
        unit = which
    return with_unit(text, unit)


def _unit(config, key: str) -> str:
    try:
        return config.unit(key) if config is not None else ""
    except (KeyError, AttributeError):
        return ""


def axis_label(axis, config=None) -> str:
    """'plant.m2 (kg)', or for a tied axis 'k = plant.k1 = plant.k2 (N/m)'."""
    name = axis.name if len(axis.keys) == 1 else f"{axis.name} = " + " = ".join(axis.keys)
    return with_unit(name, _unit(config, axis.keys[0]))


def is_boolean(config, key: str) -> bool:
    """Whether ``key`` is a boolean config key (its axis has coordinates 0 and 1)."""
    spec = getattr(config, "keys", {}).get(key) if config is not None else None
    return getattr(spec, "kind", None) == "bool"


def _categorical(result, axis) -> bool:
    return is_boolean(result.config, axis.keys[0])


def model_value(result, axis) -> float:
    """The approximate model's value of an axis: where the sweep is 'exact'.

    From the manifest when it has it; else from the config: ``model.X`` for ``plant.X``
    (0 for a plant-only parameter, which the model form lacks), the config's own value for
    any other key.
    """
    for entry in (getattr(result, "manifest", None) or {}).get("axes", []):
        if entry.get("name") == axis.name and entry.get("model_value") is not None:
            return float(entry["model_value"])
    config = result.config
    key = axis.keys[0]
    section, name = key.split(".", 1)
    if section == "plant":
        return float(config.model[name]) if name in config.model else 0.0
    value = config.get(key)
    return float(value[0]) if isinstance(value, (list, tuple)) else float(value)


def _is_plant_axis(axis) -> bool:
    return all(k.startswith("plant.") for k in axis.keys)


def _value_text(result, axis, value: float) -> str:
    """'m2 = 1 kg', 'b = 0 N s/m', 'adaptive = true'."""
    short = axis.name.split(".")[-1]
    if _categorical(result, axis):
        return f"{short} = {'true' if value else 'false'}"
    unit = pretty_unit(_unit(result.config, axis.keys[0]))
    return f"{short} = {number(value)} {unit}".rstrip()


def reference_label(result, *axes_) -> str:
    """What the marked point is, with its values: "model's value (m2 = 1 kg)" for plant
    parameters, "config's value (lam = 0.5)" for other keys."""
    plant = [_is_plant_axis(a) for a in axes_]
    what = "model's" if all(plant) else "config's" if not any(plant) else "model's/config's"
    values = ", ".join(_value_text(result, a, model_value(result, a)) for a in axes_)
    return f"{what} value{'s' if len(axes_) > 1 else ''} ({values})"


def _is_log_axis(values) -> bool:
    """A log axis for positive values spread over more than a factor 20, or spaced
    geometrically (``scale: log``) over more than a factor 3."""
    v = np.asarray(values, dtype=float)
    if v.size < 2 or not np.all(v > 0):
        return False
    ratio = v.max() / v.min()
    steps = np.diff(np.log(v))
    geometric = v.size > 2 and np.allclose(steps, steps[0], rtol=1e-6) and steps[0] != 0
    return bool(ratio > 20 or (geometric and ratio > 3))


def _linear_ticks(ax, which: str, values) -> None:
    """Scientific tick labels on a linear axis of very small or very large values."""
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v) & (v > 0)]
    if v.size and (v.max() < 1e-2 or v.max() >= 1e5):
        ax.ticklabel_format(axis=which, style="sci", scilimits=(-2, 4))


def _value_axis(ax, which: str, axis, result) -> None:
    """Scale and ticks of an axis that holds a sweep axis's values."""
    if _categorical(result, axis):
        getattr(ax, f"set_{which}ticks")([0.0, 1.0], ["false", "true"])
        getattr(ax, f"set_{which}lim")(-0.5, 1.5)
    elif _is_log_axis(axis.values):
        log_axis(ax, which, axis.values)
    else:
        _linear_ticks(ax, which, axis.values)


def _flags(summary, name: str, shape) -> np.ndarray:
    value = summary.get(name)
    if value is None:
        return np.zeros(shape, dtype=bool)
    return np.asarray(value) > 0


def _marks(summary, shape):
    """(diverged, overflowed and not diverged, floor run diverged and point not) masks."""
    diverged = _flags(summary, "diverged", shape)
    saturated = _flags(summary, "overflow", shape) & ~diverged
    floor_diverged = _flags(summary, "floor_diverged", shape) & ~diverged
    return diverged, saturated, floor_diverged


def _regular(summary, shape) -> np.ndarray:
    diverged, saturated, _ = _marks(summary, shape)
    return ~diverged & ~saturated


def significance_name(result, metric: str = "d") -> str:
    """The summary a map reads first for σ_``metric``: its ratio where the result has it,
    else the raw angle."""
    ratio = f"sigma_{metric}_ratio"
    return ratio if ratio in result.summary else f"sigma_{metric}_max"


def adds_information(result, first: str, second: str) -> bool:
    """Whether ``second`` tells more than ``first`` over the grid: their quotient varies by
    more than ADDS_INFORMATION over the points that neither diverged nor overflowed."""
    if first not in result.summary or second not in result.summary:
        return False
    a = np.asarray(result.summary[first], dtype=float)
    b = np.asarray(result.summary[second], dtype=float)
    ok = _regular(result.summary, a.shape) & np.isfinite(a) & np.isfinite(b) & (a > 0) & (b > 0)
    if ok.sum() < 2:
        return False
    q = np.log(b[ok] / a[ok])
    return bool(np.ptp(q) > math.log(ADDS_INFORMATION))


def map_summaries(result) -> tuple[str, ...]:
    """The panels of a sweep's default figure: σ_d's ratio (or raw σ_d without ratios),
    σ_q's where it adds information and the map is 2-D (a 1-D map draws it on σ_d's panel),
    and the tracking error."""
    d, q = significance_name(result, "d"), significance_name(result, "q")
    names = [d]
    if len(result.axes) == 2 and adds_information(result, d, q):
        names.append(q)
    names.append("error_max")
    return tuple(n for n in names if n in result.summary)


# ---------------------------------------------------------------------------------------
# Curves (one axis, or a boolean axis beside another)
# ---------------------------------------------------------------------------------------


class _Marks:
    """Collects the marked points of every series on an axes, drawn once with a count."""

    def __init__(self):
        self.points = {"diverged": ([], []), "overflow": ([], []), "floor": ([], [])}

    def add(self, kind, x, y):
        self.points[kind][0].extend(np.ravel(x))
        self.points[kind][1].extend(np.ravel(y))

    def draw(self, ax, ms: float = 7.0):
        styles = {
            "diverged": ("diverged ({n})", dict(marker="x", color="C3", ms=ms, mew=2)),
            "overflow": (
                "overflow, input clipped at D ({n})",
                dict(marker="o", mfc="none", mec="C1", ms=ms + 2, mew=1.5),
            ),
            "floor": (
                "floor run diverged: no ratio ({n})",
                dict(marker="^", color="0.5", ms=ms),
            ),
        }
        for kind, (x, y) in self.points.items():
            if x:
                label, style = styles[kind]
                ax.plot(x, y, ls="none", label=label.format(n=len(x)), **style)


def _series(ax, x, summary, name, marks, *, colour, marker, label, connect, ls="-"):
    """One curve of ``summary[name]`` over ``x`` (1-D arrays): diverged points leave it,
    overflowed and floor-diverged ones are marked. Returns the values drawn."""
    y = np.asarray(summary[name], dtype=float)
    diverged, saturated, floor_diverged = _marks(summary, y.shape)
    ok = ~diverged
    ax.plot(
        np.where(ok, x, np.nan),
        np.where(ok, y, np.nan),
        marker=marker,
        ms=4,
        lw=1.2,
        ls=ls if connect else "none",
        color=colour,
        label=label,
    )
    shown = y[ok & np.isfinite(y)]
    top = float(shown.max()) if shown.size else 1.0
    if diverged.any():
        marks.add("diverged", x[diverged], np.where(np.isfinite(y[diverged]), y[diverged], top))
    if saturated.any():
        marks.add("overflow", x[saturated], y[saturated])
    if name in RATIO or name in RAW:
        missing = floor_diverged & ~np.isfinite(y)
        if missing.any():
            marks.add("floor", x[missing], np.full(missing.sum(), top))
    drawn = list(shown)
    drawn += [v for v in y[diverged] if np.isfinite(v)]
    return drawn


def _floor_of_points(summary, name: str):
    """The exact-model floor of each point for a raw angle (``sigma_d_max`` over its ratio),
    or None without the ratio."""
    ratio = RATIO.get(name)
    if ratio is None or ratio not in summary:
        return None
    raw = np.asarray(summary[name], dtype=float)
    r = np.asarray(summary[ratio], dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isfinite(r) & (r > 0), raw / r, np.nan)


def _references(ax, result, summary, x, name, *, colour="0.4", suffix="", first=True, connect=True):
    """The reference line a panel needs: 1 for a ratio; each point's exact-model floor for
    a raw angle; the exact model's own error where every axis is a plant parameter."""
    drawn = []
    if name.endswith("_ratio"):
        if first:
            ax.axhline(1.0, color="0.3", ls="--", lw=1.0, label=PERFECT_MODEL)
            drawn.append(1.0)
        return drawn
    floor = _floor_of_points(summary, name)
    if floor is not None and np.isfinite(floor).any():
        finite = floor[np.isfinite(floor)]
        if np.allclose(finite, finite[0], rtol=1e-9):
            ax.axhline(
                finite[0],
                color=colour,
                ls="--",
                lw=1.0,
                label=f"exact-model floor (plant = model){suffix}: {number(finite[0], 3)} rad",
            )
        else:
            ax.plot(
                x,
                floor,
                color=colour,
                ls="--",
                lw=1.0,
                marker="." if not connect else None,
                label=f"exact-model floor of each point (plant = model){suffix}",
            )
        return list(finite)
    all_plant = all(_is_plant_axis(a) for a in result.axes)
    value = result.floor.get(name) if all_plant else None
    if value is None or not np.isfinite(value) or value <= 0 or len(result.axes) != 1:
        return drawn
    if name in RATIO:
        label = f"exact-model floor (plant = model): {number(value, 3)} rad"
    elif name.startswith("error_"):
        unit = pretty_unit(result.config.plant_type.unit("y"))
        label = f"error with the exact model (plant = model): {number(value, 3)} {unit}".rstrip()
    else:
        return drawn
    ax.axhline(
        value, color="0.4", ls=":" if name.startswith("error_") else "--", lw=1.0, label=label
    )
    return [value]


def _log_y(ax, values) -> None:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size and v.min() > 0:
        log_axis(ax, "y", v)


def plot_sweep_1d(result, name: str | None = None, ax=None):
    """One summary against the single axis, log y where it is positive, with its reference
    line and the model's value. ``name`` defaults to the significance ratio (raw σ_d for
    results without it); on σ_d's panel σ_q's counterpart is a second curve where it adds
    information. A boolean axis is drawn as markers at false and true."""
    (axis,) = result.axes
    config = result.config
    name = name or significance_name(result)
    ax = axes(ax, figsize=(9.0, 3.6))
    categorical = _categorical(result, axis)
    x = np.asarray(axis.values, dtype=float)
    marks = _Marks()
    drawn = _series(
        ax,
        x,
        result.summary,
        name,
        marks,
        colour="C0",
        marker="o",
        label=name,
        connect=not categorical,
    )
    companion = {"sigma_d_ratio": "sigma_q_ratio", "sigma_d_max": "sigma_q_max"}.get(name)
    if companion and adds_information(result, name, companion):
        shift = 0.08 if categorical else 0.0
        drawn += _series(
            ax,
            x + shift,
            result.summary,
            companion,
            marks,
            colour="C1",
            marker="s",
            label=companion,
            connect=not categorical,
            ls="--",
        )
    drawn += _references(ax, result, result.summary, x, name, connect=not categorical)
    marks.draw(ax)
    if not categorical:
        ax.axvline(
            model_value(result, axis),
            color="C2",
            ls=":",
            lw=1.5,
            label=reference_label(result, axis),
        )
    _log_y(ax, drawn)
    _value_axis(ax, "x", axis, result)
    ylabel = summary_label(name, config)
    if companion and any(line.get_label() == companion for line in ax.get_lines()):
        ylabel = ylabel.replace("$\\sigma_d$", "$\\sigma_d$, $\\sigma_q$")
    ax.set(xlabel=axis_label(axis, config), ylabel=ylabel)
    legend(ax)
    return ax


def plot_sweep_curves(result, name: str | None = None, ax=None):
    """Two axes, one of them boolean: one curve of ``name`` per boolean value over the
    other axis (markers only when both are boolean)."""
    config = result.config
    name = name or significance_name(result)
    flags = [i for i, a in enumerate(result.axes) if _categorical(result, a)]
    if not flags:
        raise ValueError("plot_sweep_curves needs a boolean axis; use plot_sweep_2d")
    family = flags[0]
    other = 1 - family
    f_axis, x_axis = result.axes[family], result.axes[other]
    ax = axes(ax, figsize=(9.0, 3.6))
    categorical = _categorical(result, x_axis)
    x = np.asarray(x_axis.values, dtype=float)
    marks = _Marks()
    drawn = []
    short = f_axis.name.split(".")[-1]
    for j, flag in enumerate(np.asarray(f_axis.values, dtype=float)):
        part = {k: np.take(np.asarray(v), j, axis=family) for k, v in result.summary.items()}
        text = f"{short} = {'true' if flag else 'false'}"
        colour = ("C0", "C4")[j % 2]
        drawn += _series(
            ax,
            x + (0.08 * j if categorical else 0.0),
            part,
            name,
            marks,
            colour=colour,
            marker="os"[j % 2],
            label=text,
            connect=not categorical,
            ls=("-", "--")[j % 2],
        )
        drawn += _references(
            ax,
            result,
            part,
            x,
            name,
            colour=colour,
            suffix=f", {text}",
            first=j == 0,
            connect=not categorical,
        )
    marks.draw(ax)
    if not categorical:
        ax.axvline(
            model_value(result, x_axis),
            color="C2",
            ls=":",
            lw=1.5,
            label=reference_label(result, x_axis),
        )
    _log_y(ax, drawn)
    _value_axis(ax, "x", x_axis, result)
    ax.set(xlabel=axis_label(x_axis, config), ylabel=summary_label(name, config))
    legend(ax)
    return ax


# ---------------------------------------------------------------------------------------
# Heatmaps (two continuous axes)
# ---------------------------------------------------------------------------------------


def plot_sweep_2d(result, name: str | None = None, ax=None):
    """A heatmap of one summary over two axes, log colour scale, marks for diverged,
    overflowed and floor-diverged points. A boolean axis gives curves instead
    (:func:`plot_sweep_curves`)."""
    if any(_categorical(result, a) for a in result.axes):
        return plot_sweep_curves(result, name, ax=ax)
    from matplotlib.colors import LogNorm

    name = name or significance_name(result)
    ax_x, ax_y = result.axes[1], result.axes[0]  # rows = first axis, columns = second
    config = result.config
    ax = axes(ax, figsize=(6.5, 4.8))
    z = np.asarray(result.summary[name], dtype=float)
    diverged, saturated, floor_diverged = _marks(result.summary, z.shape)
    shown = np.ma.masked_invalid(np.where(diverged, np.nan, z))
    # The colour scale spans the points that neither diverged nor overflowed: an overflowed
    # point's metric sits near its ceiling and would squeeze the rest into one colour. Values
    # above the scale take its top colour (the colour bar's arrow), and the points are circled.
    regular = np.ma.masked_array(shown, mask=np.ma.getmaskarray(shown) | saturated).compressed()
    regular = regular[regular > 0]
    positive = shown.compressed()
    positive = positive[positive > 0]
    scale = regular if regular.size else positive
    logscale = bool(scale.size) and positive.size == shown.count()
    norm = LogNorm(scale.min(), scale.max()) if logscale else None
    mesh = ax.pcolormesh(
        ax_x.values, ax_y.values, shown, shading="nearest", norm=norm, cmap="viridis"
    )
    ax.set_facecolor("0.85")  # masked (diverged or non-finite) cells
    extend = "max" if positive.size and scale.size and positive.max() > scale.max() else "neither"
    bar = ax.figure.colorbar(mesh, ax=ax, label=summary_label(name, config), extend=extend)
    if logscale:
        log_ticks(bar.ax.yaxis, scale)
        if name.endswith("_ratio") and scale.min() <= 1.0 <= scale.max():
            bar.ax.axhline(1.0, color="w", lw=1.5)
    xs, ys = np.asarray(ax_x.values), np.asarray(ax_y.values)
    marks = _Marks()
    for kind, mask in (("diverged", diverged), ("overflow", saturated), ("floor", floor_diverged)):
        if kind == "floor":
            mask = mask & ~np.isfinite(z)
        iy, ix = np.nonzero(mask)
        if iy.size:
            marks.add(kind, xs[ix], ys[iy])
    marks.draw(ax, ms=6.0)
    ax.plot(
        [model_value(result, ax_x)],
        [model_value(result, ax_y)],
        marker="*",
        ms=14,
        color="white",
        mec="k",
        ls="none",
        label=reference_label(result, ax_y, ax_x),
    )
    _value_axis(ax, "x", ax_x, result)
    _value_axis(ax, "y", ax_y, result)
    ax.set(
        xlabel=axis_label(ax_x, config),
        ylabel=axis_label(ax_y, config),
        title=summary_label(name, config),
    )
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), fontsize="small", frameon=False)
    return ax


def _points(result) -> int:
    return int(np.prod([np.asarray(a.values).size for a in result.axes]))


def _counts(result) -> str:
    shape = tuple(np.asarray(a.values).size for a in result.axes)
    diverged, saturated, floor_diverged = _marks(result.summary, shape)
    text = f"{_points(result)} points"
    for n, what in (
        (diverged.sum(), "diverged"),
        (saturated.sum(), "overflowed"),
        (floor_diverged.sum(), "with a diverged floor run"),
    ):
        if n:
            text += f", {int(n)} {what}"
    return text


def plot_sweep(result, name: str | None = None, ax=None):
    """A sweep's map: one panel for ``name``, or the panels of :func:`map_summaries`."""
    if len(result.axes) > 2:
        raise ValueError("select down to one or two axes first, e.g. result.sel(m1=1.0).plot()")
    heatmap = len(result.axes) == 2 and not any(_categorical(result, a) for a in result.axes)
    one = plot_sweep_1d if len(result.axes) == 1 else plot_sweep_2d
    if name is not None:
        return one(result, name, ax=ax).figure
    names = map_summaries(result)
    n = len(names)
    size = (6.5 * n, 5.2) if heatmap else (8.0, 2.9 * n + 0.4)
    fig, panels = pyplot().subplots(
        *((1, n) if heatmap else (n, 1)),
        figsize=size,
        layout="constrained",
        squeeze=False,
    )
    for a, summary_name in zip(panels.ravel(), names):
        one(result, summary_name, ax=a)
    plant = getattr(result.config.plant_type, "name", "")
    what = (
        "significance over the exact-model floor"
        if names[0].endswith("_ratio")
        else "significance map"
    )
    fig.suptitle(f"{result.config.name} ({plant}): {what} ({_counts(result)})")
    return fig


def sweep_figures(result) -> dict:
    """Map figures to save: ``map`` for one or two axes; for more, ``map_<a>_<b>`` slices
    through the model's values of the other axes."""
    if len(result.axes) <= 2:
        return {"map": plot_sweep(result)}
    figures = {}
    for i in range(len(result.axes)):
        for j in range(i + 1, len(result.axes)):
            others = {
                a.name: model_value(result, a) for k, a in enumerate(result.axes) if k not in (i, j)
            }
            sliced = result.sel(others, strict=False)
            names = "_".join(a.name.replace(".", "-") for a in sliced.axes)
            figures[f"map_{names}"] = plot_sweep(sliced)
    return figures
