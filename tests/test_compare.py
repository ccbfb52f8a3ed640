"""``fpijax compare`` and the paper's run layout: one figure with shared axes, one legend
entry per input named by what differs, checked through the figure's artists and the decoded
PNG (no simulation: the results are built from synthetic traces and summaries)."""

import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from fpijax import plots  # noqa: E402
from fpijax._run_result import RunResult  # noqa: E402
from fpijax.batch._grid import Axis  # noqa: E402
from fpijax.config._load import load_config  # noqa: E402
from fpijax.io._results import SweepResult  # noqa: E402


def _run(config, scale=1.0, n=200):
    """A RunResult of ``config``'s plant (duffing: one output) from made-up traces."""
    t = np.linspace(0.0, 1.0, n)
    traces = {
        "t": t,
        "x": np.sin(t), "x_nominal": np.sin(t), "x_nominal_rate": np.cos(t), "x_free": 0 * t,
        "v": np.cos(t), "v_free": 0 * t,
        "error": scale * 1e-5 * np.sin(9 * t),
        "r_des": -np.sin(t) * (1 + 0.01 * scale),
        "r_def": -np.sin(t), "r_real": -np.sin(t),
        "force": 2.0 + scale * np.cos(t),
        "phi": 0 * t,
        "sigma_d": scale * (1e-9 + 1e-9 * t),
        "sigma_q": scale * (1e-10 + 1e-10 * t),
    }
    summary = {"sigma_d_max": float(traces["sigma_d"].max()), "sigma_d_ratio": scale,
               "t_diverged": np.nan, "diverged": False}
    return RunResult(config, summary, traces)


def _sweep(config, key, values, ratio):
    values = np.asarray(values, dtype=float)
    axis = Axis(key, (key,), values, {key: values})
    shape = values.shape
    summary = {
        "sigma_d_max": 1e-9 * np.asarray(ratio), "sigma_q_max": np.full(shape, 1e-9),
        "sigma_d_ratio": np.asarray(ratio, dtype=float), "sigma_q_ratio": np.ones(shape),
        "error_max": np.full(shape, 1e-5), "diverged": np.zeros(shape, bool),
        "overflow": np.zeros(shape, int), "floor_diverged": np.zeros(shape, bool),
    }
    return SweepResult(config, (axis,), summary, {"sigma_d_max": 1e-9}, {})


@pytest.fixture(scope="module")
def configs():
    base = {"name": "exact", "plant": {"type": "duffing"}}
    adaptive = load_config({**base, "controller": {"adaptive": True}})
    fixed = load_config({**base, "controller": {"adaptive": False}})
    return adaptive, fixed


def test_legend_names_are_what_differs(configs):
    assert plots.difference_labels(configs) == [
        "controller.adaptive=true", "controller.adaptive=false"]
    one = load_config({"name": "a", "plant": {"type": "duffing"}})
    other = load_config({"name": "b", "plant": {"type": "duffing"}})
    assert plots.difference_labels([one, other]) == ["a", "b"]  # only the names differ
    many = [load_config({"plant": {"type": "duffing", "m": m, "b": m, "k": m, "k3": m}})
            for m in (1.0, 2.0)]
    assert plots.difference_labels(many)[1] == "plant.m=2, plant.b=2, plant.k=2 and 1 more"


def test_runs_overlaid_share_the_time_axis_with_one_entry_per_run(configs):
    adaptive, fixed = configs
    fig = plots.compare_figure([_run(adaptive), _run(fixed, scale=2.0)])
    axes = fig.axes
    assert len(axes) == 4
    for a in axes[1:]:
        assert axes[0].get_shared_x_axes().joined(axes[0], a)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [
        "controller.adaptive=true", "controller.adaptive=false"]
    assert axes[2].get_yscale() == "log" and "sigma_d" in axes[2].get_ylabel()
    assert "(m)" in axes[0].get_ylabel() and "(N)" in axes[3].get_ylabel()
    assert "plant duffing" in fig._suptitle.get_text()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend_box = fig.legends[0].get_window_extent(renderer)
    assert not legend_box.overlaps(fig._suptitle.get_window_extent(renderer))
    assert legend_box.y1 <= min(a.get_window_extent(renderer).y0 for a in axes)
    for a in axes:
        first, second = a.get_lines()[:2]
        # the later run dashed, thinner and drawn above: a coinciding curve stays visible
        assert first.get_linestyle() == "-" and second.get_linestyle() == "--"
        assert second.get_zorder() > first.get_zorder()
        assert second.get_linewidth() < first.get_linewidth()
    np.testing.assert_allclose(axes[3].get_lines()[1].get_ydata(), 2.0 + 2.0 * np.cos(
        np.linspace(0.0, 1.0, 200)))


def test_maps_of_two_parameters_share_one_ratio_scale():
    config = load_config({"name": "m", "plant": {"type": "two_mass"}})
    m1 = _sweep(load_config({"name": "m1", "plant": {"type": "two_mass"}}), "plant.m1",
                [0.5, 1.0, 2.0], [40.0, 1.0, 100.0])
    m2 = _sweep(load_config({"name": "m2", "plant": {"type": "two_mass"}}), "plant.m2",
                [0.5, 1.0, 2.0], [90.0, 1.0, 300.0])
    fig = plots.compare_figure([m1, m2])
    ratio, error = fig.axes
    assert ratio.get_shared_x_axes().joined(ratio, error)
    assert ratio.get_yscale() == "log"
    lo, hi = ratio.get_ylim()
    assert lo <= 1.0 and hi >= 300.0  # both maps on the one scale
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["plant.m1", "plant.m2"]
    drawn = [line for line in ratio.get_lines() if not line.get_label().startswith("_")]
    assert [line.get_ydata().tolist() for line in drawn] == [[40.0, 1.0, 100.0],
                                                            [90.0, 1.0, 300.0]]
    assert "(kg)" in error.get_xlabel()  # one unit: the values as they are
    del config


def test_compare_refuses_a_mix_and_too_few(configs):
    adaptive, _ = configs
    sweep = _sweep(adaptive, "plant.m", [1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="allowed: all runs or all one-axis sweeps"):
        plots.compare_figure([_run(adaptive), sweep])
    with pytest.raises(ValueError, match="allowed: two or more"):
        plots.compare_figure([_run(adaptive)])


def test_the_paper_layout_is_two_by_two_with_legends_below_each_panel(configs):
    adaptive, _ = configs
    fig = plots.plot_paper(_run(adaptive))
    axes = fig.axes
    titles = [a.get_title() for a in axes]
    assert titles == ["Trajectory tracking", "Tracking error", "Significance metrics",
                      "Control input"]
    positions = [a.get_subplotspec().get_geometry()[:2] for a in axes]
    assert positions == [(2, 2)] * 4
    assert axes[0].get_shared_x_axes().joined(axes[0], axes[3])
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for a in axes:
        legend = a.get_legend()
        if legend is not None:  # each legend under its own axes, none over a neighbour
            box, frame = legend.get_window_extent(renderer), a.get_window_extent(renderer)
            assert box.y1 <= frame.y0 + 1.0
    assert fig._suptitle.get_text() == "plant duffing, preset exact"
    figures = plots.run_figures(_run(adaptive), layout="paper")
    assert "paper" in figures and "tracking" in figures


def test_cli_compare_writes_one_png_from_two_result_directories(tmp_path, configs):
    adaptive, fixed = configs
    for name, config, scale in (("a", adaptive, 1.0), ("b", fixed, 2.0)):
        _run(config, scale).save(tmp_path / name)
    out = tmp_path / "cmp.png"
    done = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "compare", str(tmp_path / "a"), str(tmp_path / "b"),
         "--out", str(out)], capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "controller.adaptive=true, controller.adaptive=false" in done.stdout
    pixels = matplotlib.image.imread(out)
    assert pixels.shape[1] <= 1600 and pixels.shape[0] > 600
    assert np.ptp(pixels[..., :3]) > 0.5  # something drawn, not a blank page


def test_cli_compare_refuses_bad_input_with_exit_2(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "compare", "sweeps/exact.yaml", "--vary", "novalue"],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 2 and "--vary" in done.stderr and "Traceback" not in done.stderr


def test_sweeps_are_named_by_their_axis_not_their_sweep_sections():
    m1 = load_config({"name": "m1", "sweep": {"plant.m1": {"start": 0.5, "stop": 2.0, "num": 3}}})
    m2 = load_config({"name": "m2", "sweep": {"plant.m2": {"values": [0.5, 1.0, 2.0]}}})
    assert plots.difference_labels([m1, m2], ["plant.m1", "plant.m2"]) == ["plant.m1", "plant.m2"]


def test_run_layout_paper_adds_paper_png_to_the_saved_figures(configs):
    from fpijax._result import figures
    from fpijax.cli._parser import build_parser

    args = build_parser().parse_args(["run", "sweeps/exact.yaml", "--layout", "paper"])
    assert args.layout == "paper"
    result = _run(configs[0])
    assert "paper" not in figures(result)
    result.layout = args.layout  # what ``fpijax run --layout paper`` does before saving
    drawn = figures(result)
    assert "paper" in drawn and len(drawn["paper"].axes) == 4
    assert result.plot("paper").axes[0].get_title() == "Trajectory tracking"
