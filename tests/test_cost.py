"""The time guard: a small batch runs lane-starved, and every command that simulates refuses,
before it starts, work estimated at more than --max-hours.

The references are the layout the batch engine uses (its LANES and batch size, held equal
here) and one measured fact of that layout, on a 2-core AVX2 EPYC: 2 points x 1e6 cycles of
two_mass ran 102.6 s (208 s on a loaded machine), about 1e-4 s a cycle, where 9e6
lane-cycles/s of a full batch would give 0.33 s. Nothing here simulates: each refusal comes
before anything is computed, and the tests assert its key and its number.
"""

import math
from pathlib import Path

import pytest

from fpijax._errors import DurationError
from fpijax.cli import main
from fpijax.config import load_config
from fpijax.config import _cost as cost

REPO = Path(__file__).resolve().parents[1]
LONG = ["--set", "simulation.t_end=1e6"]  # two_mass: dt 1e-3, so 1e9 cycles


def test_the_cost_model_lays_out_batches_as_the_engine_does():
    from fpijax.batch._evaluate import LANES, chunk_points
    from fpijax.batch._sweep import DEFAULT_BATCH

    assert cost.LANES == LANES and cost.DEFAULT_BATCH == DEFAULT_BATCH
    for points, devices, batch in ((1, 2, 8192), (2, 2, 8192), (100, 2, 64), (9000, 2, 8192),
                                   (4097, 2, 4096), (5, 1, 2)):
        chunk = chunk_points(points, batch, devices)
        group = LANES * devices
        assert cost.chunk_lanes(points, devices, batch) == (
            math.ceil(points / chunk), group * math.ceil(chunk / group))


def test_a_small_batch_costs_a_lane_group_and_a_cycle_overhead():
    rate = cost.SWEEP_CYCLES_PER_SECOND["two_mass"]
    two = cost.batched_seconds(2, 10_000, rate, devices=2)
    assert two == cost.batched_seconds(64, 10_000, rate, devices=2)  # padded alike
    assert two >= 10_000 * cost.CYCLE_SECONDS
    full = cost.batched_seconds(8192, 10_000, rate, devices=2)
    assert (two / 2) / (full / 8192) > 100  # per point, 2 points cost over 100x a full batch


def test_two_points_of_a_million_cycles_are_estimated_near_what_they_took():
    config = load_config({"simulation": {"t_end": 1e3},
                          "sweep": {"plant.m2": {"values": [1.0, 2.0]}}})
    from fpijax.batch._grid import parse_grid

    e = cost.estimate_cost(config, parse_grid(config), devices=2)
    assert e["cycles"] == 1_000_000 and e["grid_points"] == 2
    measured = 102.6  # s, the 2-core AVX2 EPYC quiet (208 s loaded)
    assert measured / 3 < e["sweep_seconds"] < measured * 3


def _refusal(argv, monkeypatch, capsys):
    """The DurationError that ``fpijax argv`` exits 2 with (recorded where the estimate is
    checked); a command whose check passes stops there instead of computing."""
    seen = []
    original = cost.check_seconds

    def record(seconds, max_hours, what, fix, rate=None):
        try:
            original(seconds, max_hours, what, fix, rate)
        except DurationError as exc:
            seen.append(exc)
            raise
        raise AssertionError(f"allowed: {seconds} s under --max-hours {max_hours}")

    monkeypatch.setattr(cost, "check_seconds", record)
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err
    (error,) = seen
    return error


@pytest.mark.parametrize("command, config", [
    ("sweep", "sweeps/m2.yaml"), ("rank", "sweeps/exact.yaml"),
    ("sensitivity", "sweeps/exact.yaml"), ("identify", "sweeps/identify.yaml"),
    ("gsa", "sweeps/gsa.yaml"),
])
def test_every_command_that_simulates_refuses_a_billion_cycles_before_starting(
        command, config, tmp_path, monkeypatch, capsys):
    if command == "gsa":
        pytest.importorskip("SALib")
    out = tmp_path / "out"
    error = _refusal([command, str(REPO / config), *LONG, "--out", str(out)], monkeypatch,
                     capsys)
    assert error.key == "--max-hours" and error.max_hours == 24.0
    assert error.seconds >= 1e9 * cost.CYCLE_SECONDS  # at least the cycles' overhead
    assert not out.exists()


def test_run_is_refused_by_its_time_where_its_traces_fit(tmp_path, monkeypatch, capsys):
    # A billion traced cycles are refused for memory first; a million fit, and take minutes.
    out = tmp_path / "out"
    argv = ["run", str(REPO / "sweeps/exact.yaml"), "--set", "simulation.t_end=1e3",
            "--max-hours", "0.01", "--out", str(out)]
    error = _refusal(argv, monkeypatch, capsys)
    assert error.max_hours == 0.01 and error.seconds >= 1e6 * cost.CYCLE_SECONDS
    assert not out.exists()


def test_rank_is_refused_under_a_smaller_limit_and_allowed_under_a_larger_one(
        tmp_path, monkeypatch, capsys):
    argv = ["rank", str(REPO / "sweeps/exact.yaml"), "--set", "simulation.t_end=1e3",
            "--out", str(tmp_path / "r")]
    error = _refusal([*argv, "--max-hours", "0.001"], monkeypatch, capsys)
    assert error.max_hours == 0.001 and error.seconds > 3.6
    monkeypatch.undo()
    cost.check_seconds(error.seconds, 24.0, "rank", "")  # the same estimate: allowed


def test_two_points_of_a_billion_cycles_are_refused_under_an_hour(tmp_path, monkeypatch,
                                                                  capsys):
    config = tmp_path / "two.yaml"
    config.write_text("simulation: {t_end: 1.0e+6}\nsweep:\n  plant.m2: {values: [1.0, 2.0]}\n")
    from fpijax.batch._grid import parse_grid

    loaded = load_config(str(config))
    e = cost.estimate_cost(loaded, parse_grid(loaded))
    assert e["sweep_seconds"] > 3600  # --max-hours 1 refuses it (it was 5.56 min)
    error = _refusal(["sweep", str(config), "--max-hours", "1", "--out", str(tmp_path / "o")],
                     monkeypatch, capsys)
    assert error.seconds == pytest.approx(e["sweep_seconds"], rel=1e-9)
