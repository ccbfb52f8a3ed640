"""Paper-style figures. Each ``plot_*`` takes ``ax=`` (made if None) and returns it.

Functions accept a :class:`~fpijax._run.RunResult` or its ``traces`` dict.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


def _axes(ax, figsize=(9.0, 3.6)):
    if ax is not None:
        return ax
    fig, ax = _pyplot().subplots(figsize=figsize, layout="constrained")
    return ax


def _traces(obj) -> dict[str, np.ndarray]:
    return obj.traces if hasattr(obj, "traces") else obj


def _legend(ax) -> None:
    """Legend outside the axes, on the right, so it never hides data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)


def close(fig) -> None:
    _pyplot().close(fig)


def plot_tracking(result, ax=None):
    """Free and controlled q2 against the nominal q2N (m) over time (s)."""
    tr, ax = _traces(result), _axes(ax)
    ax.plot(tr["t"], tr["q2_free"], color="0.6", lw=1.0, label="free motion (Q = 0)")
    ax.plot(tr["t"], tr["q2_nominal"], color="k", lw=2.2, label="nominal $q_{2N}$")
    ax.plot(tr["t"], tr["q2"], color="C3", lw=1.0, ls="--", label="controlled $q_2$")
    ax.set(xlabel="time t (s)", ylabel="position $q_2$ (m)", title="Trajectory tracking")
    _legend(ax)
    return ax


def plot_phase(result, ax=None):
    """Phase portrait: q2 (m) against v2 (m/s) of nominal and controlled motion."""
    tr, ax = _traces(result), _axes(ax, figsize=(7.0, 4.5))
    ax.plot(tr["q2_nominal"], tr["v2_nominal"], color="k", lw=2.2, label="nominal")
    ax.plot(tr["q2"], tr["v2"], color="C3", lw=1.0, ls="--", label="controlled")
    ax.set(xlabel="position $q_2$ (m)", ylabel="velocity $v_2$ (m/s)", title="Phase portrait")
    _legend(ax)
    return ax


def plot_error(result, ax=None):
    """Tracking error e0 = q2N − q2 (m) over time (s)."""
    tr, ax = _traces(result), _axes(ax)
    ax.plot(tr["t"], tr["error"], color="C0", lw=0.9)
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.set(xlabel="time t (s)", ylabel="error $e_0$ (m)", title="Tracking error")
    return ax


def plot_phi(result, ax=None):
    """Adaptive rotation angle φ (rad), before the factor λ."""
    tr, ax = _traces(result), _axes(ax)
    ax.plot(tr["t"], tr["phi"], color="C2", lw=0.9)
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.set(xlabel="time t (s)", ylabel="angle φ (rad)", title="Adaptive rotation angle")
    return ax


def plot_metrics(result, ax=None):
    """Significance metrics σ_d and σ_q (rad), log scale: they span decades."""
    tr, ax = _traces(result), _axes(ax)
    floor = np.finfo(float).tiny
    ax.semilogy(
        tr["t"],
        np.maximum(tr["sigma_d"], floor),
        color="C0",
        lw=0.9,
        label="derivative-based $\\sigma_d$",
    )
    ax.semilogy(
        tr["t"],
        np.maximum(tr["sigma_q"], floor),
        color="C1",
        lw=0.9,
        label="force-based $\\sigma_q$",
    )
    ax.set(xlabel="time t (s)", ylabel="angle (rad)", title="Significance metrics")
    _clip_log_axis(ax, np.concatenate([tr["sigma_d"], tr["sigma_q"]]))
    _legend(ax)
    return ax


def plot_force(result, ax=None):
    """Control force Q (N) over time (s)."""
    tr, ax = _traces(result), _axes(ax)
    ax.plot(tr["t"], tr["force"], color="C4", lw=0.9)
    ax.set(xlabel="time t (s)", ylabel="force Q (N)", title="Control force")
    return ax


def plot_responses(result, ax=None):
    """The 4th derivatives r_des, r_def and r_real (m/s⁴)."""
    tr, ax = _traces(result), _axes(ax)
    ax.plot(tr["t"], tr["r_des"], color="k", lw=2.0, label="desired $r_{des}$")
    ax.plot(tr["t"], tr["r_def"], color="C1", lw=1.0, label="deformed $r_{def}$")
    ax.plot(tr["t"], tr["r_real"], color="C0", lw=0.8, ls="--", label="realized $r_{real}$")
    ax.set(xlabel="time t (s)", ylabel="$q_2''''$ (m/s$^4$)", title="Fourth derivatives")
    _legend(ax)
    return ax


def _clip_log_axis(ax, values):
    """Keep a log axis to the decades that hold data (ignoring exact zeros and NaN)."""
    v = values[np.isfinite(values) & (values > 0)]
    if v.size:
        lo = max(v.min(), v.max() * 1e-8)
        ax.set_ylim(lo / 2.0, v.max() * 2.0)


RUN_FIGURES: dict[str, Callable[..., Any]] = {
    "tracking": plot_tracking,
    "phase": plot_phase,
    "error": plot_error,
    "phi": plot_phi,
    "metrics": plot_metrics,
    "force": plot_force,
    "responses": plot_responses,
}


def run_figures(result, only: str | None = None):
    """All run figures as {name: Figure}; with ``only``, just that one Figure."""
    if only is not None:
        if only not in RUN_FIGURES:
            raise ValueError(f"unknown figure {only!r}; choose from {', '.join(RUN_FIGURES)}")
        return RUN_FIGURES[only](result).figure
    return {name: fn(result).figure for name, fn in RUN_FIGURES.items()}


# ---------------------------------------------------------------------------------------
# Sweep maps
# ---------------------------------------------------------------------------------------

MAP_SUMMARIES = ("sigma_d_max", "sigma_q_max", "error_max")
LABELS = {
    "sigma_d_max": "max $\\sigma_d$ (rad)",
    "sigma_d_rms": "rms $\\sigma_d$ (rad)",
    "sigma_q_max": "max $\\sigma_q$ (rad)",
    "sigma_q_rms": "rms $\\sigma_q$ (rad)",
    "error_max": "max $|e_0|$ (m)",
    "error_rms": "rms $e_0$ (m)",
    "force_max": "max $|Q|$ (N)",
    "phi_max": "max $|\\varphi|$ (rad)",
    "overflow": "overflow cycles",
    "t_diverged": "divergence time (s)",
}
UNITS = {
    "m1": "kg",
    "m2": "kg",
    "k1": "N/m",
    "k2": "N/m",
    "kc": "N/m",
    "k6": "N/m$^6$",
    "eps": "m",
    "l1": "m",
    "l2": "m",
    "b1": "N s/m",
    "b2": "N s/m",
    "shift": "m",
    "x0": "m",
    "v0": "m/s",
    "m": "kg",
    "k": "N/m",
    "a": "m",
    "mu": "N s/m$^3$",
    "Lambda": "1/s",
    "D": "m/s$^4$",
    "D_q": "N",
    "lam": "",
    "t_skip": "s",
    "error_limit": "m",
}


def axis_label(axis) -> str:
    """'plant.m2 (kg)', or for a tied axis 'k = plant.k1 = plant.k2 (N/m)'."""
    unit = UNITS.get(axis.keys[0].split(".")[-1], "")
    name = axis.name if len(axis.keys) == 1 else f"{axis.name} = " + " = ".join(axis.keys)
    return f"{name} ({unit})" if unit else name


def _is_log_axis(values) -> bool:
    v = np.asarray(values, dtype=float)
    return bool(np.all(v > 0) and v.max() / v.min() > 20)


def _log_axis(ax, which: str) -> None:
    """Log scale labelled at 1, 2 and 5 per decade (short ranges keep readable ticks), with
    unlabelled minor ticks (their labels would overlap)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    getattr(ax, f"set_{which}scale")("log")
    axis = getattr(ax, f"{which}axis")
    axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0), numticks=20))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def _boolean_ticks(ax, which: str, axis) -> None:
    from fpijax.batch._grid import BOOLEAN

    if axis.keys[0] in BOOLEAN:
        getattr(ax, f"set_{which}ticks")([0.0, 1.0], ["false", "true"])


def _model_value(result, axis):
    from fpijax.batch._sweep import model_value

    return model_value(result.config, axis.keys[0])


def plot_sweep_1d(result, name: str = "sigma_d_max", ax=None):
    """One summary against the single axis, log y, with the model's value and the floor."""
    (axis,) = result.axes
    ax = _axes(ax, figsize=(7.0, 3.6))
    x = axis.values
    y = np.asarray(result.summary[name], dtype=float)
    diverged = np.asarray(result.summary["diverged"], dtype=bool)
    ok = ~diverged
    ax.plot(
        np.where(ok, x, np.nan), np.where(ok, y, np.nan), "o-", ms=3, lw=1.2, color="C0", label=name
    )
    if diverged.any():
        ax.plot(
            x[diverged],
            np.where(np.isfinite(y[diverged]), y[diverged], np.nanmax(y)),
            "x",
            color="C3",
            ms=7,
            mew=2,
            label="diverged",
        )
    floor = result.floor.get(name)
    if floor is not None and np.isfinite(floor) and floor > 0 and name != "force_max":
        ax.axhline(floor, color="0.4", ls="--", lw=1.0, label="exact-model floor")
    ax.axvline(_model_value(result, axis), color="C2", ls=":", lw=1.5, label="model's value")
    if np.nanmin(np.where(y > 0, y, np.nan)) > 0:
        ax.set_yscale("log")
    if _is_log_axis(x):
        _log_axis(ax, "x")
    _boolean_ticks(ax, "x", axis)
    ax.set(xlabel=axis_label(axis), ylabel=LABELS.get(name, name))
    _legend(ax)
    return ax


def plot_sweep_2d(result, name: str = "sigma_d_max", ax=None):
    """A heatmap of one summary over two axes, log colour scale, diverged points marked."""
    from matplotlib.colors import LogNorm

    ax_x, ax_y = result.axes[1], result.axes[0]  # rows = first axis, columns = second
    ax = _axes(ax, figsize=(6.5, 4.8))
    z = np.asarray(result.summary[name], dtype=float)
    diverged = np.asarray(result.summary["diverged"], dtype=bool)
    shown = np.ma.masked_invalid(np.where(diverged, np.nan, z))
    positive = shown.compressed()
    positive = positive[positive > 0]
    norm = LogNorm(positive.min(), positive.max()) if positive.size else None
    mesh = ax.pcolormesh(
        ax_x.values, ax_y.values, shown, shading="nearest", norm=norm, cmap="viridis"
    )
    ax.set_facecolor("0.85")
    ax.figure.colorbar(mesh, ax=ax, label=LABELS.get(name, name))
    if diverged.any():
        iy, ix = np.nonzero(diverged)
        ax.plot(
            ax_x.values[ix],
            ax_y.values[iy],
            "x",
            color="C3",
            ms=6,
            mew=1.5,
            ls="none",
            label="diverged",
        )
    ax.plot(
        [_model_value(result, ax_x)],
        [_model_value(result, ax_y)],
        marker="*",
        ms=14,
        color="white",
        mec="k",
        ls="none",
        label="model's values",
    )
    if _is_log_axis(ax_x.values):
        _log_axis(ax, "x")
    if _is_log_axis(ax_y.values):
        _log_axis(ax, "y")
    _boolean_ticks(ax, "x", ax_x)
    _boolean_ticks(ax, "y", ax_y)
    ax.set(xlabel=axis_label(ax_x), ylabel=axis_label(ax_y), title=LABELS.get(name, name))
    ax.legend(
        loc="upper left", bbox_to_anchor=(0.0, -0.14), ncols=2, fontsize="small", frameon=False
    )
    return ax


def plot_sweep(result, name: str | None = None, ax=None):
    """A sweep's map: one panel for ``name``, or all MAP_SUMMARIES side by side."""
    if len(result.axes) > 2:
        raise ValueError("select down to one or two axes first, e.g. result.sel(m1=1.0).plot()")
    one = plot_sweep_1d if len(result.axes) == 1 else plot_sweep_2d
    if name is not None:
        return one(result, name, ax=ax).figure
    n = len(MAP_SUMMARIES)
    size = (7.0, 2.9 * n) if len(result.axes) == 1 else (6.5 * n, 5.2)
    fig, axes = _pyplot().subplots(
        *((n, 1) if len(result.axes) == 1 else (1, n)),
        figsize=size,
        layout="constrained",
        squeeze=False,
    )
    for a, summary_name in zip(axes.ravel(), MAP_SUMMARIES):
        one(result, summary_name, ax=a)
    fig.suptitle(f"{result.config.name}: significance map ({_points(result)} points)")
    return fig


def _points(result) -> int:
    return int(np.prod([a.values.size for a in result.axes]))


def sweep_figures(result) -> dict:
    """Map figures to save: ``map`` for one or two axes; for more, ``map_<a>_<b>`` slices
    through the model's values of the other axes."""
    if len(result.axes) <= 2:
        return {"map": plot_sweep(result)}
    figures = {}
    for i in range(len(result.axes)):
        for j in range(i + 1, len(result.axes)):
            others = {
                a.name: _model_value(result, a)
                for k, a in enumerate(result.axes)
                if k not in (i, j)
            }
            sliced = result.sel(others)
            names = "_".join(a.name.replace(".", "-") for a in sliced.axes)
            figures[f"map_{names}"] = plot_sweep(sliced)
    return figures
