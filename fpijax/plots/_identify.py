"""The figures of an :class:`~fpijax.IdentifyResult`: the loss and the estimates against
the optimiser step."""

from __future__ import annotations

import numpy as np

from fpijax._result import draw
from fpijax._units import summary_unit
from fpijax.analysis._identify import IdentifyResult, squared_unit
from fpijax.plots._common import preset_title

_SQUARE = {"sigma_d": "$\\sigma_d^2$", "sigma_q": "$\\sigma_q^2$", "error": "$e_0^2$"}


def plot_loss(result: IdentifyResult, ax=None):
    """The raw loss against the optimiser step, log y.

    **Arguments:**

    - `result`: the :class:`~fpijax.IdentifyResult` to draw.
    - `ax`: the axes to draw on (made if None).

    **Returns:**

    The axes (y: the loss in the square of the summary's unit: rad², or that of the
    plant's output).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 3.8), layout="constrained")
    steps = [h["step"] for h in result.history]
    loss = np.array([h["loss"] for h in result.history])
    ax.semilogy(steps, np.maximum(loss, np.finfo(float).tiny), color="C0", lw=1.2)
    unit = squared_unit(summary_unit(result.spec.summary, result.config.plant_type), "$^2$")
    ax.set(
        xlabel="optimizer step",
        ylabel=f"loss: mean {_SQUARE[result.spec.loss]} ({unit or '-'})",
        title=f"{result.spec.optimizer}, learning rate {result.spec.learning_rate:g}",
    )
    ax.grid(color="0.9", lw=0.6)
    return ax


def plot_estimates(result: IdentifyResult, ax=None):
    """Each estimate divided by the plant's value against the step (a model form's
    parameter that the plant lacks: by its start value).

    **Arguments:**

    - `result`: the :class:`~fpijax.IdentifyResult` to draw.
    - `ax`: the axes to draw on (made if None).

    **Returns:**

    The axes (y: estimate / plant value, dimensionless).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 3.8), layout="constrained")
    steps = [h["step"] for h in result.history]
    for i, key in enumerate(result.final):
        # A model form's parameter may have no plant counterpart: it is read over its start.
        true = result.true[key]
        scale = true if np.isfinite(true) else result.start[key]
        v = np.array([h[key] for h in result.history]) / scale
        tag = "" if result.identifiable.get(key) else " (not identifiable)"
        tag += "" if np.isfinite(true) else " / its start: no plant value"
        ax.plot(steps, v, color=f"C{i}", lw=1.3, label=f"{key}{tag}")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="plant value")
    ax.set(xlabel="optimizer step", ylabel="estimate / plant value (-)", title="Model parameters")
    ax.grid(color="0.9", lw=0.6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    return ax


@draw.register(IdentifyResult)
def plot_identify(result: IdentifyResult, ax=None):
    """The loss and the estimates against the step (two panels), or the estimates on ``ax``.

    **Arguments:**

    - `result`: the :class:`~fpijax.IdentifyResult` to draw.
    - `ax`: the axes of the estimates alone (None: both panels on a new Figure).

    **Returns:**

    ``ax``, or the Figure of both panels.
    """
    if ax is not None:
        return plot_estimates(result, ax=ax)
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11.0, 3.8), layout="constrained")
    plot_loss(result, ax=a)
    plot_estimates(result, ax=b)
    fig.suptitle(f"{preset_title(result.config)}: identification from {result.spec.summary}")
    return fig
