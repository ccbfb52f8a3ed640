"""Paper-style figures. Each ``plot_*`` takes ``ax=`` (made if None) and returns it.

Functions accept a :class:`~fpijax.run.RunResult` or its ``traces`` dict.
"""

from __future__ import annotations

from typing import Any, Callable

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
    ax.semilogy(tr["t"], np.maximum(tr["sigma_d"], floor), color="C0", lw=0.9,
                label="derivative-based $\\sigma_d$")
    ax.semilogy(tr["t"], np.maximum(tr["sigma_q"], floor), color="C1", lw=0.9,
                label="force-based $\\sigma_q$")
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
