"""Figures checked through their matplotlib artists: curves drawn, units in the labels,
diverged and overflowed points marked. Short runs and small grids keep this fast."""

import ast
from pathlib import Path

import matplotlib
import numpy as np
import pytest

import fpijax
from fpijax import plots
from fpijax.batch._grid import Axis
from fpijax.config._load import load_config
from fpijax.io._results import SweepResult

PLOTS = Path(plots.__file__).parent


def _curves(ax) -> list:
    """The labelled lines (matplotlib names unlabelled ones, such as a zero line, '_child…')."""
    return [line for line in ax.get_lines() if not line.get_label().startswith("_")]


def _labels(ax) -> list[str]:
    return [line.get_label() for line in _curves(ax)]


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


_OVERFLOW_GIDS = ("value:overflow", "strip:overflow")


def _gid(ax, gid: str):
    """The one line of ``ax`` with this gid ('strip:diverged', 'value:overflow', ...), or
    None."""
    lines = [line for line in ax.get_lines() if line.get_gid() == gid]
    assert len(lines) <= 1, [line.get_label() for line in lines]
    return lines[0] if lines else None


def _hatched(ax):
    """The heatmap's hatched cells (a PatchCollection), or None."""
    found = [c for c in ax.collections if c.get_gid() == "beyond"]
    assert len(found) <= 1
    return found[0] if found else None


def _marker_line(ax, prefix: str):
    lines = [line for line in ax.get_lines() if line.get_label().startswith(prefix)]
    assert len(lines) == 1, _labels(ax)
    return lines[0]


# ---------------------------------------------------------------------------------------
# Run figures
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def duffing_run():
    return fpijax.run(None, **{"plant.type": "duffing", "plant.k3": 15.0, "simulation.t_end": 0.3})


@pytest.fixture(scope="module")
def arm2_run():
    return fpijax.run(None, **{"plant.type": "arm2", "plant.m2": 1.5, "simulation.t_end": 0.3})


def test_run_figures_one_output_carry_the_plant_units(duffing_run):
    figures = plots.run_figures(duffing_run)
    assert set(figures) == set(plots.RUN_FIGURES)
    for name, fig in figures.items():
        assert fig.axes and all(ax.get_lines() for ax in fig.axes), name
        if name != "phase":
            assert fig.axes[-1].get_xlabel() == "time t (s)", name
    (tracking,) = figures["tracking"].axes
    assert tracking.get_ylabel() == "output x (m)"
    assert {"nominal x_N", "controlled x"} <= set(_labels(tracking))
    assert any(label.startswith("free motion x") for label in _labels(tracking))
    (phase,) = figures["phase"].axes
    assert phase.get_xlabel() == "output x (m)" and phase.get_ylabel() == "rate (m/s)"
    assert figures["error"].axes[0].get_ylabel() == "error $e_0$ (m)"
    assert figures["force"].axes[0].get_ylabel() == "control input u (N)"
    responses = figures["responses"].axes[0]
    assert responses.get_ylabel() == "$y^{(2)}$ (m/s²)" and len(_curves(responses)) == 3
    states = figures["states"].axes
    assert [ax.get_ylabel() for ax in states] == ["x (m)", "v (m/s)"]
    # The plotted data are the traces themselves.
    controlled = _marker_line(tracking, "controlled")
    np.testing.assert_array_equal(controlled.get_ydata(), duffing_run.traces["x"])


def test_run_figures_two_outputs_draw_one_curve_per_component(arm2_run):
    figures = plots.run_figures(arm2_run)
    error = figures["error"].axes[0]
    assert error.get_ylabel() == "error $e_0$ (rad)"
    assert _labels(error) == ["q1", "q2"]
    assert _legend_texts(error) == ["q1", "q2"]
    for j, line in enumerate(_curves(error)):
        np.testing.assert_array_equal(line.get_ydata(), arm2_run.traces["error"][:, j])
    force = figures["force"].axes[0]
    assert force.get_ylabel() == "control input u (N m)" and len(_curves(force)) == 2
    assert _legend_texts(force) == ["q1", "q2"]
    tracking = figures["tracking"].axes[0]
    assert tracking.get_ylabel() == "outputs q1, q2 (rad)"
    for o in ("q1", "q2"):
        assert {f"nominal {o}_N", f"controlled {o}"} <= set(_labels(tracking))
    responses = figures["responses"].axes[0]
    assert responses.get_ylabel() == "$y^{(2)}$ (rad/s²)"
    assert len(_curves(responses)) == 6  # desired, deformed, realized × (q1, q2)
    assert any(text.endswith("q2") for text in _legend_texts(responses))
    assert len(figures["states"].axes) == 4
    assert figures["states"].axes[2].get_ylabel() == "w1 (rad/s)"


def test_a_traces_dict_is_matched_to_its_plant(arm2_run):
    assert plots.plant_of(arm2_run.traces) is arm2_run.config.plant_type
    fig = plots.run_figures(arm2_run.traces, only="force")
    assert fig.axes[0].get_ylabel() == "control input u (N m)"
    with pytest.raises(ValueError, match="unknown figure"):
        plots.run_figures(arm2_run, only="nope")


def test_bergman_run_units():
    run = fpijax.run(None, **{"plant.type": "bergman", "simulation.t_end": 20.0})
    figures = plots.run_figures(run)
    assert figures["tracking"].axes[0].get_ylabel() == "output G (mg/dL)"
    assert figures["tracking"].axes[0].get_xlabel() == "time t (min)"
    assert figures["force"].axes[0].get_ylabel() == "control input u (µU/min)"
    assert figures["responses"].axes[0].get_ylabel() == "$y^{(3)}$ (mg/dL/min³)"
    assert [ax.get_ylabel() for ax in figures["states"].axes][2] == "I (µU/mL)"


def test_run_metrics_draw_the_exact_model_floor(duffing_run):
    ax = plots.plot_metrics(duffing_run)
    floors = [line for line in ax.get_lines() if line.get_label().startswith("exact-model floor")]
    assert len(floors) == 2
    s = duffing_run.summary
    expected = s["sigma_d_max"] / s["sigma_d_ratio"]
    np.testing.assert_allclose(floors[0].get_ydata()[0], expected, rtol=1e-12)
    assert "×" in floors[0].get_label() and "rad" in floors[0].get_label()


# ---------------------------------------------------------------------------------------
# Sweep maps
# ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sweep_1d():
    # k3 = 4000 N/m^3 drives the error past the 1 cm limit: that point diverges.
    return fpijax.sweep(
        {
            "plant": {"type": "duffing"},
            "simulation": {"t_end": 0.5, "error_limit": 1e-2},
            "sweep": {"plant.k3": {"values": [0.0, 10.0, 20.0, 4000.0]}},
        }
    )


@pytest.fixture(scope="module")
def sweep_2d():
    # m = 0.2 kg overflows (a model five times too heavy); k3 = 4000 N/m^3 diverges.
    return fpijax.sweep(
        {
            "plant": {"type": "duffing"},
            "simulation": {"t_end": 0.5, "error_limit": 1e-2},
            "sweep": {
                "plant.m": {"values": [0.2, 1.0, 2.0]},
                "plant.k3": {"values": [10.0, 20.0, 4000.0]},
            },
        }
    )


@pytest.fixture(scope="module")
def sweep_flag():
    # A boolean axis beside a continuous one (as sweeps/friction.yaml): the non-adaptive
    # controller diverges at m = 8 kg, the adaptive one overflows at m = 0.2 kg.
    return fpijax.sweep(
        {
            "plant": {"type": "duffing", "k3": 20.0},
            "simulation": {"t_end": 0.5, "error_limit": 1e-2},
            "sweep": {
                "controller.adaptive": {"values": [False, True]},
                "plant.m": {"values": [0.2, 0.5, 1.0, 2.0, 8.0]},
            },
        }
    )


def _with_ratios(result):
    """The result with the SPEC §8 ratios: the engine's where it gives them, else built by
    hand from its raw summaries and its floor (every point of these grids shares the
    config's model and controller but sweep_flag's), so the figures' tests do not depend on
    the engine providing them."""
    summary = dict(result.summary)
    for metric in ("d", "q"):
        summary.setdefault(
            f"sigma_{metric}_ratio",
            np.asarray(summary[f"sigma_{metric}_max"]) / result.floor[f"sigma_{metric}_max"],
        )
    summary.setdefault("floor_diverged", np.zeros_like(np.asarray(summary["diverged"])))
    return SweepResult(result.config, result.axes, summary, result.floor, result.manifest)


def _without_ratios(result):
    drop = ("sigma_d_ratio", "sigma_q_ratio", "floor_diverged")
    summary = {k: v for k, v in result.summary.items() if k not in drop}
    return SweepResult(result.config, result.axes, summary, result.floor, result.manifest)


def _labelled_ticks(ax, which: str) -> list[str]:
    """Tick labels shown inside the view (after a draw)."""
    ax.figure.canvas.draw()
    lo, hi = sorted(getattr(ax, f"get_{which}lim")())
    axis = getattr(ax, f"{which}axis")
    return [
        t.get_text()
        for t, loc in zip(axis.get_majorticklabels(), axis.get_majorticklocs())
        if t.get_text() and lo <= loc <= hi
    ]


def _has_unit(label: str) -> bool:
    return label.endswith(")") and "(" in label


def test_map_1d_reads_the_ratio_with_the_perfect_model_line(sweep_1d):
    result = _with_ratios(sweep_1d)
    assert result.summary["diverged"].tolist() == [False, False, False, True]
    assert plots.map_summaries(result) == ("sigma_d_ratio", "error_max")
    fig = plots.plot_sweep(result)
    ratio, error = fig.axes
    for ax in fig.axes:
        assert ax.get_xlabel() == "plant.k3 (N/m³)"
        crosses = _marker_line(ax, "diverged")
        assert crosses.get_marker() == "x" and crosses.get_label() == "diverged (1)"
        np.testing.assert_array_equal(crosses.get_xdata(), [4000.0])
        model = _marker_line(ax, "model's value")
        assert model.get_label() == "model's value (k3 = 10 N/m³)"
        assert model.get_xdata()[0] == 10.0
    assert ratio.get_ylabel() == "max $\\sigma_d$ / exact-model floor (-)"
    assert ratio.get_yscale() == "log"
    curve = _marker_line(ratio, "sigma_d_ratio")
    y = curve.get_ydata()
    np.testing.assert_allclose(y[:3], result.summary["sigma_d_ratio"][:3])
    assert np.isnan(y[3])  # the diverged point leaves the curve
    perfect = _marker_line(ratio, "1 = indistinguishable")
    assert perfect.get_ydata()[0] == 1.0
    # σ_q/σ_d is one constant here: no σ_q curve repeats σ_d's.
    assert not any(label.startswith("sigma_q") for label in _labels(ratio))
    # The error panel has no "floor" that errors could sit below; it names the exact
    # model's own error instead.
    assert error.get_ylabel() == "max $|e_0|$ (m)"
    assert not any("floor" in label for label in _labels(error))
    exact = _marker_line(error, "error with the exact model")
    assert exact.get_ydata()[0] == result.floor["error_max"]
    assert "1 diverged" in fig._suptitle.get_text()
    assert "exact-model floor" in fig._suptitle.get_text()


def test_raw_sigma_stays_available_with_each_points_floor(sweep_1d):
    result = _with_ratios(sweep_1d)
    ax = result.plot("sigma_d_max").axes[0]
    assert ax.get_ylabel() == "max $\\sigma_d$ (rad)"
    floor = _marker_line(ax, "exact-model floor (plant = model)")
    np.testing.assert_allclose(floor.get_ydata()[0], result.floor["sigma_d_max"], rtol=1e-12)
    assert floor.get_label().endswith(" rad")


def test_results_without_ratios_fall_back_on_raw_sigma(sweep_1d):
    result = _without_ratios(sweep_1d)
    assert plots.map_summaries(result) == ("sigma_d_max", "error_max")
    ax = plots.plot_sweep(result).axes[0]
    assert ax.get_ylabel() == "max $\\sigma_d$ (rad)"
    floor = _marker_line(ax, "exact-model floor (plant = model)")
    assert floor.get_ydata()[0] == result.floor["sigma_d_max"]


def test_map_2d_heatmap_units_and_markers(sweep_2d):
    result = _with_ratios(sweep_2d)
    diverged = result.summary["diverged"]
    overflowed = (result.summary["overflow"] > 0) & ~diverged
    assert diverged[:, 2].all() and diverged.sum() == 3 and overflowed.sum() == 2
    ax = plots.plot_sweep_2d(result, "error_max")
    meshes = [c for c in ax.collections if isinstance(c, matplotlib.collections.QuadMesh)]
    assert len(meshes) == 1
    shown = meshes[0].get_array()
    assert shown.shape == (3, 3) and shown.mask[:, 2].all() and not shown.mask[:, :2].any()
    assert ax.get_xlabel() == "plant.k3 (N/m³)" and ax.get_ylabel() == "plant.m (kg)"
    assert ax.get_title() == "max $|e_0|$ (m)"
    colorbar = ax.figure.axes[-1]
    assert colorbar.get_ylabel().splitlines()[0] == "max $|e_0|$ (m)"
    crosses = _marker_line(ax, "diverged")
    assert crosses.get_label() == "diverged (3)"
    np.testing.assert_array_equal(crosses.get_xdata(), [4000.0] * 3)
    # Overflow is circled whether or not the point also diverged: each overflowed cell once.
    every_overflow = result.summary["overflow"] > 0
    circles = _marker_line(ax, "overflow")
    assert circles.get_label() == f"overflow, input clipped at D ({every_overflow.sum()})"
    assert circles.get_marker() == "o"
    assert sorted(zip(circles.get_xdata(), circles.get_ydata())) == sorted(
        (k3, m)
        for m, k3 in zip(
            *(np.asarray(a.values)[i] for a, i in zip(result.axes, np.nonzero(every_overflow)))
        )
    )
    star = _marker_line(ax, "model's values")
    assert star.get_label() == "model's values (m = 1 kg, k3 = 10 N/m³)"
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (10.0, 1.0)
    # The overflowed cells' errors lie above the regular cells' scale: hatched, and said so.
    hatched = _hatched(ax)
    assert hatched is not None and len(hatched.get_paths()) == 2
    assert "hatched: above" in colorbar.get_ylabel()
    assert set(_legend_texts(ax)) == {
        crosses.get_label(),
        circles.get_label(),
        star.get_label(),
        hatched.get_label(),
    }
    # The default figure: the ratio first, then the error, each with its colour bar.
    fig = plots.plot_sweep(result)
    names = plots.map_summaries(result)
    assert names[0] == "sigma_d_ratio" and names[-1] == "error_max"
    assert len(fig.axes) == 2 * len(names)
    assert fig.axes[0].get_title() == "max $\\sigma_d$ / exact-model floor (-)"
    for panel in fig.axes:
        assert _has_unit((panel.get_xlabel() or panel.get_ylabel()).splitlines()[0])


def test_boolean_axis_beside_another_gives_one_curve_per_value(sweep_flag):
    result = _with_ratios(sweep_flag)
    assert plots.map_summaries(result)[0] == "sigma_d_ratio"
    fig = plots.plot_sweep(result)
    assert not any(
        isinstance(c, matplotlib.collections.QuadMesh) for ax in fig.axes for c in ax.collections
    )  # never a two-row heatmap
    m = [0.2, 0.5, 1.0, 2.0, 8.0]
    for ax, name in zip(fig.axes, plots.map_summaries(result)):
        assert ax.get_xlabel() == "plant.m (kg)"
        assert _has_unit(ax.get_ylabel())
        false, true = _marker_line(ax, "adaptive = false"), _marker_line(ax, "adaptive = true")
        np.testing.assert_array_equal(false.get_xdata()[:4], m[:4])  # m = 8 kg diverged
        np.testing.assert_array_equal(true.get_xdata(), m)
        np.testing.assert_allclose(true.get_ydata(), result.summary[name][1])
        assert np.isnan(false.get_ydata()[-1])  # diverged
        # The diverged point is on the strip, named by its controller's value.
        crosses = _marker_line(ax, "diverged")
        assert crosses.get_label() == "diverged, adaptive = false (1)"
        assert crosses.get_xdata().tolist() == [8.0] and crosses.get_gid() == "strip:diverged"
        overflowed = result.summary["overflow"] > 0
        circles = [line for line in ax.get_lines() if line.get_gid() in _OVERFLOW_GIDS]
        assert sum(len(c.get_xdata()) for c in circles) == overflowed.sum()
        assert _legend_texts(ax).count(f"overflow, input clipped at D ({overflowed.sum()})") == 1
        assert _marker_line(ax, "model's value").get_label() == "model's value (m = 1 kg)"
    # Raw σ_d: each controller's own exact-model floor.
    ax = plots.plot_sweep_2d(result, "sigma_d_max")
    floors = [line for line in ax.get_lines() if "exact-model floor" in line.get_label()]
    assert [f.get_label().split(": ")[0] for f in floors] == [
        "exact-model floor (plant = model), adaptive = false",
        "exact-model floor (plant = model), adaptive = true",
    ]


def _synthetic(config, axes, **summary):
    shape = tuple(a.values.size for a in axes)
    full = {n: np.full(shape, 1e-3) for n in ("sigma_d_max", "sigma_q_max", "error_max")}
    full.update(sigma_d_ratio=np.full(shape, 10.0), sigma_q_ratio=np.full(shape, 10.0))
    full.update(diverged=np.zeros(shape, bool), overflow=np.zeros(shape, int))
    full.update(floor_diverged=np.zeros(shape, bool))
    full.update(summary)
    floor = {"sigma_d_max": 1e-4, "sigma_q_max": 1e-4, "error_max": 1e-3}
    return SweepResult(config, tuple(axes), full, floor, {})


def _axis(key, values):
    values = np.asarray(values, dtype=float)
    return Axis(key, (key,), values, {key: values})


def test_a_boolean_axis_alone_is_drawn_as_markers():
    config = load_config({"plant": {"type": "bergman"}})
    result = _synthetic(
        config,
        [_axis("controller.adaptive", [0.0, 1.0])],
        sigma_d_ratio=np.array([1.0, 3.0]),
        diverged=np.array([True, False]),
    )
    for name in ("sigma_d_ratio", "error_max"):
        ax = plots.plot_sweep_1d(result, name)
        assert [t.get_text() for t in ax.get_xticklabels()] == ["false", "true"]
        curve = _marker_line(ax, name)
        assert curve.get_linestyle() == "None" and curve.get_marker() == "o"  # no line
        assert _marker_line(ax, "diverged").get_xdata().tolist() == [0.0]
        assert not any(label.startswith(("model's", "config's")) for label in _labels(ax))
    assert ax.get_ylabel() == "max $|e_0|$ (mg/dL)"


def test_config_value_of_a_controller_axis_is_named_with_its_value():
    config = load_config({"plant": {"type": "bergman"}})
    result = _synthetic(config, [_axis("controller.lam", [0.25, 0.5, 1.0])])
    ax = plots.plot_sweep_1d(result)
    line = _marker_line(ax, "config's value")
    assert line.get_label() == f"config's value (lam = {config.controller.lam:g})"


def test_sigma_q_appears_only_where_it_adds_information():
    config = load_config(None)
    m2, kc = _axis("plant.m2", [0.5, 1.0, 2.0]), _axis("plant.kc", [50.0, 100.0, 200.0])
    d = np.array([[30.0, 3.0, 40.0], [20.0, 1.0, 20.0], [50.0, 4.0, 60.0]])
    alike = _synthetic(config, [m2, kc], sigma_d_ratio=d, sigma_q_ratio=0.1 * d)
    assert plots.map_summaries(alike) == ("sigma_d_ratio", "error_max")
    q = d * np.array([[1.0, 5.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    differs = _synthetic(config, [m2, kc], sigma_d_ratio=d, sigma_q_ratio=q)
    assert plots.map_summaries(differs) == ("sigma_d_ratio", "sigma_q_ratio", "error_max")
    # Overflowed points do not count: their metrics are saturated.
    overflow = np.zeros((3, 3), int)
    overflow[0, 1] = 7
    saturated = _synthetic(config, [m2, kc], sigma_d_ratio=d, sigma_q_ratio=q, overflow=overflow)
    assert plots.map_summaries(saturated) == ("sigma_d_ratio", "error_max")
    # On a 1-D map σ_q's ratio becomes a second curve on σ_d's panel.
    one = _synthetic(config, [m2], sigma_d_ratio=d[0], sigma_q_ratio=q[0])
    ax = plots.plot_sweep_1d(one)
    np.testing.assert_array_equal(_marker_line(ax, "sigma_q_ratio").get_ydata(), q[0])
    assert ax.get_ylabel() == "max $\\sigma_d$, $\\sigma_q$ / exact-model floor (-)"


def test_a_diverged_floor_run_is_marked():
    config = load_config(None)
    m2 = _axis("plant.m2", [0.5, 1.0, 2.0])
    result = _synthetic(
        config,
        [m2],
        sigma_d_ratio=np.array([5.0, 1.0, np.nan]),
        floor_diverged=np.array([False, False, True]),
    )
    ax = plots.plot_sweep_1d(result)
    triangles = _marker_line(ax, "floor run diverged")
    assert triangles.get_label() == "floor run diverged: no ratio (1)"
    assert triangles.get_xdata().tolist() == [2.0]
    assert "1 with a diverged floor run" in plots.plot_sweep(result)._suptitle.get_text()


def test_overflow_is_circled_on_a_1d_map_and_log_axes_follow_geometric_grids():
    config = load_config({"plant": {"type": "bergman"}})
    p3 = 5.035e-5 * np.geomspace(0.25, 4.0, 5)
    overflow = np.array([0, 0, 0, 0, 12])
    result = _synthetic(config, [_axis("plant.p3", p3)], overflow=overflow)
    ax = plots.plot_sweep_1d(result)
    circles = _marker_line(ax, "overflow")
    assert circles.get_label() == "overflow, input clipped at D (1)"
    np.testing.assert_allclose(circles.get_xdata(), [p3[-1]])
    assert ax.get_xscale() == "log"  # a factor 16, spaced geometrically
    assert ax.get_xlabel() == "plant.p3 (1/min² per µU/mL)"
    assert len(_labelled_ticks(ax, "x")) >= 3


def test_log_axes_are_labelled_even_over_less_than_a_decade():
    config = load_config(None)
    m2 = _axis("plant.m2", [0.9, 1.0, 1.1])
    result = _synthetic(config, [m2], sigma_d_ratio=np.array([1.3, 1.1, 1.4]))
    ax = plots.plot_sweep_1d(result)
    assert ax.get_yscale() == "log"
    labels = _labelled_ticks(ax, "y")
    assert len(labels) >= 3, labels
    assert all(any(ch.isdigit() for ch in t) for t in labels)
    assert plots.log_tick_values(1.14e-5, 1.37e-5).size >= 3
    assert plots.log_tick_values(0.999, 1.001).size >= 3
    assert 3 <= plots.log_tick_values(1e-6, 1e3).size <= 8


def test_sweep_figures_slice_three_axes_at_the_model_values(sweep_2d):
    extra = _axis("controller.lam", [0.25, 0.5])
    summary = {k: np.stack([v, v], axis=-1) for k, v in sweep_2d.summary.items()}
    result = SweepResult(sweep_2d.config, (*sweep_2d.axes, extra), summary, sweep_2d.floor, {})
    figures = plots.sweep_figures(result)
    assert set(figures) == {
        "map_plant-m_plant-k3",
        "map_plant-m_controller-lam",
        "map_plant-k3_controller-lam",
    }
    with pytest.raises(ValueError, match="select down"):
        plots.plot_sweep(result)


def test_model_value_from_manifest_or_config():
    config = load_config({"plant": {"type": "two_mass", "b1": 0.5}, "model": {"m2": 1.2}})
    m2, b1 = _axis("plant.m2", [1.0, 2.0]), _axis("plant.b1", [0.0, 1.0])
    bare = _synthetic(config, [m2])
    assert plots.model_value(bare, m2) == 1.2
    assert plots.model_value(bare, b1) == 0.0  # plant-only: the model form lacks it
    manifest = {"axes": [{"name": "plant.m2", "model_value": 1.7}]}
    noted = SweepResult(config, (m2,), bare.summary, {}, manifest)
    assert plots.model_value(noted, m2) == 1.7
    tied = Axis("k", ("plant.k1", "plant.k2"), np.array([50.0, 100.0]), {})
    assert plots.axis_label(tied, config) == "k = plant.k1 = plant.k2 (N/m)"
    assert plots.axis_label(_axis("plant.k6", [1.0, 2.0]), config) == "plant.k6 (N/m⁶)"


def test_pretty_unit():
    assert plots.pretty_unit("N/m^3") == "N/m³"
    assert plots.pretty_unit("1/min^2 per uU/mL") == "1/min² per µU/mL"
    assert plots.pretty_unit("m s^-1") == "m s⁻¹"
    assert plots.pretty_unit("") == ""


def test_plots_never_import_the_engine():
    # The figures read results, declarations and units; the result protocol is how they
    # are registered (the analyses' result classes live in their analysis modules). Nothing
    # that simulates: no core loop, no batch.
    allowed = (
        "fpijax.plots", "fpijax._names", "fpijax._plant", "fpijax.plants", "fpijax._units",
        "fpijax._result", "fpijax._run_result", "fpijax._sweep_result", "fpijax.analysis",
        "fpijax.config._model_value",  # a config's arithmetic, shared with the sweep
    )
    # compare's inputs may be directories (read back) and configs (run): only its resolve()
    # reaches io and batch, and only when it is given one; the figures themselves do not.
    resolving = ("fpijax.io._results", "fpijax.io._figures", "fpijax.config._load",
                 "fpijax.batch._run", "fpijax.batch._sweep")
    for path in PLOTS.glob("*.py"):
        own = allowed + (resolving if path.name == "_compare.py" else ())
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                modules = [node.module]
            elif isinstance(node, ast.Import):
                modules = [a.name for a in node.names]
            else:
                continue
            for module in modules:
                if module.startswith("fpijax"):
                    assert module.startswith(own), f"{path.name} imports {module}"


def test_traces_of_an_unregistered_plant_still_plot_without_units():
    t = np.linspace(0.0, 1.0, 11)
    traces = {"t": t, "z": t, "z_nominal": t, "z_nominal_rate": np.ones_like(t), "z_free": 0 * t}
    traces.update({n: 0 * t for n in ("error", "force", "r_des", "r_def", "r_real", "phi")})
    traces.update(sigma_d=t + 1e-3, sigma_q=t + 1e-4)
    figures = plots.run_figures(traces)
    tracking = figures["tracking"].axes[0]
    assert tracking.get_ylabel() == "output z" and tracking.get_xlabel() == "time t"
    assert {"nominal z_N", "controlled z"} <= set(_labels(tracking))
    assert figures["responses"].axes[0].get_ylabel() == "$y^{(r)}$"


# ---------------------------------------------------------------------------------------
# Honest marks: points without a value, clipping, the colour scale's limits, the floor
# ---------------------------------------------------------------------------------------


def _strip_top(ax) -> float:
    """The bottom edge of the strip (axes fraction): data must stay below it."""
    (band,) = [p for p in ax.patches if p.get_gid() == "strip"]
    return band.get_y()


def _axes_fraction(ax, y) -> np.ndarray:
    """Data y values as fractions of the axes height (after a draw)."""
    ax.figure.canvas.draw()
    pts = ax.transData.transform(np.column_stack([np.ones_like(y), y]))
    return ax.transAxes.inverted().transform(pts)[:, 1]


def _m2_with_divergence():
    """Eight m2 points, four diverged (with invented finite values the map must not draw),
    one of them overflowed too, one regular point overflowed; σ_q/σ_d varies (two curves)."""
    config = load_config(None)
    m2 = _axis("plant.m2", [0.5, 0.7, 0.9, 1.0, 1.2, 1.5, 1.8, 2.0])
    d = np.array([40.0, 20.0, 5.0, 1.0, 8.0, 30.0, 60.0, 90.0])
    q = d * np.array([1.0, 1.0, 1.0, 1.0, 4.0, 9.0, 1.0, 1.0])
    diverged = np.array([True, True, False, False, False, False, True, True])
    d[diverged], q[diverged] = 1e6, 1e6  # what a diverged run's summaries may hold
    overflow = np.array([7, 0, 0, 0, 0, 3, 0, 0])
    return _synthetic(
        config, [m2], sigma_d_ratio=d, sigma_q_ratio=q, diverged=diverged, overflow=overflow
    )


def test_diverged_points_sit_on_the_strip_each_counted_once():
    result = _m2_with_divergence()
    ax = plots.plot_sweep_1d(result)
    assert {"sigma_d_ratio", "sigma_q_ratio"} <= set(_labels(ax))  # two curves
    crosses = _gid(ax, "strip:diverged")
    assert crosses.get_label() == "diverged (4)"  # 4 points, not 8 (σ_d's and σ_q's)
    assert _legend_texts(ax).count("diverged (4)") == 1
    assert crosses.get_xdata() == pytest.approx([0.5, 0.7, 1.8, 2.0])
    assert _gid(ax, "value:diverged") is None  # never at a height of their own
    # On the strip: in axes fraction, above the data; the data keep below it.
    top = _strip_top(ax)
    assert all(top < y < 1.0 for y in crosses.get_ydata())
    for name in ("sigma_d_ratio", "sigma_q_ratio"):
        y = _marker_line(ax, name).get_ydata()
        assert np.isnan(y[result.summary["diverged"]]).all()
        assert (_axes_fraction(ax, y[np.isfinite(y)]) < top).all()
    # No data line reaches the invented values, and no tick is labelled inside the strip.
    data = [line for line in ax.get_lines() if line.get_transform() == ax.transData]
    assert max(np.nanmax(np.asarray(line.get_ydata(), float)) for line in data) < 1e6
    ticks = [t for t in ax.yaxis.get_majorticklocs() if ax.get_ylim()[0] <= t]
    assert (_axes_fraction(ax, np.array(ticks)) <= top + 1e-9).all()
    assert "4 diverged" in plots.plot_sweep(result)._suptitle.get_text()


def test_an_overflowed_and_diverged_point_shows_both():
    result = _m2_with_divergence()
    ax = plots.plot_sweep_1d(result)
    on_strip, at_value = _gid(ax, "strip:overflow"), _gid(ax, "value:overflow")
    assert on_strip.get_xdata() == pytest.approx([0.5])  # diverged after overflowing
    assert _gid(ax, "strip:diverged").get_xdata()[0] == pytest.approx(0.5)
    np.testing.assert_allclose(on_strip.get_ydata(), _gid(ax, "strip:diverged").get_ydata()[:1])
    # The regular overflowed point is circled once, at its σ_d value, although two curves
    # show it; one legend entry counts both overflowed points.
    assert at_value.get_xdata() == pytest.approx([1.5])
    assert at_value.get_ydata() == pytest.approx([result.summary["sigma_d_ratio"][5]])
    assert _legend_texts(ax).count("overflow, input clipped at D (2)") == 1
    title = plots.plot_sweep(result)._suptitle.get_text()
    assert "2 overflowed (1 of them diverged)" in title
    # The same on a heatmap: the diverged cell is crossed and circled.
    config = load_config(None)
    m2, kc = _axis("plant.m2", [0.5, 1.0, 2.0]), _axis("plant.kc", [50.0, 100.0, 200.0])
    diverged = np.zeros((3, 3), bool)
    overflow = np.zeros((3, 3), int)
    diverged[2, 0] = overflow[2, 0] = overflow[0, 2] = True
    heat = _synthetic(config, [m2, kc], diverged=diverged, overflow=overflow)
    ax = plots.plot_sweep_2d(heat, "sigma_d_ratio")
    crosses, circles = _marker_line(ax, "diverged"), _marker_line(ax, "overflow")
    assert list(zip(crosses.get_xdata(), crosses.get_ydata())) == [(50.0, 2.0)]
    assert sorted(zip(circles.get_xdata(), circles.get_ydata())) == [(50.0, 2.0), (200.0, 0.5)]
    assert circles.get_label() == "overflow, input clipped at D (2)"


def test_start_failed_points_have_their_own_mark():
    config = load_config(None)
    m2 = _axis("plant.m2", [0.5, 1.0, 1.5, 2.0])
    result = _synthetic(
        config,
        [m2],
        sigma_d_ratio=np.array([np.nan, 1.0, 5.0, 1e6]),
        start_failed=np.array([True, False, False, False]),
        diverged=np.array([True, False, False, True]),  # counted once, as failed to start
    )
    ax = plots.plot_sweep_1d(result)
    failed = _gid(ax, "strip:start_failed")
    assert failed.get_label() == "start failed (1)" and failed.get_xdata() == pytest.approx([0.5])
    assert _gid(ax, "strip:diverged").get_label() == "diverged (1)"
    assert _gid(ax, "strip:diverged").get_xdata() == pytest.approx([2.0])
    assert "1 failed to start, 1 diverged" in plots.plot_sweep(result)._suptitle.get_text()


def test_curves_put_each_values_diverged_points_on_its_own_strip_row():
    config = load_config({"plant": {"type": "duffing"}})
    flag, m = _axis("controller.adaptive", [0.0, 1.0]), _axis("plant.m", [0.5, 1.0, 2.0])
    diverged = np.array([[True, False, True], [False, False, True]])
    result = _synthetic(config, [flag, m], diverged=diverged)
    ax = plots.plot_sweep_curves(result, "sigma_d_ratio")
    false = _marker_line(ax, "diverged, adaptive = false")
    true = _marker_line(ax, "diverged, adaptive = true")
    assert false.get_label().endswith("(2)") and true.get_label().endswith("(1)")
    assert false.get_xdata() == pytest.approx([0.5, 2.0]) and true.get_xdata() == pytest.approx(
        [2.0]
    )
    assert false.get_ydata()[0] != true.get_ydata()[0]  # two rows of the strip


def test_points_whose_sigma_q_is_a_bound_are_boxed_on_sigma_qs_curve():
    result = _m2_with_divergence()
    overflow_q = np.zeros(8, int)
    overflow_q[[0, 4]] = 5  # point 0 also diverged: it has no σ_q value to box
    summary = dict(result.summary, overflow_q=overflow_q)
    result = SweepResult(result.config, result.axes, summary, result.floor, {})
    ax = plots.plot_sweep_1d(result)
    boxes = _gid(ax, "value:overflow_q")
    assert boxes.get_xdata() == pytest.approx([1.2])
    assert boxes.get_ydata() == pytest.approx([summary["sigma_q_ratio"][4]])
    assert boxes.get_label().endswith("clipped at $D_q$ (1)")


def test_cells_beyond_the_colour_scale_are_hatched_and_the_bar_says_so():
    # As sweeps/duffing_m_k3.yaml: a band of overflowed cells far above the regular ones.
    config = load_config({"plant": {"type": "duffing"}})
    m, k3 = _axis("plant.m", [0.2, 0.25, 0.5, 1.0, 2.0]), _axis("plant.k3", [0.0, 10.0, 20.0, 30.0])
    ratio = np.array(
        [
            [2.4e4] * 4,
            [2.3e4] * 4,
            [1500.0, 60.0, 1700.0, 3400.0],
            [1600.0, 1.0, 1650.0, 3300.0],
            [1800.0, 200.0, 1300.0, 2600.0],
        ]
    )
    overflow = np.zeros((5, 4), int)
    overflow[:2] = 19900
    result = _synthetic(config, [m, k3], sigma_d_ratio=ratio, overflow=overflow)
    ax = plots.plot_sweep_2d(result, "sigma_d_ratio")
    hatched = _hatched(ax)
    assert len(hatched.get_paths()) == 8  # exactly the cells above the scale
    assert hatched.get_hatch() and hatched.get_label() in _legend_texts(ax)
    assert hatched.get_label().endswith("above 3400 (8)")
    bar = ax.figure.axes[-1]
    assert bar.get_ylabel().endswith("hatched: above 3400")
    ax.figure.canvas.draw()
    ticks = bar.yaxis.get_majorticklocs()
    assert max(ticks) == pytest.approx(3400.0)  # the top reads as the data's, not 2000
    assert min(ticks) == pytest.approx(1.0)
    # Every regular cell keeps a colour of its own: the scale spans them all.
    mesh = next(c for c in ax.collections if isinstance(c, matplotlib.collections.QuadMesh))
    assert (mesh.norm.vmin, mesh.norm.vmax) == (1.0, 3400.0)
    # A map whose cells all lie on the scale has nothing hatched.
    regular = _synthetic(config, [m, k3], sigma_d_ratio=ratio[2:].repeat(2, 0)[:5])
    ax = plots.plot_sweep_2d(regular, "sigma_d_ratio")
    assert _hatched(ax) is None and "hatched" not in ax.figure.axes[-1].get_ylabel()


def test_the_exact_map_reads_the_floor_in_rad():
    # sweeps/exact.yaml: plant = model at every point, so every ratio is exactly 1.
    config = load_config(None)
    result = _synthetic(
        config,
        [_axis("controller.adaptive", [0.0, 1.0])],
        sigma_d_max=np.array([4.039e-4, 4.059e-4]),
        sigma_d_ratio=np.ones(2),
        sigma_q_ratio=np.ones(2),
    )
    assert plots.map_summaries(result) == ("sigma_d_max", "error_max")
    fig = plots.plot_sweep(result)
    ax = fig.axes[0]
    assert ax.get_ylabel().endswith("max $\\sigma_d$ (rad)")
    curve = _marker_line(ax, "sigma_d_max")
    np.testing.assert_array_equal(curve.get_ydata(), [4.039e-4, 4.059e-4])
    assert not any(line.get_ydata()[0] == 1.0 for line in _curves(ax))  # no flat ratio
    assert not any("floor of each point" in label for label in _labels(ax))
    assert sorted(t.get_text() for t in ax.texts if t.get_text().endswith("rad")) == [
        "4.04e-4 rad",
        "4.06e-4 rad",
    ]
    lo, hi = ax.get_ylim()
    assert hi / lo >= 10.0  # a 0.5 % difference does not fill the panel
    assert "exact-model floor" in fig._suptitle.get_text()


def test_run_figures_mark_the_divergence_time():
    run = fpijax.run(
        None,
        **{
            "plant.type": "duffing",
            "plant.k3": 4000.0,
            "simulation.t_end": 0.5,
            "simulation.error_limit": 1e-2,
        },
    )
    t_div = run.summary["t_diverged"]
    assert run.summary["diverged"] and 0.0 < t_div < 0.5
    figures = plots.run_figures(run)
    for name, fig in figures.items():
        if name == "phase":
            cross = _gid(fig.axes[0], "diverged")
            assert cross.get_label() == f"diverged at t = {plots.number(t_div)} s"
            continue
        for ax in fig.axes:
            lines = [line for line in ax.get_lines() if line.get_gid() == "diverged"]
            assert len(lines) == 1, name
            assert lines[0].get_xdata()[0] == pytest.approx(t_div)
        label = f"diverged at t = {plots.number(t_div)} s"
        assert label in _legend_texts(fig.axes[0]), name
    # A bare traces dict knows it too: the traces are NaN from the diverging cycle on.
    assert plots.divergence_time(run.traces) == pytest.approx(t_div)
    assert (
        plots.divergence_time(
            fpijax.run(None, **{"plant.type": "duffing", "simulation.t_end": 0.1})
        )
        is None
    )


def test_cycles_clipped_at_d_q_are_counted_and_marked(duffing_run):
    # As `fpijax run sweeps/m2_kc.yaml --set plant.m2=2 --set plant.kc=2000`: cycles whose
    # force was clipped at D_q (σ_q exactly 0 where Q and Q̂ both clip), then divergence.
    traces = {k: np.array(v, dtype=float) for k, v in duffing_run.traces.items()}
    n = traces["t"].size
    clipped = np.arange(n - 40, n - 10)
    end = n - 10
    traces["q_clipped"][:] = 0.0
    traces["q_clipped"][clipped] = 1.0
    traces["r_clipped"][:] = 0.0
    traces["r_clipped"][clipped[-5:]] = 1.0
    traces["sigma_q"][clipped[1:]] = 0.0
    for name, values in traces.items():
        if name != "t" and not name.endswith(("_nominal", "_nominal_rate")):
            values[end:] = np.nan
    summary = dict(duffing_run.summary, diverged=True, t_diverged=float(traces["t"][end]))
    run = fpijax.RunResult(duffing_run.config, summary, traces)
    ax = plots.plot_metrics(run)
    q = _gid(ax, "clip:q_clipped")
    assert len(q.get_xdata()) == 30
    np.testing.assert_array_equal(q.get_xdata(), traces["t"][clipped])
    assert "(30 cycles, $\\sigma_q$ = 0 on 29)" in q.get_label()
    assert q.get_label() in _legend_texts(ax)
    r = _gid(ax, "clip:r_clipped")
    assert len(r.get_xdata()) == 5 and "(5 cycles)" in r.get_label()
    sigma_q = _marker_line(ax, "force-based")
    assert np.isnan(sigma_q.get_ydata()[clipped[1:]]).all()  # zeros are not drawn on a log axis
    force = plots.plot_force(run)
    assert len(_gid(force, "clip:q_clipped").get_xdata()) == 30
    assert any("(30 cycles)" in text for text in _legend_texts(force))
    assert _gid(force, "diverged").get_xdata()[0] == summary["t_diverged"]
    # A run without clipping has no such marks.
    assert _gid(plots.plot_metrics(duffing_run), "clip:q_clipped") is None


def _bis_plant():
    """A tiny anaesthesia-like plant whose output, BIS = 100 − emax·c, is no state."""

    def field(s, u, p):
        (c,) = s
        return (-p.ke * c + u,)

    return fpijax.Plant(
        name="bis_test",
        states=("c",),
        outputs=("BIS",),
        order=1,
        params={
            "ke": fpijax.Param(0.5, "1/min", 0.0, 10.0, "elimination", positive=True),
            "emax": fpijax.Param(20.0, "mL/ug", 0.0, 100.0, "slope", positive=True),
        },
        vector_field=field,
        output=lambda s, p: 100.0 - p.emax * s[0],
        initial_state=lambda nominal, p: ((100.0 - nominal[0]) / p.emax,),
        units={"c": "ug/mL", "y": "-", "u": "ug/mL/min", "t": "min"},
        defaults={
            "nominal": {"kind": "sine", "amplitude": 5.0, "omega": 0.5, "offset": 50.0},
            "controller": {"Lambda": 2.0, "D": 100.0, "D_q": 100.0},
            "simulation": {"t_end": 0.5, "error_limit": 50.0},
        },
    )


def test_an_output_that_is_no_state_is_drawn():
    plant = _bis_plant()
    assert plant.output_traces == ("BIS",)
    run = fpijax.run({"plant": {"type": plant, "ke": 0.6}})
    figures = plots.run_figures(run)
    tracking = figures["tracking"].axes[0]
    assert tracking.get_ylabel() == "output BIS (-)"
    np.testing.assert_array_equal(
        _marker_line(tracking, "controlled BIS").get_ydata(), run.traces["BIS"]
    )
    output, state = figures["states"].axes
    assert output.get_ylabel() == "output BIS (-)" and state.get_ylabel() == "c (ug/mL)"
    np.testing.assert_array_equal(
        _marker_line(output, "controlled BIS").get_ydata(), run.traces["BIS"]
    )
    assert "nominal BIS_N" in _labels(output)
    # Traces that match no registered plant: the output is found by its name.
    unmatched = dict(run.traces, spare=run.traces["c"])
    assert plots.plant_of(unmatched).output_traces == ("BIS",)
    bare = plots.run_figures(unmatched, only="states")
    assert bare.axes[0].get_ylabel() == "output BIS"
    assert len(bare.axes) == 2


# ---------------------------------------------------------------------------------------
# Figures that stand alone (issue 28): titles, floor in rad, the strip's label, visible
# curves, chart widths
# ---------------------------------------------------------------------------------------


def _png_size(fig) -> tuple[int, int]:
    """(width, height) in pixels of the figure as written (120 dpi), decoded from the PNG."""
    import io

    import matplotlib.image

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    buffer.seek(0)
    pixels = matplotlib.image.imread(buffer, format="png")
    return pixels.shape[1], pixels.shape[0]


def test_map_titles_name_the_plant_and_the_preset_once_and_ratio_maps_give_the_floor():
    config = load_config({"name": "duffing", "plant": {"type": "duffing"}})
    result = _synthetic(config, [_axis("plant.k3", [5.0, 10.0, 20.0])])
    fig = plots.plot_sweep(result)
    assert fig._suptitle.get_text().startswith("plant duffing, preset duffing:")
    ratio = fig.axes[0]
    line = next(lab for lab in _labels(ratio) if lab.startswith(plots._sweep.PERFECT_MODEL))
    # 1e-3 rad over a ratio of 10: the floor is 1e-4 rad, said in rad
    assert "floor: max $\\sigma_d$ = 1e-4 rad" in line


def test_the_no_value_strip_label_sits_inside_the_axes_clear_of_the_y_label():
    config = load_config({"plant": {"type": "duffing"}})
    result = _synthetic(
        config, [_axis("plant.k3", [5.0, 10.0, 20.0])], diverged=np.array([True, False, False])
    )
    ax = plots.plot_sweep_1d(result, "sigma_d_ratio")
    ax.figure.canvas.draw()
    renderer = ax.figure.canvas.get_renderer()
    label = next(t for t in ax.texts if t.get_gid() == "strip-label")
    box = label.get_window_extent(renderer)
    frame = ax.get_window_extent(renderer)
    assert box.x0 >= frame.x0 and box.x1 <= frame.x1  # inside the axes
    assert not box.overlaps(ax.yaxis.label.get_window_extent(renderer))
    for tick in ax.get_yticklabels():
        if tick.get_text():
            assert not box.overlaps(tick.get_window_extent(renderer))


def test_a_boolean_family_keeps_a_coinciding_curve_visible():
    config = load_config({"plant": {"type": "duffing"}})
    flag, k3 = _axis("controller.adaptive", [0.0, 1.0]), _axis("plant.k3", [5.0, 10.0, 20.0])
    same = np.full((2, 3), 4.0)  # both values read the same: one curve lies on the other
    ax = plots.plot_sweep_curves(_synthetic(config, [flag, k3], sigma_d_ratio=same))
    false, true = (_marker_line(ax, f"adaptive = {v}") for v in ("false", "true"))
    np.testing.assert_array_equal(false.get_ydata(), true.get_ydata())
    assert false.get_linewidth() > true.get_linewidth()  # wide underneath ...
    assert false.get_markersize() > true.get_markersize()
    assert true.get_zorder() > false.get_zorder() and true.get_linestyle() == "--"  # ... thin on top


def _sensitivity_result(config, keys):
    from fpijax.analysis._sensitivity import SensitivityResult

    names = ("sigma_d_rms", "sigma_q_rms", "error_rms")
    row = {k: float(i + 1) for i, k in enumerate(keys)}
    base = {k: (0.0 if k.endswith(("b1", "b2")) else 1.0) for k in keys}
    return SensitivityResult(
        config, tuple(keys), {n: 1e-3 for n in names}, {n: dict(row) for n in names},
        {n: dict(row) for n in names}, base, floor={n: 1e-4 for n in names[:2]},
        effect={n: dict(row) for n in names}, d_ratio={n: dict(row) for n in names[:2]},
    )


def test_sensitivity_chart_is_at_most_1600_px_and_says_the_zero_rule_once():
    config = load_config({"name": "m2", "plant": {"type": "two_mass"}})
    keys = [f"plant.{k}" for k in ("m1", "m2", "k1", "k2", "kc", "k6", "eps", "l1", "l2",
                                    "b1", "b2")]
    fig = plots.tornado_figure(_sensitivity_result(config, keys))
    width, _ = _png_size(fig)
    assert width <= 1600
    labels = [t.get_text() for ax in fig.axes for t in ax.get_yticklabels()]
    assert "plant.b1 *" in labels and not any("value 0" in t for t in labels)
    title = fig._suptitle.get_text()
    assert title.startswith("plant two_mass, preset m2") and title.count("plant.b1: ∂/∂p") == 1


def test_gsa_chart_is_at_most_1600_px_wide():
    from fpijax.analysis._gsa import GSAResult, GSASpec

    config = load_config({"name": "gsa", "plant": {"type": "two_mass"}})
    keys = [f"plant.{k}" for k in ("m1", "m2", "k1", "k2", "kc", "l1", "l2", "b1")]
    spec = GSASpec(bounds={k: (0.5, 1.5) for k in keys}, samples=8, oat_points=0)
    outputs = ("sigma_d_ratio", "sigma_q_ratio", "error_max")
    indices = {o: {k: {"S1": 0.1 * i, "S1_conf": 0.01, "ST": 0.1 * i + 0.05 * j,
                       "ST_conf": 0.01} for i, k in enumerate(keys)} for j, o in enumerate(outputs)}
    result = GSAResult(config, spec, np.zeros((8, len(keys))), {}, indices)
    fig = plots.plot_gsa(result)
    width, _ = _png_size(fig)
    assert width <= 1600
    assert fig._suptitle.get_text().startswith("plant two_mass, preset gsa")


@pytest.mark.filterwarnings("ignore::fpijax._errors.FiguresWarning")  # bare traces: no figures
def test_t_diverged_is_nan_in_a_run_as_in_a_sweep_and_after_a_load(tmp_path):
    from fpijax._run_result import RunResult, summary_to_python

    summary = summary_to_python({"t_diverged": np.float64(np.nan), "diverged": np.bool_(False)})
    assert isinstance(summary["t_diverged"], float) and np.isnan(summary["t_diverged"])
    config = load_config({"plant": {"type": "duffing"}, "simulation": {"t_end": 0.01}})
    t = np.linspace(0.0, 0.01, 10)
    traces = {"t": t, "error": 0 * t, "sigma_d": t + 1e-9, "sigma_q": t + 1e-9}
    RunResult(config, {**summary, "cycles": 10}, traces).save(tmp_path / "r")
    back = fpijax.load(tmp_path / "r").summary
    assert np.isnan(back["t_diverged"]) and back["diverged"] is False
    assert plots.divergence_time(fpijax.load(tmp_path / "r")) is None


def test_load_names_an_analysis_directory_instead_of_calling_it_no_result(tmp_path):
    from fpijax._errors import ResultsError

    (tmp_path / "rank.json").write_text("{}")
    with pytest.raises(ResultsError, match=r"a rank result \(rank\.json\).*fpijax\.rank"):
        fpijax.load(tmp_path)
