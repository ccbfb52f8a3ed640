"""``fpijax rank``: bands on the mismatch elasticity, checked against separate runs; step
statuses that never read as measurements; the paper's finding (m2 above m1)."""

import json
import subprocess
import sys

import jax.numpy as jnp
import numpy as np
import pytest

import fpijax
from fpijax.analysis._rank import BANDS, STEPS, _band

SHORT = {}  # the paper preset, 10 s


@pytest.fixture(scope="module")
def paper():
    return fpijax.rank(SHORT)


def row(result, key):
    return next(r for r in result.rows if r.key == key)


def test_m2_ranks_above_m1(paper):
    m1, m2 = row(paper, "plant.m1"), row(paper, "plant.m2")
    assert m2.E10 > m1.E10 and m2.E50 > m1.E50
    for step in (-0.5, 0.5):
        assert m2.ratio[step] > m1.ratio[step]
    keys = [r.key for r in paper.rows]
    assert keys.index("plant.m2") < keys.index("plant.m1")


def test_the_independent_implementations_readings(paper):
    """E10(m1) = 0.57 (moderate), E10(m2) ≈ 1.5 (identify precisely); kc cannot matter while
    the biased spring never compresses (its excess is ≈ 0)."""
    assert row(paper, "plant.m1").band == "moderate"
    assert abs(row(paper, "plant.m1").E10 - 0.57) < 0.01
    assert row(paper, "plant.m2").band == "identify precisely"
    assert 1.4 < row(paper, "plant.m2").E10 < 1.7
    assert row(paper, "plant.kc").band == "can stay rough"


@pytest.mark.parametrize("key, step", [("plant.m2", 0.5), ("plant.k1", -0.1), ("plant.m1", 0.1)])
def test_ratio_and_elasticity_equal_separate_runs(paper, key, step):
    value = fpijax.load_config(SHORT).model[key.split(".")[1]] * (1.0 + step)
    alone = fpijax.run(SHORT, **{key: value}).summary
    floor = fpijax.run(SHORT).summary
    r = row(paper, key)
    np.testing.assert_allclose(r.ratio[step], alone["sigma_d_ratio"], rtol=1e-12)
    e = (alone["mismatch_rel"] - floor["mismatch_rel"]) / abs(step)
    np.testing.assert_allclose(r.elasticity[step], e, rtol=1e-9)
    if r.worst == step:
        fixed = fpijax.run(SHORT, **{key: value, "controller.adaptive": False}).summary
        np.testing.assert_allclose(r.error_fixed, fixed["error_max"], rtol=1e-12)


def test_bands_follow_the_documented_thresholds(paper):
    for r in paper.rows:
        assert all(r.status[s] == "measured" for s in STEPS), r.key
        e10 = max(r.elasticity[-0.1], r.elasticity[0.1])
        e50 = max(r.elasticity[-0.5], r.elasticity[0.5])
        # docs/method.md's thresholds, written out: E10 >= 1 precise, E50 < 0.1 rough
        expected = (
            "identify precisely" if e10 >= 1.0 else "can stay rough" if e50 < 0.1
            else "moderate"
        )
        assert (r.E10, r.E50, r.band) == (e10, e50, expected), r.key


MEASURED = dict.fromkeys(STEPS, "measured")


@pytest.mark.parametrize(
    "status, e10, e50, band",
    [
        (MEASURED, 0.05, 0.02, "can stay rough"),
        (MEASURED, 1.0, 0.02, "identify precisely"),
        (MEASURED, 0.5, 0.2, "moderate"),
        ({**MEASURED, -0.5: "diverged"}, 0.05, 0.02, "moderate"),  # a break is never rough
        ({**MEASURED, 0.5: "overflowed"}, 0.05, 0.02, "moderate"),
        ({**MEASURED, -0.5: "diverged"}, 2.0, 0.02, "identify precisely"),
        ({**MEASURED, -0.5: "skipped", 0.5: "skipped"}, 0.05, np.nan, "moderate"),  # no evidence
        ({**MEASURED, -0.1: "skipped", 0.1: "diverged"}, np.nan, 0.02, "not measured"),
        ({**MEASURED, -0.1: "floor-diverged", 0.1: "floor-diverged"}, np.nan, np.nan,
         "not measured"),
    ],
)
def test_band_rules_for_every_status(status, e10, e50, band):
    got, basis = _band(status, e10, e50, by_ratio=False)
    assert got == band and got in BANDS
    if band == "not measured":
        assert "no measured ±10 % step" in basis and "-10%" in basis


def test_diverged_steps_are_findings_not_measurements():
    """On the bilinear preset, l1 10 % and 50 % short makes the closed loop diverge: the
    steps say so everywhere and give no E; the band rests on the measured +10 % step."""
    result = fpijax.rank("sweeps/compression.yaml", simulation__t_end=3.0)
    l1 = row(result, "plant.l1")
    assert l1.status[-0.5] == l1.status[-0.1] == "diverged"
    assert np.isnan(l1.elasticity[-0.5]) and np.isnan(l1.elasticity[-0.1])
    assert l1.status[0.1] == "measured" and l1.E10 == l1.elasticity[0.1]
    assert l1.E10 >= 1 and l1.band == "identify precisely"
    assert l1.basis == f"E10 = {l1.E10:.3g} >= 1"
    table = result.table()
    assert "div" in table and "l1 -50%, l1 -10%" in table  # the footnote names row and step
    rows = {r["parameter"]: r for r in result.to_dict()["rows"]}
    assert rows["plant.l1"]["steps"]["-0.5"]["status"] == "diverged"
    header, *lines = result.csv().splitlines()
    assert "status at -50%" in header and any("diverged" in ln for ln in lines)


def test_zero_valued_parameters_get_absolute_steps_and_skipped_ones_are_not_run():
    result = fpijax.rank({"plant": {"type": "arm2"}, "simulation": {"t_end": 0.5}})
    b1 = row(result, "plant.b1")
    assert b1.absolute and b1.model_value == 0.0
    assert b1.status[-0.5] == b1.status[-0.1] == "skipped"  # b ≥ 0
    assert np.isnan(b1.ratio[-0.5]) and np.isnan(b1.elasticity[-0.1])
    assert b1.values[0.5] == 0.5 and np.isfinite(b1.ratio[0.5])
    # 7 parameters x 4 steps, less the 4 skipped, adaptive and not
    assert result.info["points"] == 2 * (7 * 4 - 4)


def test_saturated_steps_are_marked_not_read_as_measurements():
    """arm2 with a1 at half the model's: the deformation overflows, so that ratio is a bound;
    marked in the table (naming the row), the JSON and the CSV, and it gives no E."""
    result = fpijax.rank({"plant": {"type": "arm2"}, "simulation": {"t_end": 2.0}})
    a1 = row(result, "plant.a1")
    assert a1.status[-0.5] == "overflowed" and a1.status[0.1] == "measured"
    assert np.isnan(a1.elasticity[-0.5])
    table = result.table()
    assert "*" in table and "a1 -50%" in table and "a bound" in table
    rows = {r["parameter"]: r for r in result.to_dict()["rows"]}
    assert rows["plant.a1"]["steps"]["-0.5"]["status"] == "overflowed"


def test_a_constant_setpoint_falls_back_on_the_ratio_and_says_so():
    still = {
        "plant": {"type": "duffing"},
        "nominal": {"kind": "sine", "amplitude": 0.0, "omega": 1.0, "offset": 0.5},
        "simulation": {"t_end": 1.0},
    }
    result = fpijax.rank(still)
    assert result.info["read_on"] == "sigma_d_ratio"
    assert all("demands no response" in r.basis for r in result.rows if r.band != "not measured")


def test_cli_rank_prints_the_table_and_writes_its_files(tmp_path):
    out = tmp_path / "rank"
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "rank", "sweeps/bergman.yaml", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "identify precisely" in proc.stdout and "mg/dL" in proc.stdout
    assert "E10" in proc.stdout and "why:" in proc.stdout
    data = json.loads((out / "rank.json").read_text())
    assert {r["parameter"] for r in data["rows"]} >= {"plant.p3", "plant.Gb"}
    assert (out / "rank.csv").read_text().startswith("parameter,unit,model_value")
    assert (out / "rank.png").stat().st_size > 0


def _pre_stretched(nominal, p):
    """A spring that must be pre-stretched to sqrt(k − 0.6) to start: no start below 0.6."""
    return (nominal[0] + 0.0 * jnp.sqrt(p.k - 0.6), nominal[1])


def test_a_step_whose_plant_cannot_start_says_so_and_is_never_rough():
    plant = fpijax.Plant(
        name="rank_pre_stretched",
        states=("x", "v"),
        outputs=("x",),
        order=2,
        params={
            "m": fpijax.Param(1.0, "kg", 0.0, 10.0, "mass", positive=True),
            "k": fpijax.Param(1.0, "N/m", 0.0, 10.0, "stiffness"),
        },
        vector_field=lambda s, u, p: (s[1], (u - p.k * s[0]) / p.m),
        output=lambda s, p: s[0],
        initial_state=_pre_stretched,
        units={"x": "m", "v": "m/s", "y": "m", "u": "N", "t": "s"},
        defaults={
            "nominal": {"kind": "sine", "amplitude": 0.5, "omega": 1.0, "offset": 0.0},
            "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 1000.0},
            "simulation": {"t_end": 1.0},
        },
    )
    result = fpijax.rank({"plant": {"type": plant}})
    k = row(result, "plant.k")
    assert k.status[-0.5] == "cannot start" and k.status[-0.1] == "measured"
    assert np.isnan(k.elasticity[-0.5]) and k.band != "can stay rough"
    assert "nostart" in result.table() and "k -50%" in result.table()


def test_markdown_has_a_row_per_parameter_with_its_band(paper):
    lines = [ln for ln in paper.markdown().splitlines() if ln.startswith("|")]
    assert lines[0].startswith("| parameter | unit | model | E10 | E50 |")
    assert len(lines) == 2 + len(paper.rows)  # the footnotes follow the table, as a list
    m1 = next(line for line in lines if line.startswith("| m1 |"))
    assert m1.endswith("| moderate |") and "0.571" in m1


# --- model forms beside the parameters (SPEC §8.1, §9.2) --------------------------------

ARM2_SHORT = {"plant": {"type": "arm2"}, "simulation": {"t_end": 2.0}}


@pytest.fixture(scope="module")
def arm2_forms():
    return fpijax.rank(ARM2_SHORT, forms=["arm2_no_coriolis", "arm2_no_coriolis"])


def test_a_form_error_ranks_beside_the_parameters(arm2_forms):
    keys = [r.key for r in arm2_forms.rows]
    assert keys.count("model.type=arm2_no_coriolis") == 1  # one row, one floor per form
    assert {"plant.m1", "plant.m2", "plant.a1"} <= set(keys)
    form = row(arm2_forms, "model.type=arm2_no_coriolis")
    assert form.form and form.E10 == form.E50
    assert "model.type=arm2_no_coriolis" in arm2_forms.table()
    assert arm2_forms.to_dict()["rows"][keys.index(form.key)]["form"] is True


@pytest.mark.slow  # test_a_form_error_ranks_beside_the_parameters is the unmarked form row.
def test_a_form_errors_E_is_its_excess_over_the_form_controlling_itself(arm2_forms):
    form = row(arm2_forms, "model.type=arm2_no_coriolis")
    alone = fpijax.run(ARM2_SHORT, **{"model.type": "arm2_no_coriolis"}).summary
    floor = fpijax.run(ARM2_SHORT, **{"plant.type": "arm2_no_coriolis"}).summary
    np.testing.assert_allclose(form.E10, alone["mismatch_rel"] - floor["mismatch_rel"],
                               rtol=1e-9)
    np.testing.assert_allclose(form.ratio[STEPS[0]],
                               alone["sigma_d_max"] / floor["sigma_d_max"], rtol=1e-12)
    expected = ("identify precisely" if form.E10 >= 1 else
                "can stay rough" if form.E10 < 0.1 else "moderate")
    assert form.band == expected
    fixed = fpijax.run(ARM2_SHORT, **{"model.type": "arm2_no_coriolis",
                                      "controller.adaptive": False}).summary
    np.testing.assert_allclose(form.error_fixed, fixed["error_max"], rtol=1e-12)


def test_rank_refuses_a_form_that_cannot_model_the_plant():
    from fpijax._errors import ConfigError

    with pytest.raises(ConfigError, match=r"model\.type: got 'duffing'"):
        fpijax.rank(ARM2_SHORT, forms=["duffing"])
    with pytest.raises(ConfigError, match=r"rank steps the plant's own parameters"):
        fpijax.rank({**ARM2_SHORT, "model": {"type": "arm2_no_coriolis"}})


def test_cli_rank_takes_forms(tmp_path, capsys):
    """--form NAME (repeatable) adds the form's row to the printed table and the files."""
    import fpijax.cli

    config = tmp_path / "arm2.yaml"
    config.write_text("name: arm2_short\nplant: {type: arm2}\nsimulation: {t_end: 2.0}\n")
    out = tmp_path / "rank"
    argv = ["rank", str(config), "--form", "arm2_no_coriolis", "--out", str(out)]
    assert fpijax.cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "and 1 model form" in text.splitlines()[0]
    (line,) = [ln for ln in text.splitlines() if ln.startswith("model.type=arm2_no_coriolis ")]
    assert "(form)" in line
    data = json.loads((out / "rank.json").read_text())
    assert [r["form"] for r in data["rows"]].count(True) == 1


def test_cli_rank_refuses_a_form_that_cannot_model_the_plant(tmp_path, capsys):
    import fpijax.cli

    out = tmp_path / "rank"
    argv = ["rank", "sweeps/arm2.yaml", "--form", "duffing", "--out", str(out)]
    assert fpijax.cli.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.splitlines()  # one line, no traceback
    assert line.startswith("fpijax: error: --form: got 'duffing'; allowed: ")
    assert "arm2_no_coriolis" in line and line.endswith("can model plant.type 'arm2')")
    assert not out.exists()
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "rank", "sweeps/exact.yaml", "--form", "arm2",
         "--out", str(out)], capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "fpijax: error: --form: got 'arm2'; allowed: none: no other plant type can model "
        "plant.type 'two_mass'"]


def test_the_result_protocol(tmp_path, paper):
    from fpijax._result import Result

    assert isinstance(paper, Result)
    data = paper.to_dict()
    assert json.loads(json.dumps(data, allow_nan=False)) == data  # plain JSON-able data
    top, bottom = paper.plot()
    assert len(top.patches) == len(STEPS) * len(paper.rows)
    assert [t.get_text().split("\n")[0] for t in bottom.get_xticklabels()] == [
        r.key.removeprefix("plant.") for r in paper.rows]
    out = paper.save(tmp_path / "protocol")
    assert json.loads((out / "rank.json").read_text()) == data
    assert (out / "rank.csv").read_bytes() == paper.csv().encode()  # csv's own \r\n
    from helpers import assert_drawn

    assert_drawn(out / "rank.png")  # decoded pixels, not a byte count


def test_the_analyses_draw_no_figure_themselves():
    """Their figures are fpijax.plots' (registered with draw): analysis/ imports neither
    matplotlib nor plots, anywhere in a module."""
    import ast
    from pathlib import Path

    for path in (Path(fpijax.__file__).parent / "analysis").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                assert not name.startswith(("matplotlib", "fpijax.plots")), (path.name, name)


# --- E's limit in dt, borderline bands, tables for papers, reading back (issue 28) -------

DUFFING_SHORT = {"plant": {"type": "duffing"}, "simulation": {"t_end": 2.0, "dt": 2e-3}}


@pytest.fixture(scope="module")
def duffing_converged():
    return fpijax.rank(DUFFING_SHORT, convergence=True)


def _e(result, key, step):
    return row(result, key).elasticity[step]


def test_richardson_limit_and_bar_equal_two_separate_ranks(duffing_converged):
    """E∞ = 2·E(dt/2) − E(dt) and |E(dt/2) − E(dt)| per step, against a plain rank at dt and
    one at dt/2 (controller.start doubled: the same start time); the worse step is taken
    after the extrapolation, and the band is read on E∞."""
    coarse = fpijax.rank(DUFFING_SHORT)
    fine = fpijax.rank(DUFFING_SHORT, simulation__dt=1e-3, controller__start=2)
    for r in duffing_converged.rows:
        conv = r.convergence
        assert conv.dt == 1e-3
        for step in STEPS:
            full, half = _e(coarse, r.key, step), _e(fine, r.key, step)
            np.testing.assert_allclose(r.elasticity[step], full, rtol=1e-12)
            np.testing.assert_allclose(conv.elasticity[step], half, rtol=1e-12)
            np.testing.assert_allclose(conv.limit[step], 2 * half - full, rtol=1e-9)
            np.testing.assert_allclose(conv.bar[step], abs(half - full), rtol=1e-9)
        worst = max((-0.1, 0.1), key=lambda s: conv.limit[s])
        assert (conv.E10, conv.E10_bar) == (conv.limit[worst], conv.bar[worst])
        expected, _ = _band(r.status, conv.E10, conv.E50, by_ratio=False)
        assert r.band == expected


@pytest.mark.slow  # runs dt/8 (16000 cycles per step)
def test_the_limit_is_nearer_to_a_finer_dt_than_E_is(duffing_converged):
    """First-order convergence: E∞ from dt and dt/2 lies closer to E at dt/8 than E(dt)
    does, for every parameter's worse ±10 % step."""
    finest = fpijax.rank(DUFFING_SHORT, simulation__dt=2.5e-4, controller__start=8)
    for r in duffing_converged.rows:
        ref = row(finest, r.key).E10
        assert abs(r.convergence.E10 - ref) < abs(r.E10 - ref), r.key


@pytest.mark.parametrize(
    "e10, e50, bars, broken, near",
    [
        (0.86, 0.5, None, False, True),  # within 15 % of E10's 1
        (1.14, 0.5, None, False, True),
        (0.84, 0.5, None, False, False),
        (0.5, 0.114, None, False, True),  # within 15 % of E50's 0.1
        (0.5, 0.116, None, False, False),
        (2.0, 0.11, None, False, False),  # E10 decides: E50 cannot change the band
        (0.5, 0.11, None, True, False),  # a broken step closes "rough": E50 cannot decide
        (0.99, 0.5, (0.02, 0.0), False, True),  # 1 inside 0.99 ± 0.02
        (0.95, 0.5, (0.02, 0.0), False, False),
        (0.5, 0.098, (0.0, 0.003), False, True),
    ],
)
def test_borderline_rule(e10, e50, bars, broken, near):
    from fpijax.analysis._rank_convergence import borderline_note

    note = borderline_note(e10=e10, e50=e50, bars=bars, broken=broken, thresholds=(1.0, 0.1),
                           name="E")
    assert bool(note) == near
    if near:
        assert ("--convergence" in note) == (bars is None)


def test_borderline_rows_are_marked_in_every_output(tmp_path):
    """Without convergence, a row whose E10 or E50 lies within 15 % of its threshold is
    borderline in the table, JSON, CSV, markdown, LaTeX and the figure's tick."""
    result = fpijax.rank(DUFFING_SHORT)
    marked = [r for r in result.rows if r.borderline]
    assert marked
    for r in result.rows:
        e10_near = abs(r.E10 - 1.0) <= 0.15
        e50_near = abs(r.E50 - 0.1) <= 0.015 and (r.E10 < 1.0 or e10_near)
        assert r.borderline == (e10_near or e50_near), r.key
    name = marked[0].key.removeprefix("plant.")
    (line,) = [ln for ln in result.table().splitlines() if ln.startswith(name + " ")]
    assert line.endswith("(borderline)")
    assert "rank --convergence" in result.table()
    data = {r["parameter"]: r for r in result.to_dict()["rows"]}
    assert data[marked[0].key]["borderline"] is True
    assert "--convergence" in data[marked[0].key]["borderline_note"]
    import csv as csv_module
    import io as io_module

    rows = list(csv_module.DictReader(io_module.StringIO(result.csv())))
    assert {r["parameter"]: r["borderline"] for r in rows}[marked[0].key] == "True"
    assert f"| {name} |" in result.markdown() and "(borderline) |" in result.markdown()
    assert "(borderline)" in result.latex()
    top, bottom = result.plot()
    ticks = [t.get_text() for t in bottom.get_xticklabels()]
    assert [t.endswith("(borderline)") for t in ticks] == [r.borderline for r in result.rows]
    import matplotlib.pyplot as plt

    plt.close(top.figure)


def _latex_rows(text):
    body = text.split("\\midrule\n", 1)[1].split("\\bottomrule", 1)[0]
    return [ln for ln in body.splitlines() if ln.strip()]


def test_latex_is_a_booktabs_table_with_a_footnote_for_every_mark(arm2_forms):
    text = arm2_forms.latex()
    lines = text.splitlines()
    assert lines[0] == "\\begin{table}[htbp]" and lines[-1] == "\\end{table}"
    for rule in ("\\toprule", "\\midrule", "\\bottomrule"):
        assert text.count(rule) == 1
    assert "\\multicolumn{4}{c}{$\\sigma_d$ ratio at step}" in text
    spec = text.split("\\begin{tabular}{", 1)[1].split("}", 1)[0]
    body = _latex_rows(text)
    assert len(body) == len(arm2_forms.rows)
    for line in body:  # every row has a cell per column; no stray LaTeX specials
        assert line.count(" & ") == len(spec) - 1 and line.endswith("\\\\")
        assert "_" not in line.replace("\\_", "") and "%" not in line.replace("\\%", "")
    assert text.count("{") == text.count("}")
    notes = text.split("\\footnotesize", 1)[1]
    for mark, where in (("skip", "b1 -10\\%"), ("*", "a1 -50\\%"), ("(form)", ""),
                        ("(abs. steps)", "")):
        assert any(ln.startswith(mark if mark != "*" else "* =") and where in ln
                   for ln in notes.splitlines()), mark


def test_markdown_footnotes_every_mark_and_names_the_step_columns_ratios(arm2_forms):
    text = arm2_forms.markdown()
    head = text.splitlines()[0]
    assert "| σ_d ratio at -50% | σ_d ratio at -10% |" in head
    notes = [ln for ln in text.splitlines() if ln.startswith("- ")]
    cells = " ".join(ln for ln in text.splitlines() if ln.startswith("| "))
    for mark in ("skip", "(form)", "(abs. steps)"):
        assert mark in cells and any(n.startswith(f"- {mark}") for n in notes), mark
    assert "*" in cells and any(n.startswith("- * = overflowed") for n in notes)


def test_a_rank_reads_back_from_its_directory(tmp_path, duffing_converged):
    from fpijax._errors import ResultsError
    from fpijax._result import read
    from fpijax.analysis._rank import RankResult

    out = duffing_converged.save(tmp_path / "r")
    back = read(RankResult, out)
    assert back.to_dict() == duffing_converged.to_dict()
    assert back.table() == duffing_converged.table()
    assert back.latex() == duffing_converged.latex()
    (out / "rank.json").write_text('{"rows": []}')
    with pytest.raises(ResultsError, match="rank.json: not a rank result"):
        read(RankResult, out)


def test_to_dict_carries_the_provenance_and_the_convergence(duffing_converged):
    data = duffing_converged.to_dict()
    prov = data["provenance"]
    assert set(prov["versions"]) == {"fpijax", "jax", "numpy", "python"}
    assert prov["config_hash"] == __import__("fpijax.config._hash", fromlist=["x"]).config_hash(
        duffing_converged.config)
    assert data["convergence"]["dt"] == 1e-3
    assert data["wall_seconds"] > data["plain_seconds"] > 0
    row0 = data["rows"][0]
    assert set(row0["convergence"]) == {"dt", "steps", "E10", "E10_bar", "E50", "E50_bar"}


def _linear_duffing():
    """The duffing plant without its cubic spring, as an unregistered declaration."""
    return fpijax.Plant(
        name="rank_duffing_linear",
        states=("x", "v"),
        outputs=("x",),
        order=2,
        params={
            "m": fpijax.Param(1.0, "kg", 0.0, 1e6, "mass", positive=True),
            "b": fpijax.Param(0.1, "N s/m", 0.0, 1e6, "damping"),
            "k": fpijax.Param(1.0, "N/m", -1e6, 1e6, "stiffness"),
        },
        vector_field=lambda s, u, p: (s[1], (u - p.b * s[1] - p.k * s[0]) / p.m),
        output=lambda s, p: s[0],
        units={"x": "m", "v": "m/s", "y": "m", "u": "N", "t": "s"},
        defaults={"nominal": {"kind": "sine", "amplitude": 1.0, "omega": 1.0, "phase": 0.0,
                              "offset": 0.0},
                  "controller": {"Lambda": 5.0, "D": 100.0, "D_q": 1000.0}},
    )


def test_forms_take_a_plant_declaration_as_model_type_does():
    form = _linear_duffing()
    short = {"plant": {"type": "duffing"}, "simulation": {"t_end": 1.0}}
    result = fpijax.rank(short, forms=[form, form])
    (r,) = [r for r in result.rows if r.form]
    assert r.key == "model.type=rank_duffing_linear"
    alone = fpijax.run(short, **{"model.type": form}).summary
    floor = fpijax.run(short, **{"plant.type": form}).summary
    np.testing.assert_allclose(r.E10, alone["mismatch_rel"] - floor["mismatch_rel"], rtol=1e-9)


def test_a_form_row_is_drawn_as_one_bar_and_no_tick_label_overlaps(arm2_forms):
    import matplotlib.pyplot as plt

    top, bottom = arm2_forms.plot()
    params = [r for r in arm2_forms.rows if not r.form]
    forms = [r for r in arm2_forms.rows if r.form]
    assert len(top.patches) == len(STEPS) * len(params) + len(forms)
    k = [r.form for r in arm2_forms.rows].index(True)
    at_form = [p for p in top.patches if abs(p.get_x() + p.get_width() / 2 - k) < 0.45]
    assert len(at_form) == 1  # one bar where the form's row is
    fig = top.figure
    fig.canvas.draw()
    boxes = [t.get_window_extent() for t in bottom.get_xticklabels()]
    for left, right in zip(boxes, boxes[1:]):
        assert left.x1 < right.x0, (left, right)
    plt.close(fig)


def test_cli_rank_prints_latex_alone_on_stdout_with_convergence(tmp_path):
    config = tmp_path / "d.yaml"
    config.write_text("name: d\nplant: {type: duffing}\nsimulation: {t_end: 0.5, dt: 2.0e-3}\n")
    out = tmp_path / "rank"
    proc = subprocess.run(
        [sys.executable, "-m", "fpijax.cli", "rank", str(config), "--convergence",
         "--format", "latex", "--out", str(out)], capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("\\begin{table}") and proc.stdout.rstrip().endswith(
        "\\end{table}")
    assert "E_{10}^{\\infty}" in proc.stdout
    assert "dt/2 = 0.001 s (--convergence)" in proc.stderr and "the plain rank's" in proc.stderr
    data = json.loads((out / "rank.json").read_text())
    assert data["convergence"]["dt"] == 1e-3
    bad = subprocess.run([sys.executable, "-m", "fpijax.cli", "rank", str(config), "--format",
                          "html"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--format" in bad.stderr and "Traceback" not in bad.stderr


def test_convergence_leaves_a_band_read_on_the_ratio_as_it_is():
    """Where the nominal demands no response, the band rests on the ratio, which grows as
    1/dt: there is no limit to take, so E∞ is NaN and the band is the one at dt."""
    still = {
        "plant": {"type": "duffing"},
        "nominal": {"kind": "sine", "amplitude": 0.0, "omega": 1.0, "offset": 0.5},
        "simulation": {"t_end": 0.5},
    }
    plain, converged = fpijax.rank(still), fpijax.rank(still, convergence=True)
    assert converged.info["read_on"] == "sigma_d_ratio"
    for r in converged.rows:
        assert all(np.isnan(v) for v in r.convergence.limit.values())
        assert r.band == row(plain, r.key).band
        if r.borderline:
            assert "no dt settles it" in r.borderline_note
