"""Test set-up: float64 and strict rank promotion, as in diffrax's test conftest."""

import os
import tempfile

import jax
import pytest

# Compiled executables go to a scratch cache, never the user's ~/.cache (subprocesses too).
os.environ.setdefault("FPIJAX_CACHE_DIR", tempfile.mkdtemp(prefix="fpijax-test-cache-"))

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")


@pytest.fixture(autouse=True)
def _agg_backend():
    import matplotlib

    matplotlib.use("Agg")
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
