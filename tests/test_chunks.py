"""Cost follows points (issue 18): balanced chunks, each distinct point or floor run once,
only the keys that vary batched, and none of it changes a point's bits."""

import math

import numpy as np
import pytest

import fpijax
from fpijax._names import SUMMARY_NAMES
from fpijax.batch._evaluate import (
    LANES,
    chunk_points,
    evaluate_points,
    split_shared,
)
from fpijax.batch._floors import distinct_rows
from fpijax.config._load import load_config

SHORT = {"simulation": {"t_end": 0.05}}


def fewest_chunks(total, batch, devices):
    """Reference: the fewest chunks (by search) whose equal share stays within the batch
    plus one lane group per device (where the batch spans a lane group)."""
    lanes = LANES * devices
    cap = batch + (lanes if batch >= lanes else 0)
    n = 1
    while math.ceil(total / n) > cap:
        n += 1
    return n


@pytest.mark.parametrize(
    "total, batch, devices",
    [(4097, 4096, 2), (4160, 4096, 2), (4161, 4096, 2), (5001, 4096, 2), (8200, 4096, 1),
     (8, 2, 2), (31, 1, 1), (62, 8, 1), (1, 4096, 2), (65537, 4096, 2)],
)
def test_chunks_are_balanced_and_as_few_as_the_batch_allows(total, batch, devices):
    size = chunk_points(total, batch, devices)
    chunks = math.ceil(total / size)
    assert chunks == fewest_chunks(total, batch, devices)
    assert size == math.ceil(total / chunks)  # equal shares, the last one at most a few less
    lanes = LANES * devices
    padded = lanes * math.ceil(size / lanes)
    # Work never exceeds the points rounded up to one lane group per chunk.
    assert chunks * padded < total + chunks * lanes + lanes


def test_4097_points_take_4160_lanes_not_8192():
    assert chunk_points(4097, 4096, 2) == 4097  # one chunk, padded to 65 lane groups of 64


def test_distinct_rows_keep_first_appearances_in_order():
    rows = np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0], [0.0, 0.0], [-0.0, 0.0], [3.0, 4.0]])
    distinct, where = distinct_rows(rows)
    # Reference: a dict of the rows' bytes, filled in order.
    seen: dict = {}
    for r in rows:
        seen.setdefault(r.tobytes(), len(seen))
    assert len(distinct) == len(seen) == 4  # -0.0 is its own configuration (its own bits)
    np.testing.assert_array_equal(where, [seen[r.tobytes()] for r in rows])
    np.testing.assert_array_equal(distinct[where], rows)


def test_split_shared_keeps_only_varying_keys_batched():
    varying, shared = split_shared(
        {"plant.m2": np.array([1.0, 2.0]), "plant.m1": np.array([1.0, 1.0]),
         "plant.b1": np.array([0.0, -0.0])}
    )
    assert set(varying) == {"plant.m2", "plant.b1"} and shared == {"plant.m1": 1.0}


def test_a_point_at_its_floor_runs_once():
    """exact.yaml: the plant is the model, so each point is its own floor: 2 points, one lane
    group, and the ratios are exactly 1."""
    result = fpijax.sweep("sweeps/exact.yaml", simulation__t_end=0.05)
    assert result.manifest["lanes"] == LANES * result.manifest["device_count"]
    np.testing.assert_array_equal(result.summary["sigma_d_ratio"], [1.0, 1.0])
    assert result.manifest["batched_keys"] == ["controller.adaptive"]


def test_a_plant_sweep_adds_one_floor_and_batches_only_its_key():
    cfg = {"plant": {"type": "two_mass"}, **SHORT,
           "sweep": {"plant.m2": {"start": 0.5, "stop": 2.0, "num": 4097}}}
    result = fpijax.sweep(cfg)
    devices = result.manifest["device_count"]
    lanes = LANES * devices
    # 4097 points and one floor: one chunk, rounded up to the lane group.
    assert result.manifest["chunks"] == 1
    assert result.manifest["lanes"] == lanes * math.ceil(4098 / lanes)
    assert result.manifest["batched_keys"] == ["plant.m2"] and result.manifest["runs"] == 4098
    # The same points in a chunk of one lane group (another program shape, another share
    # size, another batch): the same bits.
    picks = [0, 1365, 2048, 4096]
    values = np.linspace(0.5, 2.0, 4097)[picks]
    small = fpijax.sweep({**cfg, "sweep": {"plant.m2": {"values": values.tolist()}}})
    assert small.manifest["lanes"] == lanes
    for name in SUMMARY_NAMES:
        np.testing.assert_array_equal(result.summary[name][picks], small.summary[name], name)
    assert result.floor == small.floor


def test_a_controller_sweep_runs_each_distinct_floor_once():
    """A controller key sweep with plant != model: each point has its own floor (its
    controller value, the model's plant), and the base config's floor is one of those
    where the config's own value is on the grid."""
    lam = float(load_config({"plant": {"type": "two_mass"}}).get("controller.lam"))
    for values, runs in (([0.2, lam, 0.7], 6), ([0.2, 0.7], 5)):
        cfg = {"plant": {"type": "two_mass", "m2": 1.5}, **SHORT,
               "sweep": {"controller.lam": {"values": values}}}
        result = fpijax.sweep(cfg)
        assert result.manifest["runs"] == runs, values
        assert result.manifest["batched_keys"] == ["controller.lam", "plant.m2"]


def test_shared_and_batched_keys_give_the_same_bits():
    """A key passed as one value for every point (a shared leaf) or batched along others."""
    cfg = load_config({"plant": {"type": "two_mass"}, **SHORT})
    m2 = np.array([0.7, 1.3])
    one, t1 = evaluate_points(cfg, {"plant.m2": m2, "plant.m1": np.full(2, 1.0)}, 64,
                              progress=False)
    two, t2 = evaluate_points(cfg, {"plant.m2": np.append(m2, 1.0),
                                    "plant.m1": np.array([1.0, 1.0, 1.2])}, 64, progress=False)
    assert t1["batched_keys"] == ["plant.m2"] and t2["batched_keys"] == ["plant.m1", "plant.m2"]
    for name in SUMMARY_NAMES:
        np.testing.assert_array_equal(one[name], two[name][:2], name)


def test_a_second_sweep_of_the_same_shapes_reuses_the_programs():
    cfg = load_config({"plant": {"type": "two_mass"}, **SHORT})
    _, first = evaluate_points(cfg, {"plant.m2": np.array([0.6, 0.9])}, 64, progress=False)
    again, second = evaluate_points(cfg, {"plant.m2": np.array([1.1, 1.4])}, 64,
                                    progress=False)
    assert second["program_reused"] is True
    fresh, _ = evaluate_points(load_config({"plant": {"type": "two_mass"}, "simulation":
                                            {"t_end": 0.04}}),
                               {"plant.m2": np.array([1.1, 1.4])}, 64, progress=False)
    assert not np.array_equal(fresh["sigma_d_rms"], again["sigma_d_rms"])  # another horizon
