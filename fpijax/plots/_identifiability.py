"""The figure of an :class:`~fpijax.IdentifiabilityResult`: normalised sensitivities over time
per measured signal, and the pair-collinearity matrix with γ ≥ 10 marked."""

from __future__ import annotations

import math

import numpy as np

from fpijax._result import draw
from fpijax.analysis._fisher import COLLINEAR
from fpijax.analysis._identifiability_result import IdentifiabilityResult
from fpijax.plots._common import preset_title, pretty_unit


def _short(key: str) -> str:
    return key.split(".", 1)[1]


def plot_sensitivity_traces(result: IdentifiabilityResult, component: int = 0, ax=None):
    """∂z/∂ln p_j over σ_z along the run for one measured component: how many noise levels a
    100 % change of each parameter moves the signal, cycle by cycle (uncounted cycles grey).

    **Arguments:**

    - `result`: the identifiability result (status ok).
    - `component`: the index of the measured component (``result.components``).
    - `ax`: the axes (made if None).

    **Returns:**

    The axes (x: time in the plant's unit; y: noise levels per unit ln p, symmetric log).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 3.2), layout="constrained")
    t = np.asarray(result.t)
    label = result.components[component]
    for j, key in enumerate(result.keys):
        y = np.where(result.mask, result.sens[:, component, j], np.nan)
        ax.plot(t, y, lw=0.9, label=f"{_short(key)} (sd {result.sd_text(key)})")
    top = np.nanmax(np.abs(np.where(result.mask[:, None], result.sens[:, component, :],
                                    np.nan)))
    if np.isfinite(top) and top > 0:
        ax.set_yscale("symlog", linthresh=max(top * 1e-3, 1e-300))
    unit = pretty_unit(result.config.plant_type.unit("t"))
    sigma = result.sigma[label]
    ax.set(xlabel=f"t ({unit})" if unit else "t",
           ylabel=f"∂{label}/∂ln p / σ (noise levels)",
           title=f"{label}: σ = {sigma:.3g} {pretty_unit(result.unit(label))}".rstrip())
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    ax.grid(color="0.92", lw=0.6)
    return ax


def plot_collinearity(result: IdentifiabilityResult, ax=None):
    """The pair collinearity indices γ as a heat map (log colour scale from 1), each cell
    written; pairs with γ ≥ 10 are outlined in black and marked ×.

    **Arguments:**

    - `result`: the identifiability result (status ok).
    - `ax`: the axes (made if None).

    **Returns:**

    The axes; the image is ``ax.images[0]`` (its array holds log10 γ, the diagonal NaN).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    keys = [k for k in result.keys if result.effect[k]]
    n = len(keys)
    if ax is None:
        _, ax = plt.subplots(figsize=(0.7 * n + 2.6, 0.6 * n + 1.6), layout="constrained")
    grid = np.full((n, n), np.nan)
    for (a, b), g in result.pairs.items():
        i, j = keys.index(a), keys.index(b)
        grid[i, j] = grid[j, i] = math.log10(min(g, 1e6))
    top = max(2.0, float(np.nanmax(grid)) if n > 1 else 2.0)
    im = ax.imshow(grid, cmap="magma_r", norm=Normalize(0.0, top))
    for i in range(n):
        for j in range(n):
            if i == j or not np.isfinite(grid[i, j]):
                continue
            g = 10 ** grid[i, j]
            bad = g >= COLLINEAR
            text = (f"{g:.2g}" if g < 100 else f"{g:.0f}" if g < 1e4 else f"{g:.0e}") + \
                ("×" if bad else "")
            ax.text(j, i, text, ha="center", va="center", fontsize="x-small" if n > 6 else "small",
                    color="white" if grid[i, j] > 0.6 * top else "black",
                    fontweight="bold" if bad else "normal")
            if bad:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, lw=2.0,
                                           edgecolor="black"))
    labels = [_short(k) for k in keys]
    ax.set_xticks(range(n), labels, rotation=45, ha="right")
    ax.set_yticks(range(n), labels)
    cbar = ax.figure.colorbar(im, ax=ax, shrink=0.85)
    cbar.set_label("log₁₀ γ of the pair (≥ 1: γ ≥ 10, marked ×)")
    ax.set_title(f"pair collinearity (γ of all {n}: {result.gamma:.3g})")
    return ax


@draw.register(IdentifiabilityResult)
def plot_identifiability(result: IdentifiabilityResult, ax=None):
    """One panel of normalised sensitivities per measured component and the collinearity
    map beside them.

    **Arguments:**

    - `result`: the identifiability result.
    - `ax`: ignored unless it is a single axes: then only the collinearity map is drawn.

    **Returns:**

    The Figure (or ``ax`` with the collinearity map).
    """
    import matplotlib.pyplot as plt

    if not result.ok:
        raise ValueError(f"identifiability: status {result.status}: nothing to draw")
    if ax is not None:
        return plot_collinearity(result, ax=ax)
    c = len(result.components)
    fig = plt.figure(figsize=(13.0, max(3.4 * c, 4.2)), layout="constrained")
    grid = fig.add_gridspec(c, 2, width_ratios=(1.9, 1.0))
    for i in range(c):
        plot_sensitivity_traces(result, i, ax=fig.add_subplot(grid[i, 0]))
    plot_collinearity(result, ax=fig.add_subplot(grid[:, 1]))
    cfg = result.config
    fig.suptitle(f"{preset_title(cfg)}, {result.loop} loop: what the measured "
                 "signals see of each parameter (γ ≥ 10 marked ×: the pair compensates)")
    return fig
