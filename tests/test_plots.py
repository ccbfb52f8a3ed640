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
from fpijax.io._config import load_config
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


def test_map_1d_curve_units_model_value_and_diverged_marker(sweep_1d):
    assert sweep_1d.summary["diverged"].tolist() == [False, False, False, True]
    fig = plots.plot_sweep(sweep_1d)
    panels = fig.axes
    assert len(panels) == len(plots.MAP_SUMMARIES)
    for ax, name in zip(panels, plots.MAP_SUMMARIES):
        assert ax.get_xlabel() == "plant.k3 (N/m³)"
        curve = _marker_line(ax, name)
        y = curve.get_ydata()
        assert np.isfinite(y[:3]).all() and np.isnan(y[3])  # the diverged point leaves it
        crosses = _marker_line(ax, "diverged")
        assert crosses.get_marker() == "x" and crosses.get_label() == "diverged (1)"
        np.testing.assert_array_equal(crosses.get_xdata(), [4000.0])
        model = _marker_line(ax, "model's value")
        assert model.get_xdata()[0] == 10.0
    assert panels[0].get_ylabel() == "max $\\sigma_d$ (rad)"
    assert panels[2].get_ylabel() == "max $|e_0|$ (m)"
    assert "1 diverged" in fig._suptitle.get_text()


def test_map_2d_mesh_units_and_markers(sweep_2d):
    diverged = sweep_2d.summary["diverged"]
    overflowed = (sweep_2d.summary["overflow"] > 0) & ~diverged
    assert diverged[:, 2].all() and diverged.sum() == 3 and overflowed.sum() == 2
    ax = plots.plot_sweep_2d(sweep_2d, "error_max")
    meshes = [c for c in ax.collections if isinstance(c, matplotlib.collections.QuadMesh)]
    assert len(meshes) == 1
    shown = meshes[0].get_array()
    assert shown.shape == (3, 3) and shown.mask[:, 2].all() and not shown.mask[:, :2].any()
    assert ax.get_xlabel() == "plant.k3 (N/m³)" and ax.get_ylabel() == "plant.m (kg)"
    assert ax.get_title() == "max $|e_0|$ (m)"
    colorbar = ax.figure.axes[-1]
    assert colorbar.get_ylabel() == "max $|e_0|$ (m)"
    crosses = _marker_line(ax, "diverged")
    assert crosses.get_label() == "diverged (3)"
    np.testing.assert_array_equal(crosses.get_xdata(), [4000.0] * 3)
    circles = _marker_line(ax, "overflow")
    assert circles.get_label() == "overflow (2)" and circles.get_marker() == "o"
    np.testing.assert_array_equal(circles.get_ydata(), [0.2, 0.2])
    star = _marker_line(ax, "model's values")
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (10.0, 1.0)
    assert _legend_texts(ax)  # the legend names every marker
    # The default figure has a panel per map summary, each with its colour bar.
    assert len(plots.plot_sweep(sweep_2d).axes) == 2 * len(plots.MAP_SUMMARIES)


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


def _synthetic(config, axes, **summary):
    shape = tuple(a.values.size for a in axes)
    full = {n: np.full(shape, 1e-3) for n in ("sigma_d_max", "sigma_q_max", "error_max")}
    full.update(diverged=np.zeros(shape, bool), overflow=np.zeros(shape, int))
    full.update(summary)
    return SweepResult(config, tuple(axes), full, {"sigma_d_max": 1e-4}, {})


def _axis(key, values):
    values = np.asarray(values, dtype=float)
    return Axis(key, (key,), values, {key: values})


def test_boolean_axis_ticks_and_config_reference():
    config = load_config({"plant": {"type": "bergman"}})
    result = _synthetic(config, [_axis("controller.adaptive", [0.0, 1.0])])
    ax = plots.plot_sweep_1d(result, "error_max")
    assert [t.get_text() for t in ax.get_xticklabels()] == ["false", "true"]
    assert ax.get_ylabel() == "max $|e_0|$ (mg/dL)"
    assert _marker_line(ax, "config's value").get_xdata()[0] == 1.0  # the config's own


def test_overflow_is_circled_on_a_1d_map_and_log_axes_follow_geometric_grids():
    config = load_config({"plant": {"type": "bergman"}})
    p3 = 5.035e-5 * np.geomspace(0.25, 4.0, 5)
    overflow = np.array([0, 0, 0, 0, 12])
    result = _synthetic(config, [_axis("plant.p3", p3)], overflow=overflow)
    ax = plots.plot_sweep_1d(result)
    circles = _marker_line(ax, "overflow")
    assert circles.get_label() == "overflow (1)"
    np.testing.assert_allclose(circles.get_xdata(), [p3[-1]])
    assert ax.get_xscale() == "log"  # a factor 16, spaced geometrically
    assert ax.get_xlabel() == "plant.p3 (1/min² per µU/mL)"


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
    allowed = ("fpijax.plots", "fpijax._names", "fpijax._plant")
    for path in PLOTS.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                modules = [node.module]
            elif isinstance(node, ast.Import):
                modules = [a.name for a in node.names]
            else:
                continue
            for module in modules:
                if module.startswith("fpijax"):
                    assert module.startswith(allowed), f"{path.name} imports {module}"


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
