"""Test set-up: float64 and strict rank promotion, as in diffrax's test conftest; and the
``slow`` marks of parametrized contract tests (one fast case per concern stays unmarked)."""

import os
import tempfile

import jax
import pytest

# Compiled executables go to a scratch cache, never the user's ~/.cache (subprocesses too).
os.environ.setdefault("FPIJAX_CACHE_DIR", tempfile.mkdtemp(prefix="fpijax-test-cache-"))

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

# "file::test" → the one case id that stays in the unmarked suite; every other case of that
# test (a declaration registered later included) is marked slow and runs in .ci/run's second
# step. These tests repeat one check over every registered plant, law, design or nominal.
REPRESENTATIVE = {
    "test_contract.py::test_exact_model_floor_is_small_and_adaptation_beats_no_adaptation":
        "pendulum",
    "test_law_contract.py::test_with_model_equal_to_plant_sigma_d_is_the_floor": "backstepping",
    "test_law_contract.py::test_every_numeric_key_sweeps_and_reaches_the_program": "rotation-lam",
    "test_law_contract.py::test_forward_mode_derivative_equals_finite_differences":
        "rotation-lam",
    "test_nominal_contract.py::test_with_model_equal_to_plant_the_ratio_is_1": "sine",
    "test_nominal_contract.py::test_every_numeric_key_sweeps_and_reaches_the_program": "sine",
    "test_laws.py::test_metrics_do_not_depend_on_the_law_when_its_inputs_are_the_same":
        "duffing",
}


@pytest.hookimpl(tryfirst=True)  # before -m and -k deselect: every case is seen
def pytest_collection_modifyitems(items):
    cases: dict[str, list] = {}
    for item in items:
        callspec = getattr(item, "callspec", None)
        test = f"{item.path.name}::{item.originalname}"
        if callspec is not None and test in REPRESENTATIVE:
            cases.setdefault(test, []).append(item)
    for test, its in cases.items():
        keep = REPRESENTATIVE[test]
        if len(its) > 1 and keep not in {i.callspec.id for i in its}:
            raise pytest.UsageError(f"tests/conftest.py: {test} has no case {keep!r} to keep")
        for item in its:
            if item.callspec.id != keep:
                item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def _agg_backend():
    import matplotlib

    matplotlib.use("Agg")
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
