"""Helpers shared by the run figures and the sweep maps (matplotlib imported lazily)."""

from __future__ import annotations

import re

import numpy as np

_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def pyplot():
    import matplotlib.pyplot as plt

    return plt


def axes(ax, figsize=(9.0, 3.6)):
    """``ax`` itself, or the axes of a new constrained-layout figure."""
    if ax is not None:
        return ax
    _, ax = pyplot().subplots(figsize=figsize, layout="constrained")
    return ax


def legend(ax) -> None:
    """Legend outside the axes, on the right, so it never hides data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)


def close(fig) -> None:
    """Close a figure made here (frees its memory in long sessions)."""
    pyplot().close(fig)


def pretty_unit(unit: str) -> str:
    """A declared unit for display: powers as superscripts, 'uU' as 'µU' ('N/m^3' → 'N/m³')."""
    unit = re.sub(r"\^(-?\d+)", lambda m: m.group(1).translate(_SUPERSCRIPT), unit or "")
    return re.sub(r"\buU\b", "µU", unit)


def with_unit(label: str, unit: str) -> str:
    """'label (unit)', or just 'label' when the unit is empty."""
    unit = pretty_unit(unit)
    return f"{label} ({unit})" if unit else label


def per_time(unit: str, time_unit: str, power: int = 1) -> str:
    """The unit of a ``power``-th time derivative: ('m', 's', 4) → 'm/s^4'."""
    if not time_unit:
        return unit
    denominator = time_unit if power == 1 else f"{time_unit}^{power}"
    return f"{unit or '1'}/{denominator}"


def clip_log_axis(ax, values) -> None:
    """Keep a log y axis to the decades that hold data (ignoring exact zeros and NaN)."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    if v.size:
        lo = max(v.min(), v.max() * 1e-8)
        ax.set_ylim(lo / 2.0, v.max() * 2.0)


def log_axis(ax, which: str, values=None) -> None:
    """Log scale labelled at 1, 2 and 5 per decade (short ranges keep readable ticks; under
    about 1.5 decades of ``values`` also at 3 and 7), with unlabelled minor ticks (their
    labels would overlap)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    subs = (1.0, 2.0, 5.0)
    if values is not None:
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v) & (v > 0)]
        if v.size and np.log10(v.max() / v.min()) < 1.5:
            subs = (1.0, 2.0, 3.0, 5.0, 7.0)
    getattr(ax, f"set_{which}scale")("log")
    axis = getattr(ax, f"{which}axis")
    axis.set_major_locator(LogLocator(base=10.0, subs=subs, numticks=20))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())
