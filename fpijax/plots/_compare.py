"""Several results in one figure with shared axes: ``fpijax compare`` and :func:`fpijax.compare`.

Two layouts, chosen by what is compared:

- **runs overlaid** (adaptive against fixed, the paper's Figs 8–9; exact against perturbed,
  its Fig 16): four panels sharing the time axis, the tracking error e0, the desired
  response r_des, σ_d (log) and the force Q, one curve per run in every panel;
- **maps on one scale** (m1 against m2): one-axis sweeps drawn over each other, σ_d's ratio
  (log, with the line at 1) and the tracking error, the panels sharing their x axis. Axes
  in one unit share it as they are; axes in different units are drawn over the ratio
  value / model's value.

Each input gets one legend entry, for the whole figure, named by what differs between the
inputs' configs (``controller.adaptive=false``), else by its config's name. Later inputs are
drawn dashed, thinner and above earlier ones, so that a curve lying on another stays in
sight.

:func:`compare_figure` draws results; :func:`compare` also takes result directories (read
back with :func:`fpijax.load`) and configs (run with :func:`fpijax.run`, or
:func:`fpijax.sweep` where they have a ``sweep:`` section), and ``vary`` expands a config
into one input per value of a key (its points are then run).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fpijax._run_result import RunResult
from fpijax._sweep_result import SweepResult
from fpijax._units import per_time
from fpijax.plots._common import log_axis, number, pyplot, with_unit

# Styles of the inputs in order: the first solid and widest, underneath; the later ones
# dashed, dotted, thinner and on top, so that coinciding curves stay visible.
STYLES = (
    dict(ls="-", lw=2.4, alpha=0.75),
    dict(ls="--", lw=1.4),
    dict(ls=":", lw=1.6),
    dict(ls="-.", lw=1.2),
)
# How many differing keys a legend entry names before it says "and N more".
MAX_NAMED = 3
RUN_PANELS = ("error", "r_des", "sigma_d", "force")


def _style(i: int) -> dict:
    style = dict(STYLES[i % len(STYLES)])
    style.update(color=f"C{i % 10}", zorder=2 + i)
    return style


def _flat(mapping: Mapping, prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in mapping.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flat(value, dotted + "."))
        else:
            out[dotted] = value
    return out


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return number(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_text(v) for v in value) + "]"
    return str(value)


def difference_labels(configs: Sequence, axes: Sequence[str] | None = None) -> list[str]:
    """One legend name per config: the keys whose values differ between them.

    **Arguments:**

    - ``configs``: the inputs' :class:`~fpijax.Config` objects.
    - ``axes``: for sweeps, each one's swept key: their ``sweep:`` sections are then named
        by it (``plant.m1``), not key by key.

    **Returns:**

    ``'controller.adaptive=false'`` (several keys joined by ``', '``, at most MAX_NAMED
    and then "and N more") for each config, after its swept key where ``axes`` differ;
    where nothing but the name and description differs, the config's name; where nothing
    differs at all, ``'input 1'``, ``'input 2'``...
    """
    flats = []
    for c in configs:
        d = c.to_dict()
        d.pop("description", None)
        if axes is not None:
            d.pop("sweep", None)
        flats.append(_flat(d))
    if axes is not None and len(set(axes)) > 1:
        named = [k for k in dict.fromkeys(k for f in flats for k in f)
                 if k != "name" and len({repr(f.get(k)) for f in flats}) > 1]
        labels = []
        for axis, f in zip(axes, flats):
            parts = [axis] + [f"{k}={_text(f[k]) if k in f else '(absent)'}"
                              for k in named[:MAX_NAMED]]
            labels.append(", ".join(parts))
        return labels
    keys = list(dict.fromkeys(k for f in flats for k in f))
    differ = [k for k in keys if len({repr(f.get(k)) for f in flats}) > 1]
    named = [k for k in differ if k != "name"]
    labels = []
    for i, f in enumerate(flats):
        if named:
            parts = [f"{k}={_text(f[k]) if k in f else '(absent)'}" for k in named[:MAX_NAMED]]
            more = len(named) - MAX_NAMED
            labels.append(", ".join(parts) + (f" and {more} more" if more > 0 else ""))
        elif "name" in differ:
            labels.append(str(f["name"]))
        else:
            labels.append(f"input {i + 1}")
    return labels


def _title(results) -> str:
    """'plant two_mass, preset exact' for the plants and presets (config names) compared."""
    plants = list(dict.fromkeys(r.config.plant_type.name for r in results))
    names = list(dict.fromkeys(r.config.name for r in results))
    return f"plant {', '.join(plants)}, preset {', '.join(names)}"


# ---------------------------------------------------------------------------------------
# Runs overlaid
# ---------------------------------------------------------------------------------------


def _run_panel(ax, result, panel: str, label: str, style: dict) -> None:
    tr = result.traces
    t = np.asarray(tr["t"], dtype=float)
    values = np.asarray(tr[panel], dtype=float)
    if panel == "sigma_d":
        values = np.where(values > 0, values, np.nan)  # a log axis has no 0
    parts = [values] if values.ndim == 1 else [values[:, j] for j in range(values.shape[1])]
    for j, v in enumerate(parts):
        ax.plot(t, v, label=label if j == 0 else "_" + label, **style)


def _run_ylabel(plant, panel: str) -> str:
    y, t = plant.unit("y"), plant.unit("t")
    if panel == "error":
        return with_unit("error $e_0$", y)
    if panel == "r_des":
        return with_unit(f"desired $r_{{des}}$ = $y^{{({plant.order})}}$",
                         per_time(y, t, plant.order))
    if panel == "sigma_d":
        return "$\\sigma_d$ (rad)"
    return with_unit("force Q", plant.unit("u"))


def _compare_runs(results, labels):
    plant = results[0].config.plant_type
    fig, panels = pyplot().subplots(
        len(RUN_PANELS), 1, figsize=(9.0, 9.0), sharex=True, layout="constrained"
    )
    for i, (result, label) in enumerate(zip(results, labels)):
        for ax, panel in zip(panels, RUN_PANELS):
            _run_panel(ax, result, panel, label, _style(i))
    for ax, panel in zip(panels, RUN_PANELS):
        ax.set_ylabel(_run_ylabel(plant, panel))
        if panel == "sigma_d":
            shown = np.concatenate([np.ravel(r.traces["sigma_d"]) for r in results])
            shown = shown[np.isfinite(shown) & (shown > 0)]
            if shown.size:
                log_axis(ax, "y", shown)
        else:
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    panels[-1].set_xlabel(with_unit("time t", plant.unit("t")))
    fig.suptitle(f"{_title(results)}: runs compared")
    _figure_legend(fig, panels[0])
    return fig


# ---------------------------------------------------------------------------------------
# One-axis maps on one scale
# ---------------------------------------------------------------------------------------


def _map_x(results):
    """(x arrays, x label): the axes' own values where they share a unit, else each value over
    its model's value."""
    from fpijax.plots._sweep import axis_label, model_value

    units = {r.config.unit(r.axes[0].keys[0]) for r in results}
    if len(units) == 1:
        label = ", ".join(dict.fromkeys(axis_label(r.axes[0], r.config) for r in results))
        return [np.asarray(r.axes[0].values, dtype=float) for r in results], label
    xs = []
    for r in results:
        ref = model_value(r, r.axes[0])
        if not ref:
            raise ValueError(
                f"compare: {r.axes[0].name}'s model value is 0 and the axes have different "
                "units, so there is no common scale; compare axes of one unit"
            )
        xs.append(np.asarray(r.axes[0].values, dtype=float) / ref)
    return xs, "value / model's value (-)"


def _compare_maps(results, labels):
    from fpijax.plots._sweep import model_value, significance_name, summary_label

    names = [significance_name(results[0]), "error_max"]
    xs, xlabel = _map_x(results)
    fig, panels = pyplot().subplots(
        len(names), 1, figsize=(9.0, 6.4), sharex=True, layout="constrained"
    )
    for ax, name in zip(panels, names):
        shown = []
        for i, (r, label, x) in enumerate(zip(results, labels, xs)):
            y = np.asarray(r.summary[name], dtype=float)
            bad = np.asarray(r.summary.get("diverged", np.zeros(y.shape, bool)), dtype=bool)
            y = np.where(bad, np.nan, y)
            style = _style(i)
            ax.plot(x, y, marker="os^D"[i % 4], ms=3.5, label=label, **style)
            shown.append(y[np.isfinite(y) & (y > 0)])
            if bad.any():
                ax.plot(x[bad], np.full(bad.sum(), np.nan), ls="none")  # keep the x extent
        if name.endswith("_ratio"):
            ax.axhline(1.0, color="0.3", ls="--", lw=1.0, label="_1 = perfect model", zorder=1)
        values = np.concatenate(shown) if shown else np.array([])
        if values.size:
            log_axis(ax, "y", values)
        ax.set_ylabel(summary_label(name, results[0].config))
    reference = {float(model_value(r, r.axes[0])) if xlabel[:5] != "value" else 1.0
                 for r in results}
    for ax in panels:
        for ref in reference:
            ax.axvline(ref, color="0.5", ls=":", lw=1.2, zorder=1)
    panels[-1].set_xlabel(xlabel + "  (dotted: the model's value)")
    diverged = [int(np.sum(r.summary.get("diverged", 0))) for r in results]
    note = "" if not any(diverged) else "; diverged points left out: " + ", ".join(
        f"{n} of {lab}" for n, lab in zip(diverged, labels) if n
    )
    fig.suptitle(f"{_title(results)}: maps on one scale{note}")
    _figure_legend(fig, panels[0])
    return fig


def _figure_legend(fig, ax) -> None:
    """One legend for the figure, one entry per input, under the panels (above them it would
    sit on the title)."""
    handles, labels = ax.get_legend_handles_labels()
    wide = max((len(t) for t in labels), default=0) > 40  # long names: one a line
    fig.legend(handles, labels, loc="outside lower center",
               ncols=1 if wide else min(len(labels), 3), fontsize="small", frameon=False)


def compare_figure(results: Sequence, labels: Sequence[str] | None = None):
    """One figure of several results with shared axes (see the module's text).

    **Arguments:**

    - ``results``: two or more :class:`~fpijax.RunResult` (runs overlaid: error, r_des,
        σ_d, force), or two or more one-axis :class:`~fpijax.SweepResult` (σ_d's ratio and
        the tracking error on one scale), of one plant's units.
    - ``labels``: the legend names, one per result (default: what differs between their
        configs, :func:`difference_labels`).

    **Returns:**

    The matplotlib Figure.

    **Raises:**

    - `ValueError` for fewer than two results, a mix of runs and sweeps, a sweep of more
        than one axis (select down with ``result.sel``), or labels of the wrong count.
    """
    results = list(results)
    if len(results) < 2:
        raise ValueError(f"compare: got {len(results)} result(s); allowed: two or more")
    runs = all(isinstance(r, RunResult) for r in results)
    sweeps = all(isinstance(r, SweepResult) for r in results)
    if not (runs or sweeps):
        kinds = ", ".join(type(r).__name__ for r in results)
        raise ValueError(f"compare: got {kinds}; allowed: all runs or all one-axis sweeps")
    if sweeps:
        for r in results:
            if len(r.axes) != 1:
                raise ValueError(
                    f"compare: the sweep {r.config.name!r} has {len(r.axes)} axes; allowed: "
                    "one (select down first, e.g. result.sel(adaptive=True))"
                )
    if labels is None:
        swept = [r.axes[0].name for r in results] if sweeps else None
        labels = difference_labels([r.config for r in results], swept)
    labels = list(labels)
    if len(labels) != len(results):
        raise ValueError(f"compare: {len(labels)} labels for {len(results)} results")
    return _compare_runs(results, labels) if runs else _compare_maps(results, labels)


# ---------------------------------------------------------------------------------------
# Inputs: results, result directories, configs
# ---------------------------------------------------------------------------------------


def _is_result_directory(item) -> bool:
    if not isinstance(item, (str, Path)):
        return False
    path = Path(item)
    return path.is_dir() and any((path / f).is_file() for f in ("summary.json", "manifest.json"))


def expand(inputs: Sequence, vary: Mapping[str, Sequence] | None = None) -> list:
    """The inputs with ``vary`` applied: each config becomes one input per value.

    **Arguments:**

    - ``inputs``: results, result directories and configs (paths, mappings, Config).
    - ``vary``: key → values; each config input is run once per value (results and
        directories are kept as they are).

    **Returns:**

    A list of (input, overrides) pairs.
    """
    out = []
    for item in inputs:
        if not vary or isinstance(item, (RunResult, SweepResult)) or _is_result_directory(item):
            out.append((item, {}))
            continue
        for key, values in vary.items():
            for value in values:
                out.append((item, {key: value}))
    return out


def resolve(item, overrides: Mapping | None = None, runs: bool = False):
    """A result for one input: itself, a directory read back, or a config run.

    **Arguments:**

    - ``item``: a RunResult or SweepResult; a result directory; a config (a YAML path, a
        mapping or a Config).
    - ``overrides``: dotted keys → values applied to a config.
    - ``runs``: run the config's point even where it has a ``sweep:`` section.

    **Returns:**

    The result: a config with a ``sweep:`` section is swept unless ``runs``; any other is
    run.
    """
    if isinstance(item, (RunResult, SweepResult)):
        return item
    if _is_result_directory(item):
        from fpijax.io._results import load

        return load(item)
    from fpijax.config._load import load_config, normalize_overrides

    config = load_config(item, normalize_overrides(dict(overrides or {})))
    if config.sweep is not None and not runs:
        from fpijax.batch._sweep import sweep

        return sweep(config)
    from fpijax.batch._run import run

    return run(config)


def compare(*inputs, vary: Mapping[str, Sequence] | None = None,
            labels: Sequence[str] | None = None, out: str | Path | None = None,
            runs: bool | None = None, **overrides):
    """Several results in one figure with shared axes: runs overlaid, or maps on one scale.

    **Arguments:**

    - ``*inputs``: two or more results, result directories or configs (YAML paths,
        mappings, Config); configs are run (or swept, with a ``sweep:`` section).
    - ``vary``: key → values, each config input taken once per value (``{"controller.adaptive":
        [True, False]}`` compares adaptive with fixed from one config).
    - ``labels``: the legend names (default: what differs between the configs).
    - ``out``: a PNG path to write the figure to (atomically), or None.
    - ``runs``: run each config's point, its ``sweep:`` section unused (default: where
        ``vary`` is given, since it compares points; else configs with a ``sweep:`` section
        are swept).
    - ``**overrides``: keys applied to every config input, as ``section__key=value``
        (``simulation__t_end=2.0``) or ``**{"simulation.t_end": 2.0}``.

    **Returns:**

    The matplotlib Figure (:func:`compare_figure`).
    """
    pairs = expand(inputs, vary)
    runs = bool(vary) if runs is None else runs
    results = [resolve(item, {**overrides, **extra}, runs) for item, extra in pairs]
    fig = compare_figure(results, labels)
    if out is not None:
        from fpijax.io._figures import write_figure

        write_figure(Path(out), fig)
    return fig
