"""Global sensitivity: validation of the gsa: section, the SALib hint, Sobol and Morris
indices on short runs, and their agreement with the one-at-a-time sweep ranking."""

import json
import sys

import numpy as np
import pytest
from helpers import assert_drawn

import fpijax.cli
from fpijax._errors import ConfigError
from fpijax.analysis._gsa import gsa, oat_lines, parse_gsa
from fpijax.config._load import load_config, read_raw

PM30 = {"relative": [0.7, 1.3]}
PARAMS = {
    "plant.m1": PM30,
    "plant.m2": PM30,
    "plant.k1": PM30,
    "plant.kc": PM30,
    "plant.b1": {"range": [0.0, 0.3]},
}


def _config(base=None, samples=64, t_end=1.0, **extra):
    raw = {} if base is None else read_raw(base)
    raw.pop("sweep", None)
    raw["name"] = "gsa-test"
    raw["simulation"] = {**raw.get("simulation", {}), "t_end": t_end}
    raw["gsa"] = {
        "samples": samples,
        "params": PARAMS,
        "outputs": ["sigma_d_max", "sigma_d_rms", "error_max"],
        **extra,
    }
    return raw


# ---------------------------------------------------------------------------------------
# Validation (no SALib needed)
# ---------------------------------------------------------------------------------------

BAD = [
    ({"params": PARAMS, "method": "fast"}, "gsa.method"),
    ({"params": PARAMS, "samples": 100}, "power of 2"),
    ({"params": PARAMS, "sample": 64}, "gsa.sample"),
    ({"params": {"plant.m1": PM30}}, "at least two"),
    ({"params": {**PARAMS, "plant.b2": PM30}}, "plant.b2 is 0"),
    ({"params": {**PARAMS, "plant.m1": {"relative": [-1.0, 1.3]}}}, "out of range"),
    ({"params": {**PARAMS, "plant.mass": PM30}}, "plant.mass"),
    ({"params": {**PARAMS, "plant.k3": PM30}}, "plant.k3.*'two_mass'"),
    ({"params": {**PARAMS, "controller.Lambda": PM30}}, "continuous numeric keys"),
    ({"params": {**PARAMS, "simulation.t_end": PM30}}, "simulation.t_end"),
    ({"params": {**PARAMS, "plant.m1": {"range": [2.0, 1.0]}}}, "low < high"),
    ({"params": {**PARAMS, "plant.m1": [0.7, 1.3]}}, "relative"),
    ({"params": PARAMS, "outputs": ["diverged"]}, "gsa.outputs"),
    ({"params": PARAMS, "method": "morris", "levels": 3}, "gsa.levels"),
]


@pytest.mark.parametrize("section, message", BAD)
def test_bad_gsa_sections_are_refused(section, message):
    with pytest.raises(ConfigError, match=message):
        parse_gsa(load_config({"gsa": section}))


def test_bounds_and_evaluations():
    spec = parse_gsa(load_config(_config(samples=256)))
    assert spec.bounds["plant.m1"] == pytest.approx((0.7, 1.3))
    assert spec.bounds["plant.k1"] == pytest.approx((70.0, 130.0))
    assert spec.bounds["plant.b1"] == (0.0, 0.3)
    assert spec.evaluations == 256 * (5 + 2)


def test_missing_salib_gives_the_install_hint(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "SALib", None)  # import SALib → ImportError
    with pytest.raises(ConfigError, match=r'pip install "fpijax\[gsa\]"'):
        gsa(_config())
    assert fpijax.cli.main(["gsa", "sweeps/gsa.yaml", "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err
    assert 'pip install "fpijax[gsa]"' in err and "Traceback" not in err


def test_oat_lines_hold_the_others_at_the_config_point():
    config = load_config(_config())
    lines = oat_lines(config, parse_gsa(config))
    n = 9
    assert lines["plant.m1"][:n] == pytest.approx(np.linspace(0.7, 1.3, n))
    assert np.all(lines["plant.m1"][n:] == 1.0)
    assert np.all(lines["plant.b1"][: 4 * n] == 0.0)


# ---------------------------------------------------------------------------------------
# Analyses (SALib)
# ---------------------------------------------------------------------------------------


@pytest.fixture(
    scope="module", params=[None, "sweeps/compression.yaml"], ids=["paper", "compression"]
)
def sobol(request):
    pytest.importorskip("SALib")
    return request.param, gsa(_config(request.param))


def test_sobol_indices_lie_in_unit_interval_within_their_confidence(sobol):
    _, result = sobol
    assert result.diverged == 0
    for output, per_key in result.indices.items():
        for key, v in per_key.items():
            for name in ("S1", "ST"):
                conf = v[name + "_conf"]
                assert np.isfinite(v[name]) and conf >= 0, (output, key, name)
                assert v[name] - conf <= 1.0 + 1e-9, (output, key, name, v)
                assert v[name] + conf >= -1e-9, (output, key, name, v)


def test_sobol_ranking_agrees_with_the_one_at_a_time_sweep(sobol):
    base, result = sobol
    for output in result.indices:
        assert result.ranking_agrees(output), result.table(output)
    ranking = result.ranking("sigma_d_max")
    if base is None:
        # Biased operation: spring 1 never compresses, kc is irrelevant; k1 dominates.
        assert ranking[0] == "plant.k1" and ranking[-1] == "plant.kc"
    else:
        # The bilinear spring works in its transition region: kc and k1 lead.
        assert set(ranking[:2]) == {"plant.kc", "plant.k1"}
        assert ranking[-1] == "plant.b1"


def test_ratios_are_outputs_and_every_panel_keeps_one_order():
    pytest.importorskip("SALib")
    raw = _config(samples=16, t_end=0.3)
    del raw["gsa"]["outputs"]
    defaults = gsa(raw)
    assert list(defaults.indices)[0] == "sigma_d_ratio"
    assert set(defaults.indices) <= {"sigma_d_ratio", "sigma_q_ratio", "error_max"}
    # Over plant keys every sample shares one floor: the ratio is σ_d over a constant.
    ratio = defaults.Y["sigma_d_ratio"]
    assert np.ptp(ratio) > 0
    fig = defaults.plot()
    panels = [ax for ax in fig.axes if ax.get_xticklabels()]
    orders = [[t.get_text() for t in ax.get_xticklabels()] for ax in panels]
    assert all(order == orders[0] for order in orders)
    assert orders[0][0].split("\n")[0] == defaults.ranking("sigma_d_ratio")[0].split(".")[1]
    units = ("N/m", "kg", "N s/m")
    assert all("[" in t and t.endswith(units) for t in orders[0]), orders[0]
    for ax in panels:
        assert ax.get_ylabel().startswith("Sobol index (-)")
        assert ax.get_title().endswith(")")  # the output with its unit
    # σ_q's ratio repeats σ_d's here: the table lists it, the chart leaves it out and says so.
    if "sigma_q_ratio" in defaults.repeats():
        assert "sigma_q_ratio" not in defaults.panels()
        assert "sigma_q_ratio: as sigma_d_ratio (left out)" in fig._suptitle.get_text()
    assert "sigma_q_ratio" in defaults.table()


def test_the_result_protocol(tmp_path):
    pytest.importorskip("SALib")
    from fpijax._result import Result

    result = gsa(_config(samples=16, t_end=0.3))
    assert isinstance(result, Result)
    data = result.to_dict()
    assert json.loads(json.dumps(data, allow_nan=False)) == data  # plain JSON-able data
    assert result.table().startswith("sigma_d_max (rad), ranked by ST")
    ax = result.plot("error_max")
    assert [t.get_text().split("\n")[0] for t in ax.get_xticklabels()] == [
        k.split(".")[1] for k in result.ranking("sigma_d_max")]
    out = result.save(tmp_path / "protocol")
    assert json.loads((out / "gsa.json").read_text()) == data
    assert_drawn(out / "gsa.png")
    with np.load(out / "samples.npz") as f:
        assert np.array_equal(f["X"], result.X) and list(f["keys"]) == list(result.spec.keys)


def test_oat_spread_equals_a_one_axis_sweep():
    """The built-in one-at-a-time lines are the sweep engine's own 1-D sweeps."""
    pytest.importorskip("SALib")
    import fpijax

    raw = _config(samples=16, t_end=0.3)
    result = gsa(raw)
    swept = fpijax.sweep({**raw, "sweep": {"plant.k1": {"start": 70.0, "stop": 130.0, "num": 9}}})
    spread = np.ptp(swept.summary["sigma_d_max"])
    assert result.oat["sigma_d_max"]["plant.k1"] == pytest.approx(spread, rel=1e-12)


def test_morris_ranks_like_the_one_at_a_time_sweep():
    pytest.importorskip("SALib")
    result = gsa(_config(method="morris", samples=16, t_end=0.5))
    assert result.spec.evaluations == 16 * 6
    for output in result.indices:
        assert result.ranking_agrees(output), result.table(output)
        for v in result.indices[output].values():
            assert v["mu_star"] >= 0 and v["mu_star_conf"] >= 0


def test_bergman_keys_ranges_and_units():
    """Any plant type: its keys, its ranges (from its declaration), its units."""
    pytest.importorskip("SALib")
    raw = {
        "plant": {"type": "bergman", "p3": 2.5175e-5},
        "simulation": {"t_end": 300.0},
        "gsa": {
            "method": "morris",
            "samples": 8,
            "oat_points": 5,
            "params": {"plant.p3": {"relative": [0.5, 1.5]}, "plant.Gb": {"range": [130, 150]}},
            "outputs": ["sigma_d_max", "error_max", "force_max"],
        },
    }
    outside = {"plant.p3": {"range": [0.0, 1e-4]}, "plant.Gb": {"range": [130, 150]}}
    with pytest.raises(ConfigError, match=r"plant.p3: bound .* a number in \(0, 1\]"):
        parse_gsa(load_config({**raw, "gsa": {**raw["gsa"], "params": outside}}))
    result = gsa(raw)
    assert result.spec.bounds["plant.p3"] == pytest.approx((1.25875e-5, 3.77625e-5))
    assert result.diverged == 0
    table = result.table()
    assert "sigma_d_max (rad)" in table
    assert "error_max (mg/dL)" in table and "force_max (uU/min)" in table
    ax = result.plot("error_max")
    assert ax.get_ylabel() == "Morris $\\mu^*$ (mg/dL)"


def test_save_and_cli(tmp_path, capsys):
    pytest.importorskip("SALib")
    main = fpijax.cli.main
    out = tmp_path / "cli"
    argv = [
        "gsa",
        "sweeps/gsa.yaml",
        "--set",
        "simulation.t_end=0.2",
        "--set",
        "gsa.samples=16",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert text.startswith("gsa 'gsa' (two_mass): computing sobol indices")
    assert "ST" in text
    data = json.loads((out / "gsa.json").read_text())
    assert data["method"] == "sobol"
    assert set(data["indices"]["sigma_d_max"]) == set(PARAMS)
    assert set(data["indices"]["sigma_d_max"]["plant.m2"]) == {"S1", "S1_conf", "ST", "ST_conf"}
    assert_drawn(out / "gsa.png")
    with np.load(out / "samples.npz") as f:
        assert f["X"].shape == (16 * 7, 5)


@pytest.mark.slow
def test_preset_sobol_indices_over_30_percent():
    """sweeps/gsa.yaml as shipped (10 s runs, 1024 samples, about a minute)."""
    pytest.importorskip("SALib")
    result = gsa("sweeps/gsa.yaml")
    assert result.ranking("sigma_d_max") == [
        "plant.k1",
        "plant.m2",
        "plant.m1",
        "plant.b1",
        "plant.kc",
    ]
    assert result.ranking_agrees("sigma_d_max")
