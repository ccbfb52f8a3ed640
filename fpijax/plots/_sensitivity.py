"""The figures of a :class:`~fpijax.SensitivityResult`: tornado charts of the readings."""

from __future__ import annotations

import numpy as np

from fpijax._result import draw
from fpijax.analysis._sensitivity import ZERO_SCALE, SensitivityResult
from fpijax.plots._common import MAX_WIDTH_IN, preset_title

_SYMBOLS = {"sigma_d_rms": "$\\sigma_d$", "sigma_q_rms": "$\\sigma_q$", "error_rms": "$e_0$"}


def _axis_label(name: str, unit: str, ratio: bool = False) -> str:
    symbol = _SYMBOLS.get(name)
    if ratio:
        what = (
            f"$\\partial\\,$(rms {symbol} / its exact-model floor) / $\\partial \\ln p$"
            if symbol
            else f"d ({name} / floor) / d ln p"
        )
        return f"{what} (-)"
    what = f"$\\partial\\,$rms {symbol} / $\\partial \\ln p$" if symbol else f"d {name} / d ln p"
    return f"{what} ({unit or '-'})"


# Marks a key of value 0 in a panel of many: its bar is an absolute step, said once beside.
ZERO_MARK = " *"


def _key_label(result: SensitivityResult, key: str, short: bool = False) -> str:
    """The key, and for a key of value 0 what its bar is: in full on a lone panel, as
    ZERO_MARK with the footnote of :func:`zero_note` once per figure of many panels."""
    if key not in result.absolute:
        return key
    if short:
        return key + ZERO_MARK
    unit = result.config.unit(key)
    return f"{key}: ∂/∂p × {ZERO_SCALE:g} {unit} (value 0)".replace("  ", " ")


def zero_note(result: SensitivityResult) -> str:
    """'*: value 0, the bar is ∂/∂p × 0.001 N s/m (plant.b1)': the keys of value 0, once."""
    if not result.absolute:
        return ""
    steps = ", ".join(
        f"{k}: ∂/∂p × {ZERO_SCALE:g} {result.config.unit(k)}".rstrip() for k in result.absolute
    )
    return f"{ZERO_MARK.strip()}, hatched: value 0, so an absolute step: {steps}"


def plot_tornado(result: SensitivityResult, name: str = "sigma_d_rms", ax=None,
                 short: bool = False):
    """Tornado chart: the signed reading of ``name`` per key (∂/∂ln p, in floors for σ_d
    and σ_q), the largest |value| on top; a key whose value is 0 has a hatched bar of its
    absolute step, named in its label.

    **Arguments:**

    - `result`: the :class:`~fpijax.SensitivityResult` to draw.
    - `name`: the summary (``sigma_d_rms``, ``sigma_q_rms`` or ``error_rms``).
    - `ax`: the axes to draw on (made if None).
    - `short`: label a key of value 0 with ZERO_MARK only (a figure of many panels says
        what it means once, :func:`zero_note`).

    **Returns:**

    The axes (x: the reading, dimensionless in floors for σ_d and σ_q, else in the
    summary's unit).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7.5, 0.35 * len(result.keys) + 1.4), layout="constrained")
    ranked = result.ranking(name)[::-1]
    labels = [_key_label(result, k, short) for k, _ in ranked]
    vals = np.array([v for _, v in ranked])
    colors = ["C3" if v > 0 else "C0" for v in vals]
    bars = ax.barh(np.arange(vals.size), vals, color=colors, height=0.7)
    for bar, (key, _) in zip(bars, ranked, strict=True):
        if key in result.absolute:
            bar.set_hatch("///")
            bar.set_edgecolor("0.2")
    ax.set_yticks(np.arange(vals.size), labels)
    ax.axvline(0.0, color="0.3", lw=0.8)
    ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 2))
    unit = result.unit(name)
    ratio = name in result.d_ratio
    title = f"{name} = {result.values[name]:.3e} {unit}".rstrip()
    if ratio and result.floor.get(name):
        title += f" = {result.values[name] / result.floor[name]:.3g} × its floor"
    ax.set(xlabel=_axis_label(name, unit, ratio), title=title)
    ax.grid(axis="x", color="0.9", lw=0.6)
    ax.set_axisbelow(True)
    return ax


def tornado_figure(result: SensitivityResult):
    """One tornado panel per summary, side by side.

    **Arguments:**

    - `result`: the :class:`~fpijax.SensitivityResult` to draw.

    **Returns:**

    The matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    n = len(result.names)
    longest = max(len(_key_label(result, k, short=True)) for k in result.keys)
    width = min(MAX_WIDTH_IN, (3.4 + 0.075 * longest) * n)
    fig, axes = plt.subplots(
        1,
        n,
        figsize=(width, 0.35 * len(result.keys) + 2.0),
        layout="constrained",
        squeeze=False,
    )
    for ax, name in zip(axes.ravel(), result.names, strict=True):
        plot_tornado(result, name, ax=ax, short=True)
    note = zero_note(result)
    fig.suptitle(
        f"{preset_title(result.config)}: local sensitivities at the config's point\n(red: the "
        "summary grows with p" + (f"; {note}" if note else "") + ")",
        fontsize="medium",
    )
    return fig


@draw.register(SensitivityResult)
def plot_sensitivity(result: SensitivityResult, name: str | None = None, ax=None):
    """The tornado chart of one summary (named, or on ``ax``), else one panel per summary.

    **Arguments:**

    - `result`: the :class:`~fpijax.SensitivityResult` to draw.
    - `name`: the summary of a single panel (default the first, where ``ax`` is given).
    - `ax`: the axes of a single panel (made if None).

    **Returns:**

    The axes of the single panel, or the Figure of all panels.
    """
    if name is not None or ax is not None:
        return plot_tornado(result, name or result.names[0], ax=ax)
    return tornado_figure(result)
