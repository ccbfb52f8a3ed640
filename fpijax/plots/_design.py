"""The figure of a :class:`~fpijax.DesignResult`: the criterion over the iterations of every
start, and the nominal trajectory before and after."""

from __future__ import annotations

import math

import numpy as np

from fpijax._result import draw
from fpijax.analysis._design_result import DesignResult
from fpijax.plots._common import preset_title, pretty_unit


def plot_design_history(result: DesignResult, ax=None):
    """The criterion of every start over the iterations (infeasible iterates hollow), the
    preset's value dashed.

    **Arguments:**

    - `result`: the design.
    - `ax`: the axes (made if None).

    **Returns:**

    The axes (x: iteration; y: the largest sd in %, or log det of the FIM⁻¹ block).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 3.6), layout="constrained")
    values = np.array([r["value"] for r in result.history])  # (iterations, starts)
    feasible = np.array([r["feasible"] for r in result.history])
    sd = result.criterion == "sd"
    shown = 100 * np.exp(values) if sd else values
    it = np.arange(values.shape[0])
    for s in range(values.shape[1]):
        line, = ax.plot(it, shown[:, s], lw=1.0, label=f"start {s}")
        bad = ~feasible[:, s]
        ax.plot(it[bad], shown[bad, s], "o", mfc="none", ms=3, color=line.get_color())
    before = result.criterion_before
    if math.isfinite(before):
        ax.axhline(100 * before if sd else before, color="0.3", ls="--", lw=0.8,
                   label="preset")
    if sd:
        ax.set_yscale("log")
    ax.set(xlabel="iteration", ylabel="largest sd (%)" if sd else "log det FIM⁻¹ block",
           title="criterion of every start (hollow: infeasible)")
    ax.legend(fontsize="x-small", ncol=2, frameon=False)
    return ax


def plot_design_nominal(result: DesignResult, ax=None):
    """The nominal output before (preset) and after (designed).

    **Arguments:**

    - `result`: the design.
    - `ax`: the axes (made if None).

    **Returns:**

    The axes (x: time; y: the output in its unit).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 3.6), layout="constrained")
    plant = result.config.plant_type
    t = result.traces["t"]
    for i, name in enumerate(plant.outputs):
        ax.plot(t, result.traces["before"][:, i], color="0.5", lw=1.0,
                label=f"{name}: preset")
        if result.traces.get("after") is not None:
            ax.plot(t, result.traces["after"][:, i], lw=1.2, label=f"{name}: designed")
    tu, yu = pretty_unit(plant.unit("t")), pretty_unit(plant.unit("y"))
    chosen = ", ".join(f"{k.split('.', 1)[1]} {float(result.config.get(k)):.3g} → {v:.3g}"
                       for k, v in result.chosen.items())
    ax.set(xlabel=f"t ({tu})" if tu else "t", ylabel=f"nominal ({yu})" if yu else "nominal",
           title=chosen or "no feasible design")
    ax.legend(fontsize="small", frameon=False)
    return ax


@draw.register(DesignResult)
def plot_design(result: DesignResult, ax=None):
    """Both panels side by side (or, with ``ax``, the criterion history on it).

    **Returns:**

    The Figure (or ``ax``).
    """
    import matplotlib.pyplot as plt

    if ax is not None:
        return plot_design_history(result, ax=ax)
    fig, (a, b) = plt.subplots(1, 2, figsize=(12.0, 4.0), layout="constrained")
    plot_design_history(result, ax=a)
    plot_design_nominal(result, ax=b)
    sd = ", ".join(f"{k.split('.', 1)[1]} {100 * result.sd_before[k]:.3g} % → "
                   f"{100 * result.sd_after.get(k, math.nan):.3g} %" for k in result.for_keys)
    fig.suptitle(f"{preset_title(result.config)}: design for {sd}")
    return fig
