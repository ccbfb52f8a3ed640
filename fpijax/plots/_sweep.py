"""Sweep maps for any plant: a 1-D curve or a 2-D heatmap of one summary over the grid.

Axis labels carry the units the config declares for each key (``config.unit(key)``); the
summaries' units follow the plant (errors in its y unit, the input in its u unit). The
model's value of each axis comes from the sweep's manifest, or from the config. Diverged
points are drawn as red crosses and points that overflowed (the deformation hit its bound)
as open orange circles: neither is left out silently.
"""

from __future__ import annotations

import numpy as np

from fpijax.plots._common import axes, legend, log_axis, pyplot, with_unit

MAP_SUMMARIES = ("sigma_d_max", "sigma_q_max", "error_max")

# Summary name → (label, which unit): "rad", or the plant's "y", "u" or "t" unit, or "".
LABELS = {
    "sigma_d_max": ("max $\\sigma_d$", "rad"),
    "sigma_d_rms": ("rms $\\sigma_d$", "rad"),
    "sigma_q_max": ("max $\\sigma_q$", "rad"),
    "sigma_q_rms": ("rms $\\sigma_q$", "rad"),
    "sigma_d_ratio": ("max $\\sigma_d$ / exact-model floor", ""),
    "sigma_q_ratio": ("max $\\sigma_q$ / exact-model floor", ""),
    "error_max": ("max $|e_0|$", "y"),
    "error_rms": ("rms $e_0$", "y"),
    "force_max": ("max $|u|$", "u"),
    "phi_max": ("max $|\\varphi|$", "rad"),
    "overflow": ("overflow cycles", ""),
    "t_diverged": ("divergence time", "t"),
}


def summary_label(name: str, config=None) -> str:
    """'max |e0| (mg/dL)': a summary's label with its unit for the config's plant."""
    text, which = LABELS.get(name, (name, ""))
    if which in ("y", "u", "t"):
        unit = config.plant_type.unit(which) if config is not None else ""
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


def _reference(*axes_) -> str:
    """What the marked point is: the model's value for a plant parameter, else the value
    the config itself gives (a controller setting, say)."""
    plant = any(k.startswith("plant.") for a in axes_ for k in a.keys)
    return ("model's value" if plant else "config's value") + ("s" if len(axes_) > 1 else "")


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


def _boolean_ticks(ax, which: str, axis, config) -> None:
    if is_boolean(config, axis.keys[0]):
        getattr(ax, f"set_{which}ticks")([0.0, 1.0], ["false", "true"])


def _saturated(result) -> np.ndarray:
    """Points where the deformation hit its bound D in some cycle (SPEC §3: an overflow):
    the adaptive controller saturated there, and its metric says so rather than the error."""
    overflow = result.summary.get("overflow")
    if overflow is None:
        return np.zeros(np.shape(result.summary["diverged"]), dtype=bool)
    return np.asarray(overflow) > 0


def _finite_max(values, fallback: float = 1.0) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else fallback


def plot_sweep_1d(result, name: str = "sigma_d_max", ax=None):
    """One summary against the single axis, log y, with the model's value and the floor.

    Diverged points leave the curve and are marked with red crosses (at their value when it
    is finite, else at the top of the curve).
    """
    (axis,) = result.axes
    config = result.config
    ax = axes(ax, figsize=(7.0, 3.6))
    x = np.asarray(axis.values, dtype=float)
    y = np.asarray(result.summary[name], dtype=float)
    diverged = np.asarray(result.summary["diverged"], dtype=bool)
    ok = ~diverged
    ax.plot(
        np.where(ok, x, np.nan), np.where(ok, y, np.nan), "o-", ms=3, lw=1.2, color="C0", label=name
    )
    if diverged.any():
        top = _finite_max(y[ok])
        ax.plot(
            x[diverged],
            np.where(np.isfinite(y[diverged]), y[diverged], top),
            "x",
            color="C3",
            ms=7,
            mew=2,
            ls="none",
            label=f"diverged ({int(diverged.sum())})",
        )
    saturated = _saturated(result) & ok
    if saturated.any():
        ax.plot(
            x[saturated],
            y[saturated],
            "o",
            mfc="none",
            mec="C1",
            ms=9,
            mew=1.5,
            ls="none",
            label=f"overflow ({int(saturated.sum())})",
        )
    floor = result.floor.get(name)
    if floor is not None and np.isfinite(floor) and floor > 0 and name != "force_max":
        ax.axhline(floor, color="0.4", ls="--", lw=1.0, label="exact-model floor")
    ax.axvline(model_value(result, axis), color="C2", ls=":", lw=1.5, label=_reference(axis))
    shown = y[ok & np.isfinite(y)]
    if shown.size and shown.min() > 0:
        ax.set_yscale("log")
    if _is_log_axis(x):
        log_axis(ax, "x", x)
    else:
        _linear_ticks(ax, "x", x)
    _boolean_ticks(ax, "x", axis, config)
    ax.set(xlabel=axis_label(axis, config), ylabel=summary_label(name, config))
    legend(ax)
    return ax


def plot_sweep_2d(result, name: str = "sigma_d_max", ax=None):
    """A heatmap of one summary over two axes, log colour scale, diverged points marked."""
    from matplotlib.colors import LogNorm

    ax_x, ax_y = result.axes[1], result.axes[0]  # rows = first axis, columns = second
    config = result.config
    ax = axes(ax, figsize=(6.5, 4.8))
    z = np.asarray(result.summary[name], dtype=float)
    diverged = np.asarray(result.summary["diverged"], dtype=bool)
    saturated = _saturated(result) & ~diverged
    shown = np.ma.masked_invalid(np.where(diverged, np.nan, z))
    # The colour scale spans the points that neither diverged nor overflowed: an overflowed
    # point's metric sits near its ceiling and would squeeze the rest into one colour. Values
    # above the scale take its top colour (the colour bar's arrow), and the points are circled.
    regular = np.ma.masked_array(shown, mask=np.ma.getmaskarray(shown) | saturated).compressed()
    regular = regular[regular > 0]
    positive = shown.compressed()
    positive = positive[positive > 0]
    scale = regular if regular.size else positive
    norm = LogNorm(scale.min(), scale.max()) if scale.size else None
    mesh = ax.pcolormesh(
        ax_x.values, ax_y.values, shown, shading="nearest", norm=norm, cmap="viridis"
    )
    ax.set_facecolor("0.85")  # masked (diverged or non-finite) cells
    extend = "max" if positive.size and scale.size and positive.max() > scale.max() else "neither"
    ax.figure.colorbar(mesh, ax=ax, label=summary_label(name, config), extend=extend)
    if diverged.any():
        iy, ix = np.nonzero(diverged)
        ax.plot(
            np.asarray(ax_x.values)[ix],
            np.asarray(ax_y.values)[iy],
            "x",
            color="C3",
            ms=6,
            mew=1.5,
            ls="none",
            label=f"diverged ({int(diverged.sum())})",
        )
    if saturated.any():
        iy, ix = np.nonzero(saturated)
        ax.plot(
            np.asarray(ax_x.values)[ix],
            np.asarray(ax_y.values)[iy],
            "o",
            mfc="none",
            mec="C1",
            ms=6,
            mew=1.2,
            ls="none",
            label=f"overflow ({int(saturated.sum())})",
        )
    ax.plot(
        [model_value(result, ax_x)],
        [model_value(result, ax_y)],
        marker="*",
        ms=14,
        color="white",
        mec="k",
        ls="none",
        label=_reference(ax_x, ax_y),
    )
    for which, axis in (("x", ax_x), ("y", ax_y)):
        if _is_log_axis(axis.values):
            log_axis(ax, which, axis.values)
        else:
            _linear_ticks(ax, which, axis.values)
    _boolean_ticks(ax, "x", ax_x, config)
    _boolean_ticks(ax, "y", ax_y, config)
    ax.set(
        xlabel=axis_label(ax_x, config),
        ylabel=axis_label(ax_y, config),
        title=summary_label(name, config),
    )
    ax.legend(
        loc="upper left", bbox_to_anchor=(0.0, -0.14), ncols=2, fontsize="small", frameon=False
    )
    return ax


def _points(result) -> int:
    return int(np.prod([np.asarray(a.values).size for a in result.axes]))


def plot_sweep(result, name: str | None = None, ax=None):
    """A sweep's map: one panel for ``name``, or all MAP_SUMMARIES side by side."""
    if len(result.axes) > 2:
        raise ValueError("select down to one or two axes first, e.g. result.sel(m1=1.0).plot()")
    one = plot_sweep_1d if len(result.axes) == 1 else plot_sweep_2d
    if name is not None:
        return one(result, name, ax=ax).figure
    n = len(MAP_SUMMARIES)
    size = (7.0, 2.9 * n) if len(result.axes) == 1 else (6.5 * n, 5.2)
    fig, panels = pyplot().subplots(
        *((n, 1) if len(result.axes) == 1 else (1, n)),
        figsize=size,
        layout="constrained",
        squeeze=False,
    )
    for a, summary_name in zip(panels.ravel(), MAP_SUMMARIES):
        one(result, summary_name, ax=a)
    diverged = int(np.sum(np.asarray(result.summary["diverged"], dtype=bool)))
    plant = getattr(result.config.plant_type, "name", "")
    points = f"{_points(result)} points" + (f", {diverged} diverged" if diverged else "")
    fig.suptitle(f"{result.config.name} ({plant}): significance map ({points})")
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
            sliced = result.sel(others)
            names = "_".join(a.name.replace(".", "-") for a in sliced.axes)
            figures[f"map_{names}"] = plot_sweep(sliced)
    return figures
