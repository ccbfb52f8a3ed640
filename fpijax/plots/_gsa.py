"""The figures of a :class:`~fpijax.GSAResult`: the indices per parameter with their
confidence intervals, one panel per output, one parameter order in every panel."""

from __future__ import annotations

import numpy as np

from fpijax._result import draw
from fpijax._units import summary_unit
from fpijax.analysis._gsa import GSAResult, parameter_order
from fpijax.plots._common import MAX_WIDTH_IN, preset_title, pretty_unit
from fpijax.plots._sweep import summary_label


def _tick(result: GSAResult, key: str) -> str:
    """'m1\\n[0.7, 1.3] kg': the parameter and its sampled range in its unit."""
    name = key.split(".", 1)[1] if key.startswith("plant.") else key
    lo, hi = result.spec.bounds[key]
    unit = pretty_unit(result.config.unit(key))
    return f"{name}\n[{lo:.3g}, {hi:.3g}] {unit}".rstrip()


def plot_indices(result: GSAResult, output: str, ax=None, order: list[str] | None = None):
    """Grouped bars (Sobol: S1 and ST; Morris: μ*) with confidence-interval error bars.

    **Arguments:**

    - `result`: the :class:`~fpijax.GSAResult` to draw.
    - `output`: the analysed output (``sigma_d_ratio``, ``error_max``, ...).
    - `ax`: the axes to draw on (made if None).
    - `order`: the parameters left to right (default
      :func:`~fpijax.analysis._gsa.parameter_order`, the same in every panel).

    **Returns:**

    The axes (y: Sobol indices, dimensionless; Morris μ* in the output's unit).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5.6, 4.0), layout="constrained")
    keys = order or parameter_order(result)
    idx = result.indices[output]
    x = np.arange(len(keys))
    labels = [_tick(result, k) for k in keys]
    unit = summary_unit(output, result.config.plant_type) or "-"
    if result.spec.method == "sobol":
        for shift, name, color in ((-0.2, "S1", "C0"), (0.2, "ST", "C3")):
            ax.bar(
                x + shift,
                [idx[k][name] for k in keys],
                width=0.4,
                color=color,
                yerr=[idx[k][name + "_conf"] for k in keys],
                capsize=3,
                label="first order $S_1$" if name == "S1" else "total $S_T$",
            )
        ax.set_ylim(min(0.0, ax.get_ylim()[0]), max(1.05, ax.get_ylim()[1]))
        ax.set(ylabel="Sobol index (-): share of the variance")
        ax.legend(fontsize="small", frameon=False)
    else:
        ax.bar(
            x,
            [idx[k]["mu_star"] for k in keys],
            width=0.6,
            color="C3",
            yerr=[idx[k]["mu_star_conf"] for k in keys],
            capsize=3,
        )
        ax.set(ylabel=f"Morris $\\mu^*$ ({unit})")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xticks(x, labels, fontsize="small")
    ax.set(
        title=summary_label(output, result.config),
        xlabel="parameter and its sampled range",
    )
    ax.grid(axis="y", color="0.9", lw=0.6)
    ax.set_axisbelow(True)
    return ax


@draw.register(GSAResult)
def plot_gsa(result: GSAResult, output: str | None = None, ax=None):
    """Bar charts of the indices with their confidence intervals: one panel per output
    (a σ_q output that repeats σ_d's is left out and named), or the one named on ``ax``.

    **Arguments:**

    - `result`: the :class:`~fpijax.GSAResult` to draw.
    - `output`: the output of a single panel (default the first, where ``ax`` is given).
    - `ax`: the axes of a single panel (made if None).

    **Returns:**

    The axes of the single panel, or the Figure of all panels.
    """
    import matplotlib.pyplot as plt

    if output is not None or ax is not None:
        return plot_indices(result, output or next(iter(result.indices)), ax=ax)
    outs = result.panels()
    order = parameter_order(result)
    wanted = max(9.0, (0.9 * len(order) + 1.5) * len(outs))  # inches the bars would like
    fig, axes = plt.subplots(
        1,
        len(outs),
        figsize=(min(MAX_WIDTH_IN, wanted), 4.4),
        layout="constrained",
        squeeze=False,
    )
    for a, out in zip(axes.ravel(), outs, strict=True):
        plot_indices(result, out, ax=a, order=order)
        if wanted > MAX_WIDTH_IN:  # narrower panels than the bars want: smaller, slanted ticks
            for tick in a.get_xticklabels():
                tick.set(fontsize="x-small", rotation=35, ha="right", rotation_mode="anchor")
    spec = result.spec
    fig.suptitle(
        f"{preset_title(result.config)}: {spec.method} indices, "
        f"{spec.evaluations} runs ({spec.confidence:.0%} intervals)\nparameters "
        f"ordered by {result.score_name} of {outs[0]} in every panel"
        + "".join(
            f"; {q}: as {d} (left out)" for q, d in result.repeats().items() if q not in outs
        )
    )
    return fig
