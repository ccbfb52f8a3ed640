"""Run figures for any plant: names, components and units come from the plant declaration.

Each ``plot_*`` takes a :class:`~fpijax.RunResult` (or its ``traces`` dict), ``ax=`` (made
if None), and returns the axes it drew on. The m-vector signals (error, force, r_*) of a
plant with m > 1 have shape (cycles, m): one curve per component, named by the plant's
output names.

Honest marks: a diverged run's figures draw a dash-dot line at its divergence time,
labelled "diverged at t = 3.845 s" (the traces are NaN from that cycle on; the phase
portrait crosses its last state instead). The cycles whose rotation inputs were clipped at
D (``r_clipped``: σ_d a bound) and whose forces Q or Q̂(r_real) were clipped at D_q
(``q_clipped``: σ_q a bound, exactly 0 where both clip) are ticked along the bottom of the
metrics, responses and force panels, one tick per cycle, counted in the legend. An output
that is no state (a BIS index, traced under its own name) gets its own panel atop the
states.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from fpijax._result import draw
from fpijax._result import figures as saved_figures
from fpijax._run_result import RunResult
from fpijax._units import per_time
from fpijax.plots._common import (
    axes,
    clip_log_axis,
    legend,
    number,
    preset_title,
    pyplot,
    with_unit,
)


class _Undeclared:
    """What the figures need of a plant, read off the trace names when no registered plant
    matches them (no units then)."""

    def __init__(self, traces: Mapping[str, np.ndarray]):
        names = list(traces)
        outputs = tuple(n[: -len("_nominal")] for n in names if n.endswith("_nominal"))
        self.outputs = outputs or ("y",)
        self.states = tuple(n[: -len("_free")] for n in names if n.endswith("_free"))
        self.inputs = len(self.outputs)
        self.order = None
        self.output_traces = tuple(o for o in self.outputs if o in traces and o not in self.states)

    def unit(self, what: str) -> str:
        return ""


def _traces(obj) -> Mapping[str, np.ndarray]:
    return obj.traces if hasattr(obj, "traces") else obj


def plant_of(result):
    """The plant declaration behind a run: ``result.config.plant_type``; for a bare traces
    dict, the registered plant whose trace names these are."""
    config = getattr(result, "config", None)
    if config is not None:
        return config.plant_type
    traces = _traces(result)
    from fpijax._names import trace_names
    from fpijax.plants import get_plant, plant_types

    names = set(traces)
    for name in plant_types():
        plant = get_plant(name)
        if set(trace_names(plant)) == names:
            return plant
    return _Undeclared(traces)


def _output_traces(plant, tr) -> tuple[str, ...]:
    """The outputs traced under their own names because they are no state (a BIS index)."""
    return tuple(o for o in getattr(plant, "output_traces", ()) if o in tr)


def divergence_time(result) -> float | None:
    """When the run diverged (the plant's time unit), or None: the summary's
    ``t_diverged``; for a bare traces dict, the time from which every trace is NaN."""
    summary = getattr(result, "summary", None) or {}
    if "t_diverged" in summary:
        t = summary["t_diverged"]
        return float(t) if t is not None and np.isfinite(t) else None
    tr = _traces(result)
    if "sigma_d" not in tr or "t" not in tr:
        return None
    finite = np.isfinite(np.asarray(tr["sigma_d"], dtype=float))
    if finite.all() or not finite.any():
        return None
    last = int(np.flatnonzero(finite)[-1])
    if last + 1 >= finite.size:
        return None
    return float(np.asarray(tr["t"])[last + 1])


def _mark_divergence(ax, result, plant, label: bool = True) -> None:
    """A vertical line at the divergence time, labelled with it (the traces end there)."""
    t = divergence_time(result)
    if t is None:
        return
    unit = plant.unit("t")
    text = f"diverged at t = {number(t)} {unit}".rstrip()
    ax.axvline(t, color="k", ls="-.", lw=1.1, label=text if label else "_" + text, gid="diverged")


# Per-cycle clipping traces: what was clipped, and the mark's colour and row at the bottom.
CLIPS = {
    "r_clipped": ("input clipped at D: $\\sigma_d$ a bound", "C0", 0),
    "q_clipped": ("Q or $\\hat Q$ clipped at $D_q$: $\\sigma_q$ a bound", "C1", 1),
}


def clipped_cycles(result, name: str) -> np.ndarray:
    """The times of the cycles whose ``name`` trace (``r_clipped``, ``q_clipped``) is 1."""
    tr = _traces(result)
    if name not in tr:
        return np.array([])
    flags = np.asarray(tr[name], dtype=float)
    return np.asarray(tr["t"], dtype=float)[np.isfinite(flags) & (flags > 0)]


def _mark_clipping(ax, result, name: str, extra: str = "") -> int:
    """One tick per clipped cycle along the bottom of ``ax`` (a rug, whatever the y scale),
    counted in its label; returns the count."""
    times = clipped_cycles(result, name)
    if not times.size:
        return 0
    from matplotlib.transforms import blended_transform_factory

    text, colour, row = CLIPS[name]
    ax.plot(
        times,
        np.full(times.size, 0.035 + 0.055 * row),
        transform=blended_transform_factory(ax.transData, ax.transAxes),
        ls="none",
        marker="|",
        ms=9,
        mew=1.2,
        color=colour,
        label=f"{text} ({times.size} cycles{extra})",
        gid=f"clip:{name}",
    )
    return int(times.size)


def _components(values, plant) -> list[tuple[str, np.ndarray]]:
    """[(output name, 1-D array)] for a (cycles, m) trace; [("", array)] for a scalar one."""
    values = np.asarray(values)
    if values.ndim == 1:
        return [("", values)]
    names = list(plant.outputs)
    names += [f"#{i}" for i in range(len(names), values.shape[1])]
    return [(names[i], values[:, i]) for i in range(values.shape[1])]


def _time_label(plant) -> str:
    return with_unit("time t", plant.unit("t"))


def _output_label(plant, what: str) -> str:
    outputs = list(plant.outputs)
    return f"{what} {outputs[0]}" if len(outputs) == 1 else f"{what}s " + ", ".join(outputs)


def _named(label: str, component: str) -> str:
    return f"{label} {component}" if component else label


def plot_tracking(result, ax=None):
    """Free (u ≡ 0), nominal and controlled output over time, per output component."""
    tr, plant, ax = _traces(result), plant_of(result), axes(ax)
    single = len(plant.outputs) == 1
    for i, o in enumerate(plant.outputs):
        colour = "k" if single else f"C{i}"
        if f"{o}_free" in tr:
            ax.plot(
                tr["t"],
                tr[f"{o}_free"],
                color="0.6" if single else colour,
                lw=1.0,
                ls="-" if single else ":",
                label=f"free motion {o} (u = 0)",
            )
        ax.plot(
            tr["t"],
            tr[f"{o}_nominal"],
            color=colour,
            lw=2.2,
            alpha=1.0 if single else 0.45,
            label=f"nominal {o}_N",
        )
        if o in tr:
            ax.plot(
                tr["t"],
                tr[o],
                color="C3" if single else colour,
                lw=1.0,
                ls="--",
                label=f"controlled {o}",
            )
    _focus_on_tracking(ax, tr, plant)
    _mark_divergence(ax, result, plant)
    ax.set(
        xlabel=_time_label(plant),
        ylabel=with_unit(_output_label(plant, "output"), plant.unit("y")),
        title="Trajectory tracking",
    )
    legend(ax)
    return ax


def _focus_on_tracking(ax, tr, plant) -> None:
    """Keep the y range on the nominal and controlled outputs when the free motion runs far
    off (an arm falling under gravity): it then leaves the axes, and its label says so."""
    tracked = [np.ravel(tr[f"{o}_nominal"]) for o in plant.outputs]
    tracked += [np.ravel(tr[o]) for o in plant.outputs if o in tr]
    free = [np.ravel(tr[f"{o}_free"]) for o in plant.outputs if f"{o}_free" in tr]
    tracked = np.concatenate(tracked)
    tracked = tracked[np.isfinite(tracked)]
    if not free or not tracked.size:
        return
    free = np.concatenate(free)
    free = free[np.isfinite(free)]
    lo, hi = tracked.min(), tracked.max()
    span = max(hi - lo, 1e-12 * max(1.0, abs(hi)))
    if free.size and (free.min() < lo - 2.0 * span or free.max() > hi + 2.0 * span):
        ax.set_ylim(lo - 0.5 * span, hi + 0.5 * span)
        for line in ax.get_lines():
            if line.get_label().startswith("free motion"):
                line.set_label(line.get_label() + ", leaves the axes")


def plot_phase(result, ax=None):
    """Phase portrait: output against its rate, nominal and controlled, per component.

    The controlled rate is the time derivative of the sampled output trace (one value per
    control cycle); the nominal rate is exact.
    """
    tr, plant, ax = _traces(result), plant_of(result), axes(ax, figsize=(7.0, 4.5))
    single = len(plant.outputs) == 1
    t = np.asarray(tr["t"], dtype=float)
    for i, o in enumerate(plant.outputs):
        colour = "k" if single else f"C{i}"
        suffix = "" if single else f" {o}"
        ax.plot(
            tr[f"{o}_nominal"],
            tr[f"{o}_nominal_rate"],
            color=colour,
            lw=2.2,
            alpha=1.0 if single else 0.45,
            label="nominal" + suffix,
        )
        if o in tr and t.size > 1:
            y = np.asarray(tr[o], dtype=float)
            ax.plot(
                y,
                np.gradient(y, t),
                color="C3" if single else colour,
                lw=1.0,
                ls="--",
                label="controlled" + suffix,
            )
    _mark_phase_end(ax, result, plant, t)
    y_unit = plant.unit("y")
    ax.set(
        xlabel=with_unit(_output_label(plant, "output"), y_unit),
        ylabel=with_unit("rate", per_time(y_unit, plant.unit("t"))),
        title="Phase portrait",
    )
    legend(ax)
    return ax


def _mark_phase_end(ax, result, plant, t) -> None:
    """A diverged run's last controlled state before the divergence, crossed."""
    t_div = divergence_time(result)
    tr = _traces(result)
    if t_div is None or t.size < 2:
        return
    text = f"diverged at t = {number(t_div)} {plant.unit('t')}".rstrip()
    for i, o in enumerate(plant.outputs):
        if o not in tr:
            continue
        y = np.asarray(tr[o], dtype=float)
        rate = np.gradient(y, t)
        ok = np.flatnonzero(np.isfinite(y) & np.isfinite(rate))
        if ok.size:
            k = ok[-1]
            ax.plot(
                [y[k]],
                [rate[k]],
                ls="none",
                marker="x",
                ms=9,
                mew=2,
                color="C3",
                label=text if i == 0 else "_" + text,
                gid="diverged",
            )


def _signal(
    result, name: str, ax, colour: str, ylabel: str, title: str, zero: bool = True, clips=()
):
    tr, plant = _traces(result), plant_of(result)
    parts = _components(tr[name], plant)
    for i, (component, values) in enumerate(parts):
        ax.plot(
            tr["t"],
            values,
            color=colour if len(parts) == 1 else f"C{i}",
            lw=0.9,
            label=component or name,
        )
    if zero:
        ax.axhline(0.0, color="0.7", lw=0.6)
    marked = sum(_mark_clipping(ax, result, c) for c in clips)
    _mark_divergence(ax, result, plant)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.set(xlabel=_time_label(plant), ylabel=ylabel, title=title)
    if len(parts) > 1 or marked or divergence_time(result) is not None:
        legend(ax)
    return ax


def plot_error(result, ax=None):
    """Tracking error e0 = y_N − y over time, per output component (the y unit)."""
    plant = plant_of(result)
    label = with_unit("error $e_0$", plant.unit("y"))
    return _signal(result, "error", axes(ax), "C0", label, "Tracking error")


def plot_phi(result, ax=None):
    """Adaptive rotation angle φ (rad), before the factor λ."""
    return _signal(result, "phi", axes(ax), "C2", "angle φ (rad)", "Adaptive rotation angle")


def plot_force(result, ax=None):
    """Control input u over time, per input component (the u unit); the cycles whose force
    Q or Q̂(r_real) was clipped at D_q are ticked along the bottom, counted in the legend."""
    plant = plant_of(result)
    label = with_unit("control input u", plant.unit("u"))
    return _signal(
        result, "force", axes(ax), "C4", label, "Control input", zero=False, clips=("q_clipped",)
    )


def plot_metrics(result, ax=None):
    """Significance metrics σ_d and σ_q (rad), log scale: they span decades.

    Cycles whose rotation inputs were clipped at D (σ_d a bound) and whose forces Q or
    Q̂(r_real) were clipped at D_q (σ_q a bound; exactly 0 where both clip) are ticked
    along the bottom, each counted in the legend. A σ_q of exactly 0 has no place on a log
    axis: the curve leaves those cycles out and the legend counts them."""
    tr, plant, ax = _traces(result), plant_of(result), axes(ax)
    sigma_d = np.asarray(tr["sigma_d"], dtype=float)
    sigma_q = np.asarray(tr["sigma_q"], dtype=float)
    ax.semilogy(
        tr["t"],
        np.where(sigma_d > 0, sigma_d, np.nan),
        color="C0",
        lw=0.9,
        label="derivative-based $\\sigma_d$",
    )
    ax.semilogy(
        tr["t"],
        np.where(sigma_q > 0, sigma_q, np.nan),
        color="C1",
        lw=0.9,
        label="force-based $\\sigma_q$" + _zeros_note(sigma_q, tr),
    )
    shown = [np.ravel(sigma_d), np.ravel(sigma_q)]
    for metric, colour in (("d", "C0"), ("q", "C1")):
        floor, ratio = _floor_of_run(result, metric)
        if floor is not None:
            ax.axhline(
                floor,
                color=colour,
                ls="--",
                lw=0.9,
                label=f"exact-model floor of max $\\sigma_{metric}$: {number(floor, 3)} rad "
                f"(this run's max: {number(ratio, 3)}×)",
            )
            shown.append(np.array([floor]))
    _mark_clipping(ax, result, "r_clipped")
    clipped = np.asarray(tr.get("q_clipped", np.zeros_like(sigma_q)), dtype=float) > 0
    zeros = int(np.sum((sigma_q == 0.0) & clipped))
    _mark_clipping(ax, result, "q_clipped", f", $\\sigma_q$ = 0 on {zeros}" if zeros else "")
    _mark_divergence(ax, result, plant)
    ax.set(xlabel=_time_label(plant), ylabel="angle (rad)", title="Significance metrics")
    clip_log_axis(ax, np.concatenate(shown))
    legend(ax)
    return ax


def _zeros_note(sigma_q, tr) -> str:
    """', 0 on 3 unclipped cycles (not drawn)' where σ_q is exactly 0 outside the cycles
    that clipped it (those are counted with the clipping)."""
    clipped = np.asarray(tr.get("q_clipped", np.zeros_like(sigma_q)), dtype=float) > 0
    n = int(np.sum((sigma_q == 0.0) & ~clipped))
    return f" (0 on {n} unclipped cycles, not drawn)" if n else ""


def _floor_of_run(result, metric: str):
    """(floor, ratio) of σ_``metric``'s max from a run's summary (docs/method.md: the max over its
    ratio), or (None, None) for a bare traces dict or a run without the ratio."""
    summary = getattr(result, "summary", None) or {}
    ratio = summary.get(f"sigma_{metric}_ratio")
    raw = summary.get(f"sigma_{metric}_max")
    if ratio is None or raw is None:
        return None, None
    ratio, raw = float(ratio), float(raw)
    if not (np.isfinite(ratio) and ratio > 0 and np.isfinite(raw)):
        return None, None
    return raw / ratio, ratio


def plot_responses(result, ax=None):
    """The r-th output derivatives r_des, r_def and r_real (r the relative order), per
    component, in the y unit per time unit to the r."""
    tr, plant, ax = _traces(result), plant_of(result), axes(ax)
    kinds = (
        ("r_des", "desired $r_{des}$", dict(lw=2.0, alpha=0.5)),
        ("r_def", "deformed $r_{def}$", dict(lw=1.0)),
        ("r_real", "realized $r_{real}$", dict(lw=0.8, ls="--")),
    )
    single_colours = {"r_des": "k", "r_def": "C1", "r_real": "C0"}
    for name, label, style in kinds:
        parts = _components(tr[name], plant)
        for i, (component, values) in enumerate(parts):
            colour = single_colours[name] if len(parts) == 1 else f"C{i}"
            if len(parts) == 1 and name == "r_des":
                style = dict(lw=2.0)
            ax.plot(tr["t"], values, color=colour, label=_named(label, component), **style)
    _mark_clipping(ax, result, "r_clipped")
    _mark_divergence(ax, result, plant)
    r = plant.order
    derivative = f"$y^{{({r})}}$" if r else "$y^{(r)}$"
    unit = per_time(plant.unit("y"), plant.unit("t"), r) if r else ""
    ax.set(
        xlabel=_time_label(plant),
        ylabel=with_unit(derivative, unit),
        title=f"Output derivatives of order r = {r}" if r else "Output derivatives",
    )
    legend(ax)
    return ax


def plot_states(result, ax=None):
    """Every state over time, controlled against free motion (u ≡ 0), one panel each; an
    output that is no state (a BIS index) first, on its own panel against its nominal.

    ``ax`` is a sequence of axes, one per panel (made if None); returns them as an array.
    """
    tr, plant = _traces(result), plant_of(result)
    outputs = _output_traces(plant, tr)
    states = [s for s in plant.states if s in tr]
    if ax is None:
        rows = max(1, len(outputs) + len(states))
        _, ax = pyplot().subplots(
            rows, 1, figsize=(9.0, 1.9 * rows + 0.6), sharex=True, layout="constrained"
        )
    panels = np.atleast_1d(ax)
    for a, o in zip(panels, outputs):
        if f"{o}_nominal" in tr:
            a.plot(
                tr["t"], tr[f"{o}_nominal"], color="k", lw=2.0, alpha=0.45, label=f"nominal {o}_N"
            )
        a.plot(tr["t"], tr[o], color="C3", lw=1.0, label=f"controlled {o} (output)")
        a.set_ylabel(with_unit(f"output {o}", plant.unit("y")))
        a.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))
    for a, s in zip(panels[len(outputs) :], states):
        if f"{s}_free" in tr:
            a.plot(tr["t"], tr[f"{s}_free"], color="0.6", lw=1.0, label="free motion (u = 0)")
        a.plot(tr["t"], tr[s], color="C3", lw=1.0, label="controlled")
        a.set_ylabel(with_unit(s, plant.unit(s)))
        a.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))
    for i, a in enumerate(panels[: len(outputs) + len(states)]):
        _mark_divergence(a, result, plant, label=i in (0, len(outputs)))
    panels[0].set_title("Output and states" if outputs else "States")
    panels[-1].set_xlabel(_time_label(plant))
    for i in sorted({0, min(len(outputs), len(panels) - 1)}):
        legend(panels[i])
    return panels


RUN_FIGURES: dict[str, Callable[..., Any]] = {
    "tracking": plot_tracking,
    "phase": plot_phase,
    "error": plot_error,
    "phi": plot_phi,
    "metrics": plot_metrics,
    "force": plot_force,
    "responses": plot_responses,
    "states": plot_states,
}


def _figure(drawn):
    return np.atleast_1d(drawn)[0].figure


# The paper's run layout (its Figs 4-7): tracking, error, the metrics, the force, 2 x 2.
PAPER_PANELS = ("tracking", "error", "metrics", "force")
LAYOUTS = ("separate", "paper")


def run_title(result) -> str:
    """'plant two_mass, preset exact' (:func:`~fpijax.plots._common.preset_title`); for a
    bare traces dict, the plant its trace names match."""
    config = getattr(result, "config", None)
    if config is not None:
        return preset_title(config)
    return f"plant {getattr(plant_of(result), 'name', '?')}"


def plot_paper(result):
    """The paper's 2 x 2 run layout: tracking, tracking error, σ_d and σ_q, and the force,
    sharing the time axis; each panel's legend below it, so that none spills over the next.

    **Arguments:**

    - ``result``: a :class:`~fpijax.RunResult` (or its ``traces`` dict).

    **Returns:**

    The matplotlib Figure (its four axes in PAPER_PANELS order).
    """
    fig, panels = pyplot().subplots(2, 2, figsize=(13.0, 9.0), sharex=True, layout="constrained")
    for ax, name in zip(panels.ravel(), PAPER_PANELS):
        RUN_FIGURES[name](result, ax=ax)
        old = ax.get_legend()
        if old is not None:
            old.remove()
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize="x-small",
                      frameon=False, ncols=2)
    for ax in panels[0]:
        ax.set_xlabel("")  # the shared time axis is labelled once, under each column
    fig.suptitle(run_title(result))
    return fig


def run_figures(result, only: str | None = None, layout: str = "separate"):
    """All run figures as {name: Figure}; with ``only``, just that one Figure.

    With ``layout="paper"`` the figures also hold ``paper``, the paper's 2 x 2 layout
    (:func:`plot_paper`); ``only="paper"`` draws it alone. Every figure's title names the
    plant and the preset (:func:`run_title`).
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout: got {layout!r}; allowed: {', '.join(LAYOUTS)}")
    if only is not None:
        if only == "paper":
            return plot_paper(result)
        if only not in RUN_FIGURES:
            raise ValueError(
                f"unknown figure {only!r}; choose from {', '.join(RUN_FIGURES)}, paper"
            )
        return _titled(_figure(RUN_FIGURES[only](result)), result)
    out = {name: _titled(_figure(fn(result)), result) for name, fn in RUN_FIGURES.items()}
    if layout == "paper":
        out["paper"] = plot_paper(result)
    return out


def _titled(fig, result):
    fig.suptitle(run_title(result), fontsize="medium")
    return fig


@draw.register(RunResult)
def _draw_run(result, which: str | None = None):
    return run_figures(result, only=which)


@saved_figures.register(RunResult)
def _run_files(result) -> dict:
    # ``fpijax run --layout paper`` marks its result so (the saved files then add paper.png)
    return run_figures(result, layout=getattr(result, "layout", "separate"))
