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


# Widest figure a chart of many panels may take, in inches at the 120 dpi figures are
# written at (1,600 px): wider ones read badly on a page or a screen.
MAX_WIDTH_IN = 1600 / 120


def preset_title(config) -> str:
    """'plant duffing, preset duffing_m': the plant type and the config's name (the preset or
    file it came from), for a figure's title."""
    plant = getattr(getattr(config, "plant_type", None), "name", "") or "?"
    name = getattr(config, "name", "") or "config"
    return f"plant {plant}, preset {name}"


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


def clip_log_axis(ax, values) -> None:
    """Keep a log y axis to the decades that hold data (ignoring exact zeros and NaN)."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    if v.size:
        lo = max(v.min(), v.max() * 1e-8)
        ax.set_ylim(lo / 2.0, v.max() * 2.0)


# Mantissas of the labelled log ticks, sparsest first: the locator takes the first set that
# puts at least MIN_TICKS labels inside the view.
LOG_MANTISSAS = (
    (1.0, 2.0, 5.0),
    (1.0, 1.5, 2.0, 3.0, 5.0, 7.0),
    (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0),
    tuple(1.0 + 0.1 * i for i in range(90)),
    tuple(1.0 + 0.05 * i for i in range(180)),
    tuple(1.0 + 0.02 * i for i in range(450)),
    tuple(1.0 + 0.01 * i for i in range(900)),
)
MAX_TICKS = 8
MIN_TICKS = 3


def number(value: float, digits: int = 4) -> str:
    """A tick or reference value for reading: '20000', '0.0014', '1.5e-5' (no '+' or
    padded exponents)."""
    value = float(value)
    if value == 0 or not np.isfinite(value):
        return f"{value:g}"
    if 1e-3 <= abs(value) < 1e5:
        return np.format_float_positional(value, precision=digits, fractional=False, trim="-")
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}e{int(exponent)}"


def log_tick_values(vmin: float, vmax: float) -> np.ndarray:
    """Labelled tick positions for a log axis viewing [vmin, vmax]: 1, 2, 5 per decade over
    a wide range, denser mantissas (1.5, 3, 7; then every integer; then tenths) over short
    ones, so that at least MIN_TICKS fall inside even over less than a decade."""
    lo, hi = sorted((float(vmin), float(vmax)))
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= 0:
        return np.array([])
    lo = max(lo, hi * 1e-300)
    decades = np.arange(np.floor(np.log10(lo)) - 1, np.ceil(np.log10(hi)) + 1)
    inside = np.array([])
    for mantissas in LOG_MANTISSAS:
        candidates = np.array([m * 10.0**d for d in decades for m in mantissas])
        inside = candidates[(candidates >= lo * (1 - 1e-9)) & (candidates <= hi * (1 + 1e-9))]
        if inside.size >= MIN_TICKS:
            break
    if inside.size > 12:  # a wide range: every decade's 1, 2, 5 would crowd; decades only
        decade_ticks = inside[np.isclose(np.log10(inside) % 1.0, 0.0, atol=1e-9)]
        if decade_ticks.size >= MIN_TICKS:
            inside = decade_ticks
    if inside.size < MIN_TICKS:  # a sliver of a decade: plain linear ticks
        from matplotlib.ticker import MaxNLocator

        linear = MaxNLocator(nbins=4).tick_values(lo, hi)
        inside = linear[(linear >= lo) & (linear <= hi)]
    step = int(np.ceil(inside.size / MAX_TICKS)) if inside.size > MAX_TICKS else 1
    return inside[::step]


def log_ticks(axis, values=None) -> None:
    """Labelled major ticks on a log-scaled matplotlib ``axis`` (``ax.xaxis``, a colour
    bar's ``yaxis``) from :func:`log_tick_values` over its current view, which keeps labels
    over less than a decade; unlabelled minor ticks at every integer mantissa. ``values``
    is accepted for compatibility (the view decides)."""
    from matplotlib.ticker import Formatter, Locator, LogLocator, NullFormatter

    class LabelledLogLocator(Locator):
        def __call__(self):
            vmin, vmax = self.axis.get_view_interval()
            return self.tick_values(vmin, vmax)

        def tick_values(self, vmin, vmax):
            return log_tick_values(vmin, vmax)

    class DistinctFormatter(Formatter):
        """:func:`number` with as many digits as keep the labels apart (1, 1.0005, ...)."""

        ticks: tuple = ()

        def set_locs(self, locs):
            self.ticks = tuple(float(v) for v in locs)

        def __call__(self, x, pos=None):
            locs = [v for v in self.ticks if v > 0]
            for digits in range(4, 10):
                if len({number(v, digits) for v in locs}) == len(set(locs)):
                    break
            return number(x, digits)

    axis.set_major_locator(LabelledLogLocator())
    axis.set_major_formatter(DistinctFormatter())
    axis.set_minor_locator(LogLocator(base=10.0, subs=tuple(range(1, 10)), numticks=100))
    axis.set_minor_formatter(NullFormatter())


def log_axis(ax, which: str, values=None) -> None:
    """Log scale on ``ax``'s ``which`` ("x" or "y") axis, labelled as :func:`log_ticks`."""
    getattr(ax, f"set_{which}scale")("log")
    log_ticks(getattr(ax, f"{which}axis"), values)
