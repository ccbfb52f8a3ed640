"""``fpijax rank``: the paper's finding (m2 above m1), agreement with separate runs, bands."""

import json
import subprocess
import sys

import numpy as np
import pytest

import fpijax
from fpijax.analysis._rank import PRECISE, ROUGH, STEPS

SHORT = {}  # the paper preset, 10 s: at 3 s m1 and m2 tie at -50 % (210.31 vs 210.32)


@pytest.fixture(scope="module")
def paper():
    return fpijax.rank(SHORT)


def row(result, key):
    return next(r for r in result.rows if r.key == key)


def test_m2_ranks_above_m1_at_fifty_percent(paper):
    m1, m2 = row(paper, "plant.m1"), row(paper, "plant.m2")
    for step in (-0.5, 0.5):
        assert m2.ratio[step] > m1.ratio[step]
    keys = [r.key for r in paper.rows]
    assert keys.index("plant.m2") < keys.index("plant.m1")


@pytest.mark.parametrize("key, step", [("plant.m2", 0.5), ("plant.k1", -0.1), ("plant.m1", -0.5)])
def test_ratios_equal_separate_runs_at_the_perturbed_points(paper, key, step):
    value = fpijax.load_config(SHORT).model[key.split(".")[1]] * (1.0 + step)
    alone = fpijax.run(SHORT, **{key: value}).summary
    np.testing.assert_allclose(row(paper, key).ratio[step], alone["sigma_d_ratio"], rtol=1e-12)
    fixed = fpijax.run(SHORT, **{key: value, "controller.adaptive": False}).summary
    r = row(paper, key)
    worst = max(STEPS, key=lambda s: r.ratio[s])
    if worst == step:
        np.testing.assert_allclose(r.error_fixed, fixed["error_max"], rtol=1e-12)


def test_bands_follow_the_documented_thresholds(paper):
    for r in paper.rows:
        small = max(r.ratio[-0.1], r.ratio[0.1])
        large = max(r.ratio.values())
        expected = (
            "identify precisely"
            if small >= PRECISE
            else "can stay rough"
            if large < ROUGH
            else "moderate"
        )
        assert r.band == expected, r.key
    # spring 1 never compresses on the biased preset: kc cannot matter there (SPEC §5)
    assert row(paper, "plant.kc").band == "can stay rough"


def test_zero_valued_parameters_get_absolute_steps_inside_their_range():
    result = fpijax.rank({"plant": {"type": "arm2"}, "simulation": {"t_end": 0.5}})
    b1 = row(result, "plant.b1")
    assert b1.absolute and b1.model_value == 0.0
    assert np.isnan(b1.values[-0.5]) and np.isnan(b1.ratio[-0.5])  # b ≥ 0: skipped
    assert b1.values[0.5] == 0.5 and np.isfinite(b1.ratio[0.5])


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
    data = json.loads((out / "rank.json").read_text())
    assert {r["parameter"] for r in data["rows"]} >= {"plant.p3", "plant.Gb"}
    assert (out / "rank.csv").read_text().startswith("parameter,unit,model_value")
    assert (out / "rank.png").stat().st_size > 0


def test_saturated_points_are_marked_not_read_as_measurements():
    """arm2 with a2 at half the model's: the deformation overflows on most cycles, so that
    ratio is a bound; it is marked in the table and the JSON."""
    result = fpijax.rank({"plant": {"type": "arm2"}, "simulation": {"t_end": 2.0}})
    a2 = row(result, "plant.a2")
    assert a2.saturated[-0.5] == "overflow" and a2.saturated[0.1] == ""
    assert "*" in result.table() and "bound, not a measurement" in result.table()
    assert result.to_dict()["rows"][0]["saturated"]
