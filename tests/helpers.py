"""Small shared helpers for the tests."""

from fpijax.io._config import load_config
from fpijax._params import from_config


def params_for(**overrides):
    """(RunParams, Static) of the paper preset with dotted-key overrides."""
    return from_config(load_config({}, overrides))


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)
