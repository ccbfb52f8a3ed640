"""Sweep maps for any plant: curves over one axis, a heatmap over two, and for a boolean
axis (``controller.adaptive: {values: [false, true]}``) one curve or marker per value.

What the maps read (docs/method.md): the significance **ratio**, ``sigma_d_ratio`` = max σ_d over
the max σ_d of the same point's exact-model run (plant = model), on a log axis with a line
at 1 ("indistinguishable from a perfect model"). σ_q's ratio joins it only where it adds
information: where σ_q/σ_d is not nearly one constant over the grid (it varies by more than
``ADDS_INFORMATION`` over the points that neither diverged nor overflowed); otherwise it
would repeat the σ_d map. The raw angles stay available by name
(``result.plot("sigma_d_max")``), with the exact-model floor of each point drawn beside
them; results without ratios (older ones) show the raw σ_d first.

Honest marks (issue 16, item 5):

- Points without a value (diverged: red crosses; start failed, where a result flags it:
  black pluses; a NaN ratio because the floor run diverged: grey triangles) leave the
  curve and sit on a grey strip above the data ("no value"), at their x, never at a height
  made up for them; a heatmap greys their cells and marks them there.
- Points that overflowed (the rotation's input hit its bound D in some cycle: saturated,
  not measured) are open orange circles, also where the point then diverged (around its
  cross). On σ_q's curves and panels, points whose σ_q is a bound (Q or Q̂(r_real) clipped
  at D_q: ``overflow_q``) and that have a value are open pink squares.
- Each point is counted once per mark, however many curves show it: four diverged points
  read "diverged (4)" on a panel with σ_d's and σ_q's curves. A boolean family's points are
  counted per value ("diverged, adaptive = false (17)"), each value on its own strip row.
- A heatmap's colour scale spans the regular cells; cells beyond it are hatched, and the
  colour bar says so ("hatched: above 3417") and labels its own ends with their values.
- Where every point is its own exact-model floor (every ratio is 1, as
  ``sweeps/exact.yaml``), the map reads max σ_d in rad, each value written beside its point.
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

from fpijax._result import draw
from fpijax._result import figures as saved_figures
from fpijax._sweep_result import SweepResult
from fpijax._units import per_time
from fpijax.config._model_value import model_value as config_model_value
from fpijax.plots._common import (
    axes,
    legend,
    log_axis,
    log_ticks,
    number,
    preset_title,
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

    From the manifest when it has it (what the sweep used); else from the config, by
    :func:`fpijax.config._model_value.model_value`, the one definition the sweep itself uses.
    """
    for entry in (getattr(result, "manifest", None) or {}).get("axes", []):
        if entry.get("name") == axis.name and entry.get("model_value") is not None:
            return float(entry["model_value"])
    return config_model_value(result.config, axis.keys[0])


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


def _states(summary, shape) -> dict[str, np.ndarray]:
    """Each point's marks as boolean masks of ``shape``.

    A point has at most one of the first three, the points without a value to draw:
    ``start_failed`` (its run could not start; a flag only some results carry),
    ``diverged``, and ``floor`` (its floor run diverged, so its ratio is NaN). ``overflow``
    (the rotation's inputs clipped at D in some cycle) and ``overflow_q`` (Q or Q̂(r_real)
    clipped at D_q: σ_q is a bound there) hold whether or not the point also diverged.
    """
    start_failed = _flags(summary, "start_failed", shape)
    diverged = _flags(summary, "diverged", shape) & ~start_failed
    floor = _flags(summary, "floor_diverged", shape) & ~diverged & ~start_failed
    return {
        "start_failed": start_failed,
        "diverged": diverged,
        "floor": floor,
        "overflow": _flags(summary, "overflow", shape),
        "overflow_q": _flags(summary, "overflow_q", shape),
    }


def _regular(summary, shape) -> np.ndarray:
    """The points that started, did not diverge and did not overflow: measured values."""
    s = _states(summary, shape)
    return ~(s["start_failed"] | s["diverged"] | s["overflow"])


def every_point_is_a_floor(result) -> bool:
    """Whether every point's ratio is exactly 1: each point is its own exact-model floor
    (plant = model everywhere, as ``sweeps/exact.yaml``); its map then reads the raw angle."""
    ratio = result.summary.get("sigma_d_ratio")
    if ratio is None:
        return False
    r = np.asarray(ratio, dtype=float)
    r = r[np.isfinite(r)]
    return bool(r.size) and bool(np.all(np.abs(r - 1.0) <= 1e-9))


def significance_name(result, metric: str = "d") -> str:
    """The summary a map reads first for σ_``metric``: its ratio where the result has it,
    else the raw angle. Where every point is a floor (every ratio is 1) the ratio says
    nothing, and the map reads the floor itself in rad."""
    ratio = f"sigma_{metric}_ratio"
    if ratio in result.summary and not every_point_is_a_floor(result):
        return ratio
    return f"sigma_{metric}_max"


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
    """The panels of a sweep's default figure: σ_d's ratio (or raw σ_d without ratios, or
    where every point is a floor), σ_q's where it adds information and the map is 2-D (a
    1-D map draws it on σ_d's panel), and the tracking error."""
    d, q = significance_name(result, "d"), significance_name(result, "q")
    names = [d]
    if len(result.axes) == 2 and adds_information(result, d, q):
        names.append(q)
    names.append("error_max")
    return tuple(n for n in names if n in result.summary)


# ---------------------------------------------------------------------------------------
# Marks
# ---------------------------------------------------------------------------------------

# Legend text and style of each mark, in legend order. "grow" enlarges a mark drawn around
# another (an overflow circle around a diverged cross).
MARK_STYLES = {
    "start_failed": ("start failed ({n})", dict(marker="P", color="k", mew=0)),
    "diverged": ("diverged ({n})", dict(marker="x", color="C3", mew=2)),
    "floor": ("floor run diverged: no ratio ({n})", dict(marker="^", color="0.5")),
    "overflow": (
        "overflow, input clipped at D ({n})",
        dict(marker="o", mfc="none", mec="C1", mew=1.5, grow=2.0),
    ),
    "overflow_q": (
        "$\\sigma_q$ a bound: Q or $\\hat Q$ clipped at $D_q$ ({n})",
        dict(marker="s", mfc="none", mec="C6", mew=1.3, grow=1.0),
    ),
}
# The σ_q summaries, on whose curves and panels overflow_q is marked.
SIGMA_Q = ("sigma_q_max", "sigma_q_rms", "sigma_q_ratio")
# Height of one row of the strip (axes fraction) that holds the points without a value.
STRIP_ROW = 0.085
STRIP_LABEL = "no value"


class _Marks:
    """The marked points of one axes. Each point counts once per kind of mark, however
    many series show it (σ_d's and σ_q's curves share their diverged points): the first
    series to mark a point places it. Points without a value (``y`` None) go on the strip
    above the data, one row per ``row``; the rest sit at their value."""

    def __init__(self):
        self.points: dict[tuple[str, str], dict] = {}

    def add(self, kind, ids, x, y=None, *, row: int = 0, group: str = ""):
        entry = self.points.setdefault((kind, group), {})
        x = np.ravel(x)
        y = None if y is None else np.ravel(y)
        for i, pid in enumerate(np.ravel(ids)):
            entry.setdefault(int(pid), (float(x[i]), None if y is None else float(y[i]), row))

    def count(self, kind: str) -> int:
        return sum(len(p) for (k, _), p in self.points.items() if k == kind)

    def draw(self, ax, ms: float = 7.0):
        """Draw every mark, labelled with its count; reserve and draw the strip first where
        some point has no value (call this after the y limits are final)."""
        from matplotlib.transforms import blended_transform_factory

        rows = sorted({r for p in self.points.values() for _, y, r in p.values() if y is None})
        centres = _strip(ax, rows)
        on_strip = blended_transform_factory(ax.transData, ax.transAxes)
        for kind, (text, style) in MARK_STYLES.items():
            style = dict(style)
            size = ms + style.pop("grow", 0.0)
            for (k, group), points in self.points.items():
                if k != kind or not points:
                    continue
                label = text.format(n=len(points))
                if group:
                    label = label.replace(" (", f", {group} (", 1)
                at_value = [(x, y) for x, y, _ in points.values() if y is not None]
                strip = [(x, centres[r]) for x, y, r in points.values() if y is None]
                for where, pts, transform in (
                    ("value", at_value, ax.transData),
                    ("strip", strip, on_strip),
                ):
                    if not pts:
                        continue
                    xs, ys = zip(*pts)
                    line = ax.plot(
                        xs, ys, ls="none", ms=size, transform=transform, label=label, **style
                    )[0]
                    line.set_gid(f"{where}:{kind}")
                    label = "_" + label  # one legend entry per kind and group


def _strip(ax, rows) -> dict:
    """Room above the data for the strip rows ``rows`` (a grey band, no ticks inside it,
    labelled STRIP_LABEL at its left); returns each row's centre in axes fraction."""
    if not rows:
        return {}
    from matplotlib.patches import Rectangle
    from matplotlib.ticker import Locator

    height = STRIP_ROW * len(rows)
    lo, hi = ax.get_ylim()
    scale = ax.yaxis.get_transform()
    a, b = scale.transform(np.array([lo, hi], dtype=float))
    top = scale.inverted().transform(np.array([b + (b - a) * height / (1.0 - height)]))[0]
    ax.set_ylim(lo, top)

    class Below(Locator):
        """The ticks of ``base`` at or below the data's top: none inside the strip."""

        def __init__(self, base):
            self.base = base

        def set_axis(self, axis):
            super().set_axis(axis)
            self.base.set_axis(axis)

        def __call__(self):
            return [t for t in self.base() if t <= hi + 1e-9 * abs(hi)]

    axis = ax.yaxis
    axis.set_major_locator(Below(axis.get_major_locator()))
    axis.set_minor_locator(Below(axis.get_minor_locator()))
    ax.add_patch(
        Rectangle(
            (0.0, 1.0 - height),
            1.0,
            height,
            transform=ax.transAxes,
            facecolor="0.92",
            edgecolor="0.6",
            lw=0.6,
            zorder=0.5,
            gid="strip",
        )
    )
    # Inside the strip, at its left (the marks draw over it): outside, it would sit on the
    # tick labels and the y label.
    ax.text(
        0.006,
        1.0 - height / 2.0,
        STRIP_LABEL,
        transform=ax.transAxes,
        ha="left",
        va="center",
        fontsize="x-small",
        color="0.35",
        zorder=0.6,
        gid="strip-label",
    )
    return {r: 1.0 - STRIP_ROW * (i + 0.5) for i, r in enumerate(rows)}


# ---------------------------------------------------------------------------------------
# Curves (one axis, or a boolean axis beside another)
# ---------------------------------------------------------------------------------------


def _series(
    ax, x, summary, name, marks, ids, *, colour, marker, label, connect, ls="-", row=0, group="",
    lw=1.2, ms=4.0, zorder=2.0,
):
    """One curve of ``summary[name]`` over ``x`` (1-D arrays). Points without a value
    (start failed, diverged, or a NaN ratio from a diverged floor run) leave the curve and
    go on the strip; overflowed points are circled where they are (at their value, or on
    the strip around their cross); on σ_q's curves, points whose σ_q is a bound (overflow_q)
    are boxed at their value. Returns the values drawn."""
    y = np.asarray(summary[name], dtype=float)
    st = _states(summary, y.shape)
    # A divergence time is the diverged points' own value.
    no_value = st["start_failed"] | (st["diverged"] if name != "t_diverged" else False)
    floor_missing = st["floor"] & ~np.isfinite(y) if name in RAW or name in RATIO else False
    off = no_value | floor_missing
    ok = ~off & np.isfinite(y)
    ax.plot(
        np.where(~off, x, np.nan),
        np.where(~off, y, np.nan),
        marker=marker,
        ms=ms,
        lw=lw,
        ls=ls if connect else "none",
        color=colour,
        label=label,
        zorder=zorder,
    )
    for kind, mask in (
        ("start_failed", st["start_failed"]),
        ("diverged", st["diverged"] & off),
        ("floor", floor_missing),
    ):
        if np.any(mask):
            marks.add(kind, ids[mask], x[mask], row=row, group=group)
    overflow = st["overflow"]
    marks.add("overflow", ids[overflow & ok], x[overflow & ok], y[overflow & ok], row=row)
    marks.add("overflow", ids[overflow & off], x[overflow & off], row=row)
    if name in SIGMA_Q:
        bound = st["overflow_q"] & ok
        marks.add("overflow_q", ids[bound], x[bound], y[bound], row=row)
    return list(y[ok])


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
    a raw angle (none where every point is its own floor: the curve is the floor); the
    exact model's own error where every axis is a plant parameter."""
    drawn = []
    if name.endswith("_ratio"):
        if first:
            ax.axhline(1.0, color="0.3", ls="--", lw=1.0,
                       label=PERFECT_MODEL + floor_text(result, name).replace(" (", "\n(", 1))
            drawn.append(1.0)
        return drawn
    if name in RATIO and every_point_is_a_floor(result):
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


def floor_text(result, name: str) -> str:
    """' (floor: max σ_d = 2.31e-9 rad)': what a ratio of 1 is in rad, from each point's
    exact-model floor (a range where the floor varies over the grid), or ''."""
    raw = RAW.get(name)
    floor = _floor_of_points(result.summary, raw) if raw in result.summary else None
    if floor is None or not np.isfinite(floor).any():
        return ""
    finite = floor[np.isfinite(floor)]
    symbol = LABELS[raw][0]
    lo, hi = float(finite.min()), float(finite.max())
    if np.isclose(lo, hi, rtol=1e-9):
        return f" (floor: {symbol} = {number(lo, 3)} rad)"
    return f" (floor: {symbol} = {number(lo, 3)} to {number(hi, 3)} rad)"


def _log_y(ax, values) -> None:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size and v.min() > 0:
        log_axis(ax, "y", v)


def _curve_label(result, name: str) -> str:
    """The legend name of a curve: the summary's name, said to be the floor where every
    point is one."""
    if name in RATIO and every_point_is_a_floor(result):
        return f"{name}: each point is its own floor"
    return name


def _floor_values(ax, x, values) -> None:
    """Where every point is a floor: each value written beside its point (in rad), on a log
    view of at least a decade, so that a 0.5 % difference does not fill the panel."""
    v = np.asarray(values, dtype=float)
    for xi, vi in zip(x, v):
        if np.isfinite(vi):
            ax.annotate(
                f"{number(vi, 3)} rad",
                (xi, vi),
                xytext=(7, 0),
                textcoords="offset points",
                va="center",
                fontsize="small",
            )
    v = v[np.isfinite(v) & (v > 0)]
    if ax.get_yscale() == "log" and v.size:
        lo, hi = float(v.min()), float(v.max())
        centre, half = math.sqrt(lo * hi), max(math.sqrt(10.0), 1.5 * math.sqrt(hi / lo))
        ax.set_ylim(centre / half, centre * half)


def plot_sweep_1d(result, name: str | None = None, ax=None):
    """One summary against the single axis, log y where it is positive, with its reference
    line and the model's value. ``name`` defaults to the significance ratio (raw σ_d for
    results without it, or where every point is a floor); on σ_d's panel σ_q's counterpart
    is a second curve where it adds information. A boolean axis is drawn as markers at
    false and true.

    Points without a value (diverged, start failed, a NaN ratio) sit on a grey strip above
    the data ("no value"), at their x; each point is counted once in the legend, however
    many curves the panel has. An overflowed point is circled at its value, or on the strip
    when it also diverged."""
    (axis,) = result.axes
    config = result.config
    name = name or significance_name(result)
    ax = axes(ax, figsize=(9.0, 3.6))
    categorical = _categorical(result, axis)
    x = np.asarray(axis.values, dtype=float)
    ids = np.arange(x.size)
    marks = _Marks()
    drawn = _series(
        ax,
        x,
        result.summary,
        name,
        marks,
        ids,
        colour="C0",
        marker="o",
        label=_curve_label(result, name),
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
            ids,
            colour="C1",
            marker="s",
            label=_curve_label(result, companion),
            connect=not categorical,
            ls="--",
        )
    drawn += _references(ax, result, result.summary, x, name, connect=not categorical)
    if not categorical:
        ax.axvline(
            model_value(result, axis),
            color="C2",
            ls=":",
            lw=1.5,
            label=reference_label(result, axis),
        )
    _value_axis(ax, "x", axis, result)
    _log_y(ax, drawn)  # the view fits the values drawn; the marks come after
    if name in RATIO and every_point_is_a_floor(result):
        _floor_values(ax, x, result.summary[name])
    marks.draw(ax)
    ylabel = summary_label(name, config)
    if companion and any(line.get_label() == companion for line in ax.get_lines()):
        ylabel = ylabel.replace("$\\sigma_d$", "$\\sigma_d$, $\\sigma_q$")
    if name in RATIO and every_point_is_a_floor(result):
        ylabel = "exact-model floor: " + ylabel
    ax.set(xlabel=axis_label(axis, config), ylabel=ylabel)
    legend(ax)
    return ax


def plot_sweep_curves(result, name: str | None = None, ax=None):
    """Two axes, one of them boolean: one curve of ``name`` per boolean value over the
    other axis (markers only when both are boolean). Points without a value sit on the
    strip, one row per boolean value, counted per value in the legend."""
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
        # The first value wide and underneath, the second thin, dashed and on top: where the
        # two coincide (friction at small b) both stay in sight.
        style = dict(lw=2.8, ms=7.0, zorder=2.0) if j % 2 == 0 else dict(lw=1.2, ms=3.5,
                                                                           zorder=3.0)
        drawn += _series(
            ax,
            x + (0.08 * j if categorical else 0.0),
            part,
            name,
            marks,
            np.arange(x.size) + j * x.size,
            colour=colour,
            marker="os"[j % 2],
            label=text,
            connect=not categorical,
            ls=("-", "--")[j % 2],
            row=j,
            group=text,
            **style,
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
    if not categorical:
        ax.axvline(
            model_value(result, x_axis),
            color="C2",
            ls=":",
            lw=1.5,
            label=reference_label(result, x_axis),
        )
    _value_axis(ax, "x", x_axis, result)
    _log_y(ax, drawn)  # the view fits the values drawn; the marks come after
    marks.draw(ax)
    ax.set(xlabel=axis_label(x_axis, config), ylabel=summary_label(name, config))
    legend(ax)
    return ax


# ---------------------------------------------------------------------------------------
# Heatmaps (two continuous axes)
# ---------------------------------------------------------------------------------------


def _cell_edges(centres) -> np.ndarray:
    """Edges of the cells around ``centres`` as ``pcolormesh(shading="nearest")`` draws
    them: midway between neighbours, the ends as far out as the nearest midpoint."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _hatch_cells(ax, xs, ys, mask, label: str):
    """Hatch the cells of ``mask`` (rows along ``ys``); returns the PatchCollection."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    ex, ey = _cell_edges(xs), _cell_edges(ys)
    iy, ix = np.nonzero(mask)
    cells = [
        Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j]) for j, i in zip(iy, ix)
    ]
    hatched = PatchCollection(
        cells, facecolor="none", edgecolor="0.2", hatch="//", lw=0.0, label=label, gid="beyond"
    )
    ax.add_collection(hatched, autolim=False)
    return hatched


def _colour_scale(shown, regular_mask):
    """(norm, vmin, vmax, log) for a heatmap's colour scale over ``shown`` values: it spans
    the regular (measured) cells; with none, every drawn cell."""
    from matplotlib.colors import LogNorm, Normalize

    values = shown.compressed()
    regular = np.ma.masked_array(shown, mask=np.ma.getmaskarray(shown) | ~regular_mask).compressed()
    log = bool(values.size) and bool(np.all(values > 0))
    scale = regular if regular.size else values
    if not scale.size:
        return None, np.nan, np.nan, False
    vmin, vmax = float(scale.min()), float(scale.max())
    if vmin == vmax:  # one value: a scale around it
        pad = 0.5 * (abs(vmin) or 1.0)
        vmin, vmax = (vmin / 1.5, vmax * 1.5) if log else (vmin - pad, vmax + pad)
    norm = LogNorm(vmin, vmax) if log else Normalize(vmin, vmax)
    return norm, vmin, vmax, log


def plot_sweep_2d(result, name: str | None = None, ax=None):
    """A heatmap of one summary over two axes, log colour scale, marks for diverged,
    overflowed and floor-diverged points. A boolean axis gives curves instead
    (:func:`plot_sweep_curves`).

    The colour scale spans the regular cells (neither diverged nor overflowed, and on σ_q's
    panels σ_q not a bound): an overflowed cell's value is saturated, and it would squeeze
    the measured ones into one colour. Cells beyond the scale are not left to pass for its
    end colour: they are hatched, the colour bar's arrow and label say so ("hatched: above
    <top>"), and the legend counts them; the colour bar's ends are labelled with their
    values. White iso-lines at the bar's labelled values keep the map readable where the
    colours change slowly (a log scale over 1 to 3417 spends little colour on 500 to 3417).
    Diverged cells are grey with a cross (a circle too where the point overflowed before
    diverging)."""
    if any(_categorical(result, a) for a in result.axes):
        return plot_sweep_curves(result, name, ax=ax)
    name = name or significance_name(result)
    ax_x, ax_y = result.axes[1], result.axes[0]  # rows = first axis, columns = second
    config = result.config
    ax = axes(ax, figsize=(6.5, 4.8))
    z = np.asarray(result.summary[name], dtype=float)
    st = _states(result.summary, z.shape)
    no_value = st["start_failed"] | st["diverged"]
    shown = np.ma.masked_invalid(np.where(no_value, np.nan, z))
    regular = _regular(result.summary, z.shape)
    if name in SIGMA_Q:
        regular = regular & ~st["overflow_q"]
    norm, vmin, vmax, log = _colour_scale(shown, regular)
    mesh = ax.pcolormesh(
        ax_x.values, ax_y.values, shown, shading="nearest", norm=norm, cmap="viridis"
    )
    ax.set_facecolor("0.85")  # masked (diverged or non-finite) cells
    drawn = ~np.ma.getmaskarray(shown)
    with np.errstate(invalid="ignore"):
        above = drawn & (z > vmax * (1 + 1e-12) if vmax > 0 else z > vmax)
        below = drawn & (z < vmin * (1 - 1e-12) if vmin > 0 else z < vmin)
    extend = {(True, True): "both", (True, False): "max", (False, True): "min"}.get(
        (bool(above.any()), bool(below.any())), "neither"
    )
    label = summary_label(name, config)
    if name.endswith("_ratio"):
        label += "\n" + floor_text(result, name).strip(" ()")
    beyond = above | below
    xs, ys = np.asarray(ax_x.values, dtype=float), np.asarray(ax_y.values, dtype=float)
    if beyond.any():
        parts = []
        if above.any():
            parts.append(f"above {number(vmax)}")
        if below.any():
            parts.append(f"below {number(vmin)}")
        where = " or ".join(parts)
        label += f"\nhatched: {where}"
        _hatch_cells(
            ax,
            xs,
            ys,
            beyond,
            f"hatched: beyond the scale, {where} ({int(beyond.sum())})",
        )
    bar = ax.figure.colorbar(mesh, ax=ax, label=label, extend=extend)
    if log:
        # Contours first: adding lines to a colour bar resets its ticks.
        _contours(ax, bar, xs, ys, np.ma.masked_where(beyond, shown), vmin, vmax)
        log_ticks(bar.ax.yaxis)
        _label_ends(bar.ax.yaxis, vmin, vmax)
        if name.endswith("_ratio") and vmin <= 1.0 <= vmax:
            bar.ax.axhline(1.0, color="w", lw=1.5)
    marks = _Marks()
    ids = np.arange(z.size).reshape(z.shape)
    kinds = [
        ("start_failed", st["start_failed"]),
        ("diverged", st["diverged"]),
        ("floor", st["floor"] & ~np.isfinite(z)),
        ("overflow", st["overflow"]),
    ]
    if name in SIGMA_Q:
        kinds.append(("overflow_q", st["overflow_q"] & ~no_value))
    for kind, mask in kinds:
        iy, ix = np.nonzero(mask)
        if iy.size:
            marks.add(kind, ids[iy, ix], xs[ix], ys[iy])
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
    _legend_below(ax)
    return ax


def _wrap(label: str, width: int = 52) -> str:
    """``label`` over lines of about ``width`` visible characters, never breaking inside
    $…$ nor before a closing count such as '(29)'."""
    import re

    def visible(text: str) -> int:
        return len(re.sub(r"\\[a-zA-Z]+ ?", "x", text).replace("$", ""))

    tokens = re.findall(r"\$[^$]*\$\S*|\S+", label)
    glued = []
    for token in tokens:
        if glued and re.fullmatch(r"\(\d+\)", token):
            glued[-1] += " " + token
        else:
            glued.append(token)
    lines, line = [], ""
    for token in glued:
        if line and visible(line) + 1 + visible(token) > width:
            lines.append(line)
            line = token
        else:
            line = f"{line} {token}" if line else token
    return "\n".join([*lines, line])


def _legend_below(ax) -> None:
    """The heatmap's legend under the axes (hatched cells have their swatch), its long
    labels wrapped so that it is no wider than a panel."""
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(
        handles,
        [_wrap(label) for label in labels],
        loc="upper left",
        bbox_to_anchor=(0.0, -0.14),
        fontsize="small",
        frameon=False,
    )


def _label_ends(axis, vmin: float, vmax: float) -> None:
    """Label a log colour bar's own ends with their values, in place of a labelled tick too
    near them: its top then reads as the largest regular value (3417), never as the last
    round tick below it (2000)."""
    from matplotlib.ticker import Locator

    base = axis.get_major_locator()

    class WithEnds(Locator):
        def __call__(self):
            ticks = [t for t in base() if t > 0]
            span = math.log10(vmax / vmin) if vmax > vmin > 0 else 0.0
            if not span:
                return ticks
            near = 0.08 * span
            for end in (vmin, vmax):
                ticks = [t for t in ticks if abs(math.log10(end / t)) > near]
            return sorted([*ticks, vmin, vmax])

    axis.set_major_locator(WithEnds())


def _contours(ax, bar, xs, ys, values, vmin: float, vmax: float) -> None:
    """Iso-lines of the in-scale ``values`` at the log colour bar's labelled values (not its
    ends), on the map and on the bar: values stay readable where colours change slowly."""
    if values.count() < 4 or min(values.shape) < 2:
        return
    from fpijax.plots._common import log_tick_values

    ticks = log_tick_values(vmin, vmax)
    levels = ticks[(ticks > vmin * 1.0001) & (ticks < vmax / 1.0001)]
    if not levels.size:
        return
    lines = ax.contour(xs, ys, values, levels=levels, colors="w", linewidths=0.6, alpha=0.8)
    bar.add_lines(lines)


def _points(result) -> int:
    return int(np.prod([np.asarray(a.values).size for a in result.axes]))


def _counts(result) -> str:
    """'272 points, 79 diverged, 81 overflowed (79 of them diverged)': each point once
    per kind."""
    shape = tuple(np.asarray(a.values).size for a in result.axes)
    st = _states(result.summary, shape)
    text = f"{_points(result)} points"
    for mask, what in (
        (st["start_failed"], "failed to start"),
        (st["diverged"], "diverged"),
        (st["overflow"], "overflowed"),
        (st["floor"], "with a diverged floor run"),
    ):
        n = int(mask.sum())
        if n:
            text += f", {n} {what}"
            both = int((mask & st["diverged"]).sum()) if what == "overflowed" else 0
            if both:
                text += f" ({both} of them diverged)"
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
    if every_point_is_a_floor(result):
        what = "the exact-model floor, plant = model at every point"
    elif names[0].endswith("_ratio"):
        what = "significance over the exact-model floor"
    else:
        what = "significance map"
    fig.suptitle(f"{preset_title(result.config)}: {what}\n{_counts(result)}")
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


@draw.register(SweepResult)
def _draw_sweep(result, name: str | None = None, ax=None):
    return plot_sweep(result, name=name, ax=ax)


@saved_figures.register(SweepResult)
def _sweep_files(result) -> dict:
    return sweep_figures(result)
